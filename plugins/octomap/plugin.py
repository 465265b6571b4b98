"""Registers Octomap, Octomap w G and Octomap w GF (seed paper Section III.C, Table II).

Each is its own method with its own parameter list: 5, 8 and 10 tunable parameters, the seed
benchmark's defaults. The native binaries are built from plugins/octomap/ (docs/methods/octomap.md).
"""

from __future__ import annotations

from dynbench import hookimpl
from dynbench.harness.methods import MethodSpec, Parameter, native_command

VERSION = "2"

OCTOMAP_PARAMETERS = (
    Parameter("resolution", "float", 0.1, "voxel edge length of the octree (m)", range=(0.01, 10.0)),
    Parameter("prob_hit", "float", 0.7, "occupancy probability of a voxel holding a ray's end point", range=(0.5001, 0.9999)),
    Parameter("prob_miss", "float", 0.4, "occupancy probability of a voxel a ray passes through", range=(0.0001, 0.4999)),
    Parameter("clamping_min", "float", 0.12, "lower clamping bound of a voxel's occupancy probability", range=(0.0001, 0.4999)),
    Parameter("clamping_max", "float", 0.97, "upper clamping bound of a voxel's occupancy probability", range=(0.5001, 0.9999)),
)

GROUND_PARAMETERS = (
    Parameter("ground_distance_threshold", "float", 0.04, "RANSAC inlier band of the ground plane (m)", range=(0.001, 1.0)),
    Parameter("ground_angle_threshold", "float", 0.15, "largest tilt of the ground plane from horizontal (rad)", range=(0.001, 1.5)),
    Parameter("ground_plane_distance", "float", 0.15, "ground_method = plane_distance only (the published build reads it, never uses it): largest distance of the ground plane from the base frame (m)", range=(0.001, 10.0)),
)

FILTER_PARAMETERS = (
    Parameter("sor_mean_k", "int", 50, "neighbours of the statistical outlier removal's mean distance", range=(1, 10000)),
    Parameter("sor_std_multiplier", "float", 1.0, "outlier threshold: mean + this many standard deviations", range=(-10.0, 100.0)),
)

# How the published build does things (Kin-Zhang/octomap feat/benchmark b7bda79) against what it
# meant to do; not tunable: each correction is a preset below (docs/methods/octomap.md).
UPDATE_RULE = Parameter(
    "update_rule", "str", "miss_then_hit",
    "a voxel both on a ray and at a ray's end in one scan: a miss then a hit (published), or the hit only",
    choices=("miss_then_hit", "hit_wins"), tunable=False,
)
GROUND_METHOD = Parameter(
    "ground_method", "str", "largest_plane",
    "ground: PCL's RANSAC plane wherever it is (published), or the horizontal plane at the base frame",
    choices=("largest_plane", "plane_distance"), tunable=False,
)
SOR_PARAMETERS = Parameter(
    "sor_parameters", "str", "swapped",
    "the filter gets k = sor_std_multiplier and sor_mean_k sigma (published), or the parameters as named",
    choices=("swapped", "as_configured"), tunable=False,
)

PARAMETER_PRECISION = Parameter(
    "parameter_precision", "str", "float",
    "the real-valued parameters held in float (published: resolution 0.1 is 0.100000001490116) or in double",
    choices=("float", "double"), tunable=False,
)

SETTING_PARAMETERS = (
    Parameter("threads", "int", 0, "threads (and octree shards); 0: all cores", range=(0, 256), tunable=False),
    Parameter("prune_interval", "int", 5, "prune the octrees every n scans; 0: never (memory only, same result)", range=(0, 1_000_000), tunable=False),
    Parameter("profile", "bool", False, "also write profile.csv: per-frame time of each stage", tunable=False),
)

GROUND_SETTING_PARAMETERS = (
    Parameter("sensor_height", "float", -1.0, "sensor height above the ground (m); negative: measured on the first scan", range=(-1.0, 100.0), tunable=False),
    Parameter("ransac_max_iterations", "int", 50, "RANSAC iterations at most (PCL's default)", range=(1, 1_000_000), tunable=False),
)

_COMMON = dict(version=VERSION, offline=False, output="cleaned_map", timeout_s=7200)

#: Corrections of the published build's quirks, each alone, and all together (`corrected`: the
#: behaviour dynbench had before it reproduced the published build).
OCTOMAP_PRESETS = {
    "hit_wins": {"update_rule": "hit_wins"},
    "double_parameters": {"parameter_precision": "double"},
    "corrected": {"update_rule": "hit_wins", "parameter_precision": "double"},
}
OCTOMAP_G_PRESETS = {
    **{k: v for k, v in OCTOMAP_PRESETS.items() if k != "corrected"},
    "ground_by_plane_distance": {"ground_method": "plane_distance"},
    "corrected": {"update_rule": "hit_wins", "parameter_precision": "double", "ground_method": "plane_distance"},
}
OCTOMAP_GF_PRESETS = {
    **{k: v for k, v in OCTOMAP_G_PRESETS.items() if k != "corrected"},
    "sor_as_configured": {"sor_parameters": "as_configured"},
    "corrected": {
        "update_rule": "hit_wins", "parameter_precision": "double", "ground_method": "plane_distance",
        "sor_parameters": "as_configured",
    },
}

OCTOMAP = MethodSpec(
    name="octomap",
    description="Octomap occupancy mapping (Hornung et al.): points in occupied voxels are kept.",
    command=native_command("dynbench_octomap"),
    parameters=OCTOMAP_PARAMETERS + (UPDATE_RULE, PARAMETER_PRECISION) + SETTING_PARAMETERS,
    presets=OCTOMAP_PRESETS,
    **_COMMON,
)

OCTOMAP_G = MethodSpec(
    name="octomap_g",
    description="Octomap w G: RANSAC ground points only clear space and are always kept.",
    command=native_command("dynbench_octomap_g"),
    parameters=OCTOMAP_PARAMETERS + GROUND_PARAMETERS + (UPDATE_RULE, PARAMETER_PRECISION, GROUND_METHOD) + SETTING_PARAMETERS
    + GROUND_SETTING_PARAMETERS,
    presets=OCTOMAP_G_PRESETS,
    **_COMMON,
)

OCTOMAP_GF = MethodSpec(
    name="octomap_gf",
    description="Octomap w GF: statistical outlier removal, then Octomap w G; dropped noise is removed.",
    command=native_command("dynbench_octomap_gf"),
    parameters=OCTOMAP_PARAMETERS + GROUND_PARAMETERS + FILTER_PARAMETERS
    + (UPDATE_RULE, PARAMETER_PRECISION, GROUND_METHOD, SOR_PARAMETERS) + SETTING_PARAMETERS + GROUND_SETTING_PARAMETERS,
    presets=OCTOMAP_GF_PRESETS,
    **_COMMON,
)

METHODS = (OCTOMAP, OCTOMAP_G, OCTOMAP_GF)


@hookimpl
def register_methods(register) -> None:
    for spec in METHODS:
        register(spec)
