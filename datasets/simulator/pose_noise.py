"""SLAM-like pose error: slow drift (a random walk) plus per-scan jitter.

Real sequences carry poses from a SLAM package or GNSS/INS, never the truth; the error smears
the map, and every method's score changes with it. With noise on, points are placed in the world
with the *estimated* pose (as a real pipeline does), so labels stay exact while the map blurs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynbench.datasets.simulator import detmath


@dataclass(frozen=True)
class PoseNoise:
    name: str
    drift_m_per_sqrt_s: float  # random-walk translation drift
    drift_yaw_deg_per_sqrt_s: float
    jitter_m: float  # per-scan white noise
    jitter_deg: float


NONE = PoseNoise("none", 0.0, 0.0, 0.0, 0.0)
# Roughly a good LiDAR odometry: ~0.1 m drift over 15 s, cm-level jitter.
SLAM = PoseNoise("slam", 0.03, 0.03, 0.02, 0.05)
PROFILES = {p.name: p for p in (NONE, SLAM)}


def error_transforms(profile: PoseNoise, times: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """One world-from-estimate correction per time (identity for the ``none`` profile)."""
    n = len(times)
    if profile is NONE or n == 0:
        return [np.eye(4) for _ in range(n)]
    dt = np.diff(np.concatenate([[times[0]], times]))
    walk_t = np.cumsum(rng.standard_normal((n, 3)) * np.sqrt(dt)[:, None] * profile.drift_m_per_sqrt_s, axis=0)
    walk_t[:, 2] *= 0.3  # vertical drift is smaller than horizontal
    walk_yaw = np.cumsum(rng.standard_normal(n) * np.sqrt(dt) * (profile.drift_yaw_deg_per_sqrt_s * detmath.DEG))
    jit_t = rng.standard_normal((n, 3)) * profile.jitter_m
    jit_r = rng.standard_normal((n, 3)) * (profile.jitter_deg * detmath.DEG)
    out = []
    for i in range(n):
        rot = detmath.rotation_zyx(walk_yaw[i] + jit_r[i, 0], jit_r[i, 1], jit_r[i, 2])
        out.append(detmath.matrix(rot, walk_t[i] + jit_t[i]))
    return out
