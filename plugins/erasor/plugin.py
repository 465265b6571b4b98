"""Registers ERASOR (native, offline) through the method hook. docs/methods/erasor.md has the details."""

from __future__ import annotations

from dynbench import hookimpl
from dynbench.harness.methods import MethodSpec, Parameter, native_command

# Defaults: the published build (Kin-Zhang/ERASOR ae5f624) with its KITTI configuration
# config/seq_00.yaml; num_lowest_pts, absent there, is the build's own default 5. 18 tunable
# parameters (Table II).
PARAMETERS = (
    Parameter("max_range", "float", 80.0, "radius [m] of the egocentric region compared per scan", range=(1.0, 500.0)),
    Parameter("num_rings", "int", 20, "rings of the polar grid", range=(1, 1000)),
    Parameter("num_sectors", "int", 108, "sectors of the polar grid", range=(1, 10000)),
    Parameter("min_h", "float", -1.3, "lowest height [m] in the body frame that is binned", range=(-20.0, 20.0)),
    Parameter("max_h", "float", 3.0, "highest height [m] in the body frame that is binned", range=(-20.0, 50.0)),
    Parameter("scan_ratio_threshold", "float", 0.2, "a bin whose scan/map height-span ratio is below this is a candidate", range=(0.0, 1.0)),
    Parameter("minimum_num_pts", "int", 6, "fewer scan points in a bin: no decision, the map is kept", range=(0, 100000)),
    Parameter("min_revert_span", "float", 0.5, "a candidate map bin must span more than this [m] to be cleared (the benchmark's hard-coded 0.5)", range=(0.0, 20.0)),
    Parameter("gf_dist_thr", "float", 0.15, "R-GPF: points closer than this [m] above the fitted plane are ground", range=(0.0, 5.0)),
    Parameter("gf_iter", "int", 3, "R-GPF: plane-fit iterations", range=(1, 100)),
    Parameter("gf_num_lpr", "int", 20, "R-GPF: points averaged into the lowest point representative", range=(1, 100000)),
    Parameter("gf_th_seeds_height", "float", 0.5, "R-GPF: seeds are lower than LPR + this [m]", range=(0.0, 10.0)),
    Parameter("num_lowest_pts", "int", 5, "R-GPF: lowest points skipped before the LPR (the build's default; seq_00.yaml has none)", range=(0, 100000)),
    Parameter("query_voxel_size", "float", 0.1, "voxel size [m] of the scan before binning (0: none)", range=(0.0, 10.0)),
    Parameter("map_voxel_size", "float", 0.1, "voxel size [m] of the prior map (0: none)", range=(0.0, 10.0)),
    Parameter("voxelization_interval", "int", 2, "read by the published build and never used (no re-voxelization)", range=(1, 100000)),
    Parameter("removal_interval", "int", 4, "every this-th scan is compared with the map", range=(1, 100000)),
    Parameter("sensor_height", "float", 1.73, "lidar2body z [m]: body z = world z - sensor z + this", range=(-10.0, 10.0)),
    Parameter(
        "output", "str", "working_map",
        "working_map: the published output, the voxelized working map (centroids, scan points of replaced bins, "
        "reverted ground); prior_map_points: the prior-map points whose voxel survived, at full resolution",
        choices=("working_map", "prior_map_points"), tunable=False,
    ),
)

#: The benchmark's per-dataset configurations (Kin-Zhang/ERASOR ae5f624 config/*.yaml), and the
#: deliberate corrections of the published build (docs/methods/erasor.md has their measured effect).
PRESETS = {
    "kitti": {},
    "kitti_05": {
        "max_range": 60.0, "num_rings": 15, "num_sectors": 60, "max_h": 3.2,
        "scan_ratio_threshold": 0.3, "minimum_num_pts": 10, "gf_num_lpr": 10,
        "voxelization_interval": 5, "removal_interval": 8,
    },
    "av2": {
        "min_h": -0.5, "max_h": 3.1, "gf_dist_thr": 0.125, "gf_num_lpr": 10, "num_lowest_pts": 1,
        "voxelization_interval": 10, "removal_interval": 5, "sensor_height": 1.97,
    },
    # config/seq_semindoor.yaml: every value equals seq_00.yaml's (the KITTI defaults).
    "semi_indoor": {},
    # The published output is the voxelized working map, so every static point farther than
    # 0.05 m from a centroid counts as removed; this keeps the prior map at full resolution.
    "full_resolution_output": {"output": "prior_map_points"},
}

ERASOR = MethodSpec(
    name="erasor",
    version="1",
    description="ERASOR (Lim et al. 2021): scan ratio test of pseudo-occupancy in polar bins, R-GPF restores ground.",
    command=native_command("dynbench_erasor"),
    parameters=PARAMETERS,
    offline=True,
    output="cleaned_map",
    presets=PRESETS,
)


@hookimpl
def register_methods(register) -> None:
    register(ERASOR)
