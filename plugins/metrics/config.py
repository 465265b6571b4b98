"""The named, versioned configs of the built-in metrics: every setting that changes a number.

Bump a metric's version whenever its definition changes (not just its config), so results computed
under the old definition are never mixed with new ones; the config hash in ``config_id`` already
tells apart results computed with different settings.
"""

from __future__ import annotations

from dynbench.harness.transfer import TRANSFER_DISTANCE_M

POINTWISE_VERSION = "1"
POINTWISE_CONFIG = {"transfer_distance_m": TRANSFER_DISTANCE_M}

PR_CURVE_VERSION = "1"
#: The full curve has one point per distinct score; the result keeps at most this many of them
#: (evenly spaced, both ends included). Average precision is always computed on the full curve.
PR_CURVE_CONFIG = {"max_curve_points": 201}

ERROR_DISTANCE_VERSION = "1"
#: 5 cm bins from 0 to 2 m (the seed paper's Fig. 5 spans 0-30 cm for most methods); farther
#: distances are counted in ``overflow``, never dropped.
ERROR_DISTANCE_BIN_EDGES_M = [round(0.05 * i, 2) for i in range(41)]
ERROR_DISTANCE_CONFIG = {
    "transfer_distance_m": TRANSFER_DISTANCE_M,
    "bin_edges_m": ERROR_DISTANCE_BIN_EDGES_M,
    "percentiles": [10, 50, 90],
}

#: ERASOR's analysis script: ground truth and estimate at 0.2 m voxels, matched closer than half a
#: voxel's space diagonal (``voxelsize * np.sqrt(3) / 2``).
VOXEL_PRPR_VERSION = "1"
VOXEL_PRPR_CONFIG = {
    "voxel_m": 0.2,
    "match_distance_m": 0.2 * 3**0.5 / 2,
    "transfer_distance_m": TRANSFER_DISTANCE_M,
}

#: FreeDOM's evaluator: 0.2 m outdoors (its default); 0.1 m is its indoor setting.
STRICT_VOXEL_VERSION = "1"
STRICT_VOXEL_CONFIG = {"voxel_m": 0.2}

#: The 50 m cap of the KITTI ground truth; points nearer than the lower bound are the ego vehicle's.
PER_SCAN_IOU_VERSION = "1"
PER_SCAN_IOU_CONFIG = {"min_range_m": 0.0, "max_range_m": 50.0}

#: ``resolution_m: None``: the output's own resolution, estimated on this many evenly strided points.
RESOLUTION_LOSS_VERSION = "1"
RESOLUTION_LOSS_CONFIG = {"transfer_distance_m": TRANSFER_DISTANCE_M, "resolution_m": None, "resolution_sample": 20000}
