"""The named scenarios: a scene, a sensor rig and how densely each scale samples them.

Every preset spans the same 14 s of scene time (KITTI 00's benchmark excerpt is 141 frames at
10 Hz). ``full`` samples it at the sensor's real rate; ``default`` (the suite the demo and the
leaderboard run) casts the same real scan geometry, every beam at the instrument's own azimuth step,
but fewer sweeps, so ``make demo`` stays within its time budget: spread over the span, or (a
sampling with a period) consecutive at the sensor's rate from time 0, a short excerpt of the drive.
``quick`` is for tests that need speed only: fewer sweeps still, with a thinned azimuth step; no
leaderboard shows it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from dynbench.datasets.simulator import layout_failures, layout_indoor, layout_streets, sensors
from dynbench.datasets.simulator.scene import Scene
from dynbench.datasets.simulator.sensors import SensorMount

DURATION_S = 14.0
SCALES = ("default", "quick", "full")


@dataclass(frozen=True)
class Sampling:
    frames: int  # sweeps (per sensor)
    azimuth_thinning: int  # cast every n-th azimuth column of the real instrument (1: all of them)
    # Seconds between consecutive sweeps from scene time 0, as a recording at the sensor's rate
    # takes them (0.1: 10 Hz); None: the sweeps are spread evenly over the preset's whole span.
    period_s: float | None = None


@dataclass(frozen=True)
class Preset:
    name: str
    description: str
    build: Callable[[np.random.Generator], Scene]
    rig: tuple[SensorMount, ...]
    default: Sampling
    quick: Sampling
    full: Sampling = Sampling(141, 1)
    underground_share: float = 0.004  # share of steep ground returns pushed below the surface

    def sampling(self, scale: str) -> Sampling:
        if scale not in SCALES:
            raise ValueError(f"unknown scale {scale!r} (known: {', '.join(SCALES)})")
        return getattr(self, scale)


# Real geometry at default scale: an HDL-64E sweep is ~125 k points and a VLP-32C pair ~110 k, so
# those presets get 6 and 4 sweeps; the VLP-16 (~28 k) 10 and the Livox-like rosette (20 k) 20.
# kitti-urban, the KITTI 00 of the suite, gets 24: ERASOR compares every 4th scan with the map and
# Octomap needs repeated passes through vacated space, so with 6 sweeps over 14 s neither shows the
# behaviour it has on KITTI (ERASOR DA 16 at 6 sweeps, 84 at 12, 92 at 24; SA 90 / 87 / 67).
# kitti-highway gets 12 (its far rays make each sweep the suite's most expensive to ray-cast), and
# they are consecutive at the HDL-64E's 10 Hz, as a real recording's: spread over the 14 s (1.27 s,
# 32 m of ego travel apart) the cars ahead at about the ego's speed left trails no later ray passed
# through (Octomap DA 9.5; 58 at 10 Hz; docs/simulator.md has the measurements, and why 12 sweeps
# still fall short of the paper's Octomap DA and ERASOR pattern).
# ``quick`` is what ``default`` was up to generator version 2 (about one sweep a second, thinned).
_HDL = dict(default=Sampling(6, 1), quick=Sampling(12, 5))
PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("kitti-urban", "KITTI-like residential street, HDL-64E: houses, parked cars, trees, poles, "
               "cars both ways, a cyclist, pedestrians", layout_streets.kitti_urban, sensors.KITTI_RIG,
               Sampling(24, 1), Sampling(12, 5)),
        Preset("kitti-highway", "highway at 25 m/s, HDL-64E: fast traffic, a truck, sparse structure, "
               "long grazing-angle ground with a 2.5 % cross-fall", layout_streets.kitti_highway, sensors.KITTI_RIG,
               Sampling(12, 1, period_s=0.1), Sampling(12, 5)),
        Preset("av2-city", "Argoverse-2-like city intersection, two VLP-32C: many pedestrians, poles and "
               "trees, a bus and a truck", layout_streets.av2_city, sensors.AV2_RIG,
               Sampling(4, 1), Sampling(8, 4)),
        Preset("semi-indoor", "covered hall, VLP-16 on a slow cart: people close to walls and pillars, "
               "people standing still a long time before they leave", layout_indoor.semi_indoor, sensors.CART_RIG,
               Sampling(10, 1), Sampling(20, 2)),
        Preset("mid360-semi-indoor", "the semi-indoor hall seen by a handheld Livox-Mid-360-like "
               "non-repetitive scanner", layout_indoor.semi_indoor, sensors.HANDHELD_RIG,
               Sampling(20, 1), Sampling(20, 1)),
        Preset("failure-sloped-ground", "Fig. 2a/2b: a hill onto a plateau, far ground at grazing angles, "
               "noise below the ground", layout_failures.sloped_ground, sensors.KITTI_RIG, **_HDL,
               underground_share=0.01),
        Preset("failure-open-sky", "Fig. 2c: moving objects in an open field with nothing behind them",
               layout_failures.open_sky, sensors.KITTI_RIG, **_HDL),
        Preset("failure-tree-pedestrians", "Fig. 3a: pedestrians walking under low tree canopies",
               layout_failures.tree_pedestrians, sensors.KITTI_RIG, **_HDL),
        Preset("failure-large-truck", "Fig. 2c/3b: large trucks beside the ego vehicle, a wall on one side",
               layout_failures.large_truck, sensors.KITTI_RIG, **_HDL),
    )
}


def get_preset(name: str) -> Preset:
    try:
        return PRESETS[name]
    except KeyError:
        raise KeyError(f"unknown simulator preset {name!r} (known: {', '.join(PRESETS)})") from None
