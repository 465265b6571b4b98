"""Registers BeautyMap (native, offline) through the method hook. docs/methods/beautymap.md has the details."""

from __future__ import annotations

from dynbench import hookimpl
from dynbench.harness.methods import MethodSpec, Parameter, native_command

# Defaults: the published build (MKJia/BeautyMap 98bce4a): main.py's command-line defaults (the
# first three, Table II's count) and lib/bee_tree.py's constants (fixed there, not counted).
PARAMETERS = (
    Parameter("dis_range", "float", 40.0, "side [m] of the square query window centred on the sensor (matrix order = dis_range / xy_resolution)", range=(0.01, 100000.0)),
    Parameter("xy_resolution", "float", 1.0, "edge [m] of an x-y cell", range=(0.01, 100.0)),
    Parameter("h_res", "float", 0.5, "height [m] of a bin of a cell's column (must exceed min_z_res)", range=(0.01, 100.0)),
    Parameter("max_height", "int", 32, "MAX_HEIGHT: bins per column; bin max_height - 1 is folded into max_height - 2", range=(4, 62), tunable=False),
    Parameter("min_z_res", "float", 0.1, "MIN_Z_RES: floor [m] of the fine sub-bin height max(min_z_res, h_res / (max_height - 1))", range=(0.001, 100.0), tunable=False),
    Parameter("ground_ratio", "float", 0.85, "GPNR: share of a ground bin's points, counted bottom up, that stays ground; sub-bins above are dynamic", range=(0.0, 1.0), tunable=False),
    Parameter("range_of_sight", "float", 15.0, "RANGE_OF_SIGHT [m]: beyond it a cell without scan ground is never triggered", range=(0.0, 100000.0), tunable=False),
    Parameter("blind_range", "float", 2.0, "[m] the square of int(blind_range / xy_resolution) + 1 cells each side of the sensor is never triggered", range=(0.0, 100000.0), tunable=False),
    Parameter("median_window", "int", 5, "coarse ground: side of the window of lower-index cells whose min z give the median and MAD", range=(0, 100), tunable=False),
    Parameter("median_valid_share", "float", 0.6, "coarse ground: share of the window's cells that must hold map points", range=(0.0, 1.0), tunable=False),
    Parameter("mad_factor", "float", 3.0, "coarse ground: a cell's min z is clamped to median +- this x MAD (below: an outlier cell)", range=(0.0, 1000.0), tunable=False),
)

PRESETS = {
    # The README's setting for the semi-indoor sequence.
    "semi_indoor": {"dis_range": 10.0, "xy_resolution": 0.5, "h_res": 0.2},
}

BEAUTYMAP = MethodSpec(
    name="beautymap",
    version="1",
    description="BeautyMap (Jia et al. 2024): binary-encoded column matrices; map bins a scan sees empty are removed, with static restoration and a fine ground split.",
    command=native_command("dynbench_beautymap"),
    parameters=PARAMETERS,
    offline=True,
    output="cleaned_map",
    presets=PRESETS,
)


@hookimpl
def register_methods(register) -> None:
    register(BEAUTYMAP)
