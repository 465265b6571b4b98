"""Registers the sanity baselines through the method hook, like any other plugin."""

from __future__ import annotations

from dynbench import hookimpl
from dynbench.harness.methods import MethodSpec, native_command

KEEP_ALL = MethodSpec(
    name="keep_all",
    version="1",
    description="Keeps every point: SA = 100, DA = 0. The floor every method must beat.",
    command=native_command("dynbench_keep_all"),
    offline=False,
    output="cleaned_map",
    # Its SA of 100 is trivially the best; bolding it in a table would mislead.
    ranked=False,
    timeout_s=600,
)

ORACLE = MethodSpec(
    name="oracle",
    version="1",
    description="Labels every point from the ground truth (SA = DA = 100); tests the metric path only.",
    command=("{python}", "-m", "dynbench.plugins.baselines.oracle", "{seq}", "{params}", "{out}"),
    offline=False,
    output="labels",
    ranked=False,
    needs_ground_truth=True,
    timeout_s=600,
)


@hookimpl
def register_methods(register) -> None:
    register(KEEP_ALL)
    register(ORACLE)
