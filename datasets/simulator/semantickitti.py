"""Export a simulated sequence as a SemanticKITTI-style folder (for converter tests).

Layout, as SemanticKITTI's ``sequences/NN``::

    velodyne/NNNNNN.bin   float32 x y z remission, in the Velodyne (sensor) frame
    labels/NNNNNN.label   uint32: semantic class in the lower 16 bits, instance id in the upper
    poses.txt             one 3x4 row-major matrix per scan: the pose of camera 0 in the first
                          camera-0 frame (KITTI odometry convention)
    calib.txt             P0..P3 and Tr (Velodyne -> camera 0), 3x4 each
    times.txt             seconds since the first scan

A reader recovers the Velodyne pose as ``inv(Tr) @ P @ Tr`` (SemanticKITTI's own code does).
Moving classes 252-259 follow SemanticKITTI: an actor is "moving-*" in the scans where it moves
at that instant and its static class while it stands still; the instance id (actor id + 1)
lets a converter recover the "moves at any time" ground truth. Single-sensor rigs only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dynbench.datasets.simulator import detmath
from dynbench.datasets.simulator.atomic import atomic_folder
from dynbench.datasets.simulator.generate import Simulation
from dynbench.datasets.simulator.materials import MATERIALS

# A clean Velodyne-to-camera transform with KITTI's axes (camera x = -velo y, y = -velo z,
# z = velo x) and offsets of the order of KITTI's calibration.
TR_VELO_TO_CAM = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, -0.08], [1.0, 0.0, 0.0, -0.27], [0.0, 0.0, 0.0, 1.0]])
# KITTI odometry sequence 00's grey and colour camera projections.
_P = {
    "P0": [718.856, 0.0, 607.1928, 0.0, 0.0, 718.856, 185.2157, 0.0, 0.0, 0.0, 1.0, 0.0],
    "P1": [718.856, 0.0, 607.1928, -386.1448, 0.0, 718.856, 185.2157, 0.0, 0.0, 0.0, 1.0, 0.0],
    "P2": [718.856, 0.0, 607.1928, 45.38225, 0.0, 718.856, 185.2157, -0.1130887, 0.0, 0.0, 1.0, 0.003779761],
    "P3": [718.856, 0.0, 607.1928, -337.2877, 0.0, 718.856, 185.2157, 2.369057, 0.0, 0.0, 1.0, 0.004915215],
}
_STATIC_CLASS = np.array([m.semantic_kitti for m in MATERIALS], dtype=np.uint32)
UNLABELED, OUTLIER = 0, 1


def _row(values) -> str:
    return " ".join(f"{v:.12e}" for v in values)


def point_labels(sim: Simulation, frame: int, material_per_point: np.ndarray | None = None) -> np.ndarray:
    """uint32 SemanticKITTI labels of one frame's points."""
    offsets = sim.sequence.frame_offsets()
    sl = slice(offsets[frame], offsets[frame + 1])
    actor = sim.sequence.point_annotations["actor_id"][sl]
    moving = sim.sequence.point_annotations["moving_now"][sl].astype(bool)
    below = sim.below_ground[frame]
    semantic = np.zeros(len(actor), np.uint32)
    mats = sim.materials[frame] if material_per_point is None else material_per_point
    semantic[actor < 0] = _STATIC_CLASS[mats[actor < 0]]
    by_id = {a.actor_id: a for a in sim.scene.actors}
    for aid in np.unique(actor[actor >= 0]):
        kind = by_id[int(aid)].kind
        mask = actor == aid
        semantic[mask & moving] = kind.semantic_kitti_moving
        semantic[mask & ~moving] = kind.semantic_kitti_static
    semantic[below] = OUTLIER  # multipath returns below the road are "outlier" in SemanticKITTI
    instance = np.where(actor >= 0, actor + 1, 0).astype(np.uint32)
    return semantic | (instance << 16)


def export_semantickitti(sim: Simulation, out_dir: str | Path, overwrite: bool = False) -> Path:
    if len(sim.preset.rig) != 1:
        raise ValueError(f"{sim.preset.name}: SemanticKITTI holds one LiDAR; this rig has {len(sim.preset.rig)}")
    seq = sim.sequence
    with atomic_folder(out_dir, overwrite) as tmp:
        (tmp / "velodyne").mkdir()
        (tmp / "labels").mkdir()
        first_inv = None
        pose_lines, time_lines = [], []
        tr_inv = detmath.invert(TR_VELO_TO_CAM)
        for i, frame in enumerate(seq.frames):
            world_from_velo = detmath.pose_matrix(seq.poses[i])  # the pose the sequence reports
            world = np.stack([frame["x"], frame["y"], frame["z"]], axis=1).astype(np.float64)
            local = detmath.apply(detmath.invert(world_from_velo), world)
            scan = np.empty((len(frame), 4), np.float32)
            scan[:, :3] = local
            scan[:, 3] = frame["intensity"]
            scan.tofile(tmp / "velodyne" / f"{i:06d}.bin")
            point_labels(sim, i).astype("<u4").tofile(tmp / "labels" / f"{i:06d}.label")
            if first_inv is None:
                first_inv = detmath.invert(world_from_velo)
            cam_pose = detmath.matmul(detmath.matmul(TR_VELO_TO_CAM, detmath.matmul(first_inv, world_from_velo)), tr_inv)
            pose_lines.append(_row(cam_pose[:3].ravel()))
            time_lines.append(f"{seq.timestamps[i] - seq.timestamps[0]:.6e}")
        (tmp / "poses.txt").write_text("\n".join(pose_lines) + "\n")
        (tmp / "times.txt").write_text("\n".join(time_lines) + "\n")
        calib = [f"{k}: {_row(v)}" for k, v in _P.items()] + [f"Tr: {_row(TR_VELO_TO_CAM[:3].ravel())}"]
        (tmp / "calib.txt").write_text("\n".join(calib) + "\n")
    return Path(out_dir)
