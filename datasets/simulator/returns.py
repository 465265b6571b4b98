"""From ideal ray hits to what a real LiDAR reports: noise, quantisation, dropouts, intensity,
and the spurious returns below the ground surface (multipath; the seed paper's Fig. 2b)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynbench.datasets.simulator import detmath
from dynbench.datasets.simulator.materials import GROUND_MATERIALS, MATERIALS
from dynbench.datasets.simulator.raycast import Hits
from dynbench.datasets.simulator.sensors import SensorModel

_REFLECTIVITY = np.array([m.reflectivity for m in MATERIALS])
_GROUND = np.array(sorted(GROUND_MATERIALS))
# Multipath only appears on rays that come down steeply enough to be reflected into the ground;
# grazing rays do not produce it (and could not put a point far below the surface anyway).
_MIN_UNDERGROUND_DIP = float(detmath.sin(4.0 * detmath.DEG))


@dataclass
class Returns:
    keep: np.ndarray  # (N,) bool: the ray produced a return
    range: np.ndarray  # (N,) measured range (valid where keep)
    intensity: np.ndarray  # (N,) float32 in [0, 1], in 1/255 steps
    below_ground: np.ndarray  # (N,) bool: a spurious return pushed below the ground surface


def measure(hits: Hits, directions_world: np.ndarray, sensor: SensorModel, rng: np.random.Generator,
            underground_share: float) -> Returns:
    n = len(hits.range)
    # Draw every random stream for all rays in a fixed order, so the output depends on the seed only.
    noise = np.clip(rng.standard_normal(n), -3.0, 3.0) * sensor.range_noise
    drop_draw = rng.random(n)
    intensity_noise = rng.standard_normal(n) * 0.01
    under_draw = rng.random(n)
    under_depth = rng.uniform(0.2, 1.2, n)

    r = hits.range
    in_range = np.isfinite(r) & (r >= sensor.min_range) & (r <= sensor.max_range)
    r = np.where(in_range, r, 0.0)
    reflectivity = np.where(hits.material >= 0, _REFLECTIVITY[np.maximum(hits.material, 0)], 0.0)
    cos_inc = np.abs(detmath.dot3(hits.normal, directions_world))
    cos_inc = np.where(in_range, cos_inc, 0.0)

    # Weak echoes are lost: far, dark and grazing returns drop out more often.
    rel = r / sensor.max_range
    p_drop = sensor.dropout + 0.5 * ((rel * rel) * (rel * rel)) * (1.0 - reflectivity) + 0.15 * (cos_inc < 0.03)
    keep = in_range & (drop_draw >= p_drop)

    measured = np.round((r + noise) / sensor.range_resolution) * sensor.range_resolution

    dip = -directions_world[:, 2]
    on_ground = np.isin(hits.material, _GROUND) & (hits.actor < 0)
    below = keep & on_ground & (dip > _MIN_UNDERGROUND_DIP) & (under_draw < underground_share)
    extra = np.minimum(under_depth / np.maximum(dip, 1e-6), 4.0)
    measured = np.where(below, measured + np.round(extra / sensor.range_resolution) * sensor.range_resolution, measured)

    intensity = reflectivity * (0.25 + 0.75 * cos_inc) * (1.0 - 0.4 * rel) + intensity_noise
    intensity = np.where(below, intensity * 0.3, intensity)  # multipath echoes are weak
    intensity = (np.round(np.clip(intensity, 0.0, 1.0) * 255.0) / 255.0).astype(np.float32)
    return Returns(keep, measured, intensity, below)
