"""Registers DUFOMap (native, online) through the method hook. docs/methods/dufomap.md has the details."""

from __future__ import annotations

from dynbench import hookimpl
from dynbench.harness.methods import MethodSpec, Parameter, native_command

# Defaults: assets/config.toml of KTH-RPL/dufomap 4f1cdbf, the file the DynamicMap benchmark's
# build runs with. The paper's three parameters (v, d_p, d_s) are the tunable ones; the file's
# [integration] section ("no need to modify") and the switches are not counted.
PARAMETERS = (
    Parameter("resolution", "float", 0.1, "voxel edge length v of the map (m)", range=(0.01, 10.0)),
    Parameter("inflate_unknown", "int", 1, "d_p: a voxel is void only if its whole (2 d_p + 1)^3 neighbourhood was passed by free rays (voxels; the build handles 0-4)", range=(0, 4)),
    Parameter("inflate_hits_dist", "float", 0.2, "d_s: length of the hit band in front of each ray goal that free rays stop at (m)", range=(0.0, 10.0)),
    Parameter("inflate_unknown_compensation", "bool", True, "free rays go on d_p voxels past where they stop, so the erosion does not eat the space in front of the band", tunable=False),
    Parameter("ray_passthrough_hits", "bool", False, "free rays pass through hit bands (of other goals) instead of stopping at the first", tunable=False),
    Parameter("down_sampling_method", "str", "center", "ray goals: one per occupied voxel at its centre, every point, the voxel's centroid, or its point nearest the centre", choices=("none", "center", "centroid", "uniform"), tunable=False),
    Parameter("min_range", "float", 0.2, "points nearer the sensor than this are dropped (ego points; m)", range=(0.0, 1000.0), tunable=False),
    Parameter("max_range", "float", -1.0, "free rays end this far from the sensor (m); -1: unlimited", range=(-1.0, 100000.0), tunable=False),
    Parameter("only_valid", "bool", False, "with max_range >= 0: points beyond it are not integrated at all (still output) instead of having their rays cut", tunable=False),
    Parameter("online", "bool", False, "DUFOMap*: each scan's points are answered from the map right after that scan, not after the whole sequence", tunable=False),
    Parameter("threads", "int", 0, "threads; 0: all cores (the result is the same for any count)", range=(0, 256), tunable=False),
)

PRESETS = {
    # KTH-RPL/dufomap main.py (and the benchmark's methods/dufomap/main.py): dufomap(0.1, 0.2, 2)
    # with points outside 0.2-50 m masked out of the integration but all points output.
    "python_main": {"inflate_unknown": 2, "max_range": 50.0, "only_valid": True},
    # DUFOMap* of the paper's Table I: online, no later scan can clear a point.
    "online": {"online": True},
}

DUFOMAP = MethodSpec(
    name="dufomap",
    version="1",
    description="DUFOMap (Duberg et al. 2024): void regions by ray casting; points ever inside a void voxel are removed.",
    command=native_command("dynbench_dufomap"),
    parameters=PARAMETERS,
    offline=False,
    output="cleaned_map",
    presets=PRESETS,
    timeout_s=7200,
)


@hookimpl
def register_methods(register) -> None:
    register(DUFOMAP)
