"""dynbench's deterministic ray-cast LiDAR simulator (see docs/simulator.md).

    from dynbench.datasets.simulator import simulate, PRESETS
    sim = simulate("kitti-urban", seed=0)          # Simulation: .sequence, .scene, ...
    seq = generate_sequence("semi-indoor", seed=1)  # just the Sequence

The generator's names are imported on first use, not with the package: the ray caster pulls in
open3d (half a second), and listing the presets (every CLI start registers them as datasets) or
finding an already generated sequence in the cache needs none of it.
"""

from __future__ import annotations

import importlib

from dynbench.datasets.simulator.presets import PRESETS, SCALES, Preset, get_preset
from dynbench.datasets.simulator.version import GENERATOR_VERSION

_GENERATOR_NAMES = ("Simulation", "build_scene", "generate_sequence", "simulate")

__all__ = ["GENERATOR_VERSION", "PRESETS", "SCALES", "Preset", "get_preset", *_GENERATOR_NAMES]


def __getattr__(name: str):
    if name in _GENERATOR_NAMES:
        return getattr(importlib.import_module("dynbench.datasets.simulator.generate"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
