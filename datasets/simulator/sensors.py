"""LiDAR sensor models with their real scan geometry, and where they sit on the vehicle.

A :class:`SensorModel` yields the ray directions of one sweep in the sensor frame (x forward,
z up). Spinning sensors cast every beam at every azimuth column; the Livox-like model casts a
non-repetitive rosette whose coverage grows with integration time. ``azimuth_step_deg`` is the
real instrument's; a scale may thin it (see :mod:`presets`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dynbench.datasets.simulator import detmath


@dataclass(frozen=True)
class SensorModel:
    name: str
    elevations_deg: tuple[float, ...]  # one per beam (spinning) or the vertical FOV bounds (livox)
    azimuth_step_deg: float  # spinning: column step; livox: unused
    max_range: float
    min_range: float
    range_noise: float  # 1-sigma range noise in metres (clipped at 3 sigma)
    range_resolution: float  # ranges are quantised to this, as the instruments report them
    dropout: float  # base chance that a return is lost
    pattern: str = "spinning"  # "spinning" | "rosette"
    points_per_sweep: int = 0  # rosette only
    rate_hz: float = 10.0

    @property
    def num_beams(self) -> int:
        return len(self.elevations_deg) if self.pattern == "spinning" else 0

    def directions(self, azimuth_thinning: int, phase: float) -> tuple[np.ndarray, np.ndarray]:
        """Unit ray directions (N, 3) of one sweep and each ray's beam index (N,).

        ``phase`` in [0, 1) shifts the azimuth columns (a spinning head never starts a sweep at
        the same angle) or advances the rosette (so successive sweeps cover new directions).
        """
        if self.pattern == "rosette":
            return self._rosette(azimuth_thinning, phase)
        step = self.azimuth_step_deg * azimuth_thinning * detmath.DEG
        columns = int(round(2 * detmath.PI / step))
        az = (np.arange(columns) + phase) * (2 * detmath.PI / columns)
        el = np.asarray(self.elevations_deg, dtype=np.float64) * detmath.DEG
        s_az, c_az = detmath.sincos(az)
        s_el, c_el = detmath.sincos(el)
        # beam-major: rows are beams
        dirs = np.stack(
            [c_el[:, None] * c_az[None, :], c_el[:, None] * s_az[None, :], np.repeat(s_el[:, None], columns, axis=1)], axis=-1
        ).reshape(-1, 3)
        beams = np.repeat(np.arange(len(el)), columns)
        return dirs, beams

    def _rosette(self, thinning: int, phase: float) -> tuple[np.ndarray, np.ndarray]:
        # Four emitters sweep sinusoidally in elevation while the head spins; the two frequencies
        # are incommensurate, so the pattern never repeats (like a Livox Mid-360).
        n = self.points_per_sweep // thinning
        lo, hi = self.elevations_deg[0] * detmath.DEG, self.elevations_deg[-1] * detmath.DEG
        k = np.arange(n, dtype=np.float64)
        emitter = (k % 4).astype(np.int64)
        s = (k + phase * n) / n  # sweep-relative time in [0, 1) plus a per-sweep advance
        az = 2 * detmath.PI * (s * 3.0 + emitter / 4.0) + 0.5 * detmath.sin(2 * detmath.PI * s * 5.0)
        u = 0.5 + 0.5 * detmath.sin(2 * detmath.PI * (s * 1240.61803398875 + emitter * 0.25) + phase * 7.0)
        el = lo + (hi - lo) * u
        s_az, c_az = detmath.sincos(az)
        s_el, c_el = detmath.sincos(el)
        dirs = np.stack([c_el * c_az, c_el * s_az, s_el], axis=1)
        return dirs, emitter


def _hdl64e_elevations() -> tuple[float, ...]:
    # Upper block: 32 lasers from +2.0 to -8.33 deg (about 1/3 deg apart); lower block: 32 from
    # -8.87 to -24.8 deg (about 1/2 deg apart), as in KITTI's calibrated HDL-64E.
    upper = np.linspace(2.0, -8.33, 32)
    lower = np.linspace(-8.87, -24.8, 32)
    return tuple(float(e) for e in np.round(np.concatenate([upper, lower]), 4))


# VLP-32C laser elevations (its manual's table): dense around the horizon, sparse at the ends.
_VLP32C_ELEVATIONS = (
    -25.0, -15.639, -11.31, -8.843, -7.254, -6.148, -5.333, -4.667, -4.0, -3.667, -3.333, -3.0,
    -2.667, -2.333, -2.0, -1.667, -1.333, -1.0, -0.667, -0.333, 0.0, 0.333, 0.667, 1.0, 1.333,
    1.667, 2.333, 3.333, 4.667, 7.0, 10.333, 15.0,
)

HDL64E = SensorModel("Velodyne HDL-64E", _hdl64e_elevations(), 0.1728, 120.0, 0.9, 0.02, 0.002, 0.02)
VLP32C = SensorModel("Velodyne VLP-32C", _VLP32C_ELEVATIONS, 0.2, 200.0, 1.0, 0.02, 0.002, 0.02)
VLP16 = SensorModel("Velodyne VLP-16", tuple(float(e) for e in range(-15, 16, 2)), 0.2, 100.0, 0.5, 0.02, 0.002, 0.02)
MID360 = SensorModel(
    "Livox Mid-360-like", (-7.0, 52.0), 0.0, 70.0, 0.1, 0.02, 0.001, 0.01,
    pattern="rosette", points_per_sweep=20000,
)


@dataclass(frozen=True)
class SensorMount:
    """A sensor on the vehicle: its name in the sequence and its pose in the vehicle frame."""

    name: str
    model: SensorModel
    translation: tuple[float, float, float]
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _matrix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        r, p, y = (a * detmath.DEG for a in self.rpy_deg)
        object.__setattr__(self, "_matrix", detmath.matrix(detmath.rotation_zyx(y, p, r), self.translation))

    @property
    def vehicle_from_sensor(self) -> np.ndarray:
        return self._matrix


# KITTI's Velodyne sits 1.73 m above the road.
KITTI_RIG = (SensorMount("velodyne", HDL64E, (0.0, 0.0, 1.73)),)
# Argoverse 2: two stacked VLP-32C on the roof, the lower one mounted upside down, so their
# fields of view overlap and together span about +-25 deg.
AV2_RIG = (
    SensorMount("up_lidar", VLP32C, (1.35, 0.0, 1.98), (0.0, 0.0, 0.0)),
    SensorMount("down_lidar", VLP32C, (1.35, 0.0, 1.78), (180.0, 0.0, 0.0)),
)
# The seed paper's semi-indoor platform: one VLP-16 on a slow cart.
CART_RIG = (SensorMount("vlp16", VLP16, (0.0, 0.0, 0.9)),)
HANDHELD_RIG = (SensorMount("mid360", MID360, (0.0, 0.0, 1.2)),)
