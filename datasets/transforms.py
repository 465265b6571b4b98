"""Rigid transforms in the file contract's conventions (poses are ``tx ty tz qw qx qy qz``), shared by
the simulator and the converters."""

from __future__ import annotations

import numpy as np

# One definition of the matrix -> quaternion conversion: the simulator's, the same bits on every CPU.
from dynbench.datasets.simulator.detmath import quat_from_rotation



def rotation_from_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_zyx(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Rotation ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (vehicle convention: x forward, z up)."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def matrix(rotation: np.ndarray, translation) -> np.ndarray:
    """4x4 homogeneous matrix of a rotation and a translation."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def pose_vector(t: np.ndarray) -> np.ndarray:
    """``tx ty tz qw qx qy qz`` of a 4x4 matrix."""
    return np.concatenate([t[:3, 3], quat_from_rotation(t[:3, :3])])


def pose_matrix(v: np.ndarray) -> np.ndarray:
    """4x4 matrix of a ``tx ty tz qw qx qy qz`` vector."""
    return matrix(rotation_from_quat(v[3:7]), v[:3])


def apply(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Transform (N, 3) points by a 4x4 matrix, in float64."""
    return np.asarray(points, dtype=np.float64) @ t[:3, :3].T + t[:3, 3]


def invert(t: np.ndarray) -> np.ndarray:
    r = t[:3, :3]
    return matrix(r.T, -r.T @ t[:3, 3])
