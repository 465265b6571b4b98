"""Where things are over time: constant-speed paths along polylines, with optional waits.

A path is a polyline in the ground plane travelled at ``speed`` from ``start_time``; before it
the mover stands at the first point, after the end at the last one; during each ``wait`` (in
path time) it stands where it is. Heights follow the ground (scenes pass their height field).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from dynbench.datasets.simulator import detmath

Height = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Path:
    waypoints: tuple[tuple[float, float], ...]
    speed: float  # m/s while moving
    start_time: float = 0.0  # s: stands at the first waypoint before this
    waits: tuple[tuple[float, float], ...] = ()  # (from, to) in scene time: stands still
    _cum: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.waypoints, dtype=np.float64)
        seg = detmath.norm(np.diff(pts, axis=0))
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    @property
    def length(self) -> float:
        return float(self._cum[-1])

    def moving_time(self, t: float) -> float:
        """Seconds spent moving up to scene time ``t`` (waits and the start delay excluded)."""
        moved = max(0.0, t - self.start_time)
        for a, b in self.waits:
            a, b = max(a, self.start_time), max(b, self.start_time)
            moved -= max(0.0, min(t, b) - a) if t > a else 0.0
        return max(0.0, moved)

    def distance(self, t: float) -> float:
        return min(self.length, self.speed * self.moving_time(t))

    def is_moving(self, t: float) -> bool:
        if t < self.start_time or self.distance(t) >= self.length or self.speed == 0:
            return False
        return not any(a <= t < b for a, b in self.waits)

    def moves_ever(self, t0: float, t1: float, samples: int = 64) -> bool:
        return any(self.is_moving(t) for t in np.linspace(t0, t1, samples))

    def planar_pose(self, t: float) -> tuple[float, float, float]:
        """``(x, y, heading)`` at scene time ``t``."""
        pts = np.asarray(self.waypoints, dtype=np.float64)
        s = self.distance(t)
        i = int(np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(pts) - 2))
        d = pts[i + 1] - pts[i]
        seg = float(detmath.norm(d))
        frac = 0.0 if seg == 0 else (s - self._cum[i]) / seg
        x, y = pts[i] + frac * d
        return float(x), float(y), float(detmath.atan2(d[1], d[0]))


def straight(x0: float, y: float, x1: float, speed: float, **kw) -> Path:
    """A path along the x axis at constant ``y`` (a lane or a sidewalk)."""
    return Path(((x0, y), (x1, y)), speed, **kw)
