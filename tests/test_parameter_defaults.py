"""A native method's result is decided by its spec's parameters, never by the C++ defaults.

Each native method keeps defaults in its C++ ``Config`` too (for direct runs). The harness writes
every parameter of the spec into the parameters file, and the binaries report each key they read
with a built-in default because the file lacked it (``Params::defaulted_keys``, printed by
``run_main`` as "not given"). Run with the defaults and with every preset, no key may be missing:
otherwise a C++ default that nothing ties to the spec would silently decide the result.
"""

from __future__ import annotations

import pytest

from dynbench.adapters.run import LOG_FILE, run_method
from dynbench.datasets.io import write_sequence
from dynbench.datasets.simulator.generate import generate_sequence
from dynbench.harness.registry import get_registry

NATIVE_METHODS = sorted(m.name for m in get_registry().methods if m.command and m.command[0].startswith("{bin}"))


@pytest.fixture(scope="module")
def small_sequence(tmp_path_factory):
    seq = tmp_path_factory.mktemp("seq") / "semi-indoor-2"
    write_sequence(generate_sequence("semi-indoor", seed=3, frames=2), seq, encoding="pcd")
    return seq


def test_every_reference_method_is_checked():
    assert {"keep_all", "removert", "erasor", "octomap", "octomap_g", "octomap_gf"} <= set(NATIVE_METHODS)


@pytest.mark.parametrize("method", NATIVE_METHODS)
def test_the_spec_gives_every_parameter_the_binary_reads(method, small_sequence, tmp_path):
    spec = get_registry().methods[method]
    for preset in (None, *spec.presets):
        out = tmp_path / (preset or "default")
        run = run_method(spec, small_sequence, out, preset=preset)
        assert run.ok, f"{method} --preset {preset}: {run.reason}\n{run.log_tail}"
        log = (out / LOG_FILE).read_text()
        missing = [line for line in log.splitlines() if "not given: the built-in default" in line]
        assert not missing, f"{method} (preset {preset}): the spec lacks parameters the binary reads:\n" + "\n".join(missing)
        unused = [line for line in log.splitlines() if "unused parameter" in line]
        assert not unused, f"{method} (preset {preset}): the binary ignores spec parameters:\n" + "\n".join(unused)


def test_a_parameter_missing_from_the_spec_is_reported(small_sequence, tmp_path):
    """The check above can fail: drop one parameter from erasor's spec and the binary says so."""
    from dataclasses import replace

    spec = get_registry().methods["erasor"]
    dropped = next(p for p in spec.parameters if p.name == "max_range")
    partial = replace(spec, parameters=tuple(p for p in spec.parameters if p is not dropped), presets={})
    run = run_method(partial, small_sequence, tmp_path / "out")
    assert run.ok, run.reason
    assert "parameter 'max_range' not given: the built-in default was used" in (tmp_path / "out" / LOG_FILE).read_text()
