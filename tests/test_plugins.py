"""The plugin core: built-ins, entry-point plugins, broken plugins, the env switches."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pluggy
import pytest

from dynbench.harness import hookspecs
from dynbench.harness.errors import PluginError
from dynbench.harness.methods import MethodSpec
from dynbench.harness.plugins import BUILTIN_PLUGINS, build_plugin_host
from dynbench.harness.registry import build_registry

DYNBENCH = Path(sys.executable).with_name("dynbench")

GOOD_PLUGIN = '''
from dynbench import hookimpl
from dynbench.harness.methods import MethodSpec

@hookimpl
def register_methods(register):
    register(MethodSpec(name="tp_echo", version="2.1", description="third-party test method",
                        command=("{python}", "-c", "pass")))

@hookimpl
def register_commands(cli):
    import click

    @cli.command("tp-hello")
    def hello():
        click.echo("hello from a plugin")
'''


def _install_fake_distribution(site: Path, dist: str, version: str, entry_points: dict[str, str],
                               modules: dict[str, str]) -> None:
    """A real installed distribution on disk: dist-info with entry_points.txt, plus its modules."""
    info = site / f"{dist}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    lines = "\n".join(f"{name} = {target}" for name, target in entry_points.items())
    (info / "entry_points.txt").write_text(f"[dynbench]\n{lines}\n")
    for module, source in modules.items():
        (site / f"{module}.py").write_text(textwrap.dedent(source))


@pytest.fixture()
def plugin_site(tmp_path: Path) -> Path:
    site = tmp_path / "site"
    _install_fake_distribution(site, "dynbench_good", "2.1", {"good": "good_plugin"}, {"good_plugin": GOOD_PLUGIN})
    _install_fake_distribution(
        site, "dynbench_broken", "0.1", {"broken": "broken_plugin"},
        {"broken_plugin": "raise ImportError('missing dependency: libfoo')\n"},
    )
    _install_fake_distribution(
        site, "dynbench_typo", "0.3", {"typo": "typo_plugin"},
        {"typo_plugin": "from dynbench import hookimpl\n\n@hookimpl\ndef register_method(register):\n    pass\n"},
    )
    return site


def _cli(site: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if not k.startswith("DYNBENCH_")}
    full_env.update(PYTHONPATH=str(site), **env)
    return subprocess.run([str(DYNBENCH), *args], capture_output=True, text=True, env=full_env, timeout=120)


def test_builtins_are_ordinary_plugins():
    host = build_plugin_host()
    names = {p.name for p in host.plugins() if p.builtin}
    assert names == set(BUILTIN_PLUGINS)
    assert all(p.version for p in host.plugins() if p.builtin)


def test_entry_point_plugin_registers_a_method_and_broken_ones_are_named(plugin_site: Path):
    result = _cli(plugin_site, "plugins", "--json")
    assert result.returncode == 0, result.stderr
    payload = json.loads(result.stdout)
    loaded = {p["name"]: p for p in payload["plugins"]}
    assert loaded["good"]["version"] == "2.1"
    assert loaded["good"]["hooks"] == ["register_commands", "register_methods"]
    failed = {f["name"]: f["error"] for f in payload["failed"]}
    assert "missing dependency: libfoo" in failed["broken"]
    assert "register_method" in failed["typo"]  # caught by check_pending, named by hook
    assert "warning: plugin 'broken' failed to load" in result.stderr

    methods = json.loads(_cli(plugin_site, "methods", "--json").stdout)
    echo = next(m for m in methods if m["name"] == "tp_echo")
    assert echo["source"] == "good" and echo["version"] == "2.1"
    assert _cli(plugin_site, "tp-hello").stdout.strip() == "hello from a plugin"


def test_disable_autoload_loads_builtins_only(plugin_site: Path):
    payload = json.loads(_cli(plugin_site, "plugins", "--json", DYNBENCH_DISABLE_PLUGIN_AUTOLOAD="1").stdout)
    assert {p["name"] for p in payload["plugins"]} == set(BUILTIN_PLUGINS)
    assert payload["failed"] == []


def test_allow_list_loads_only_the_named_plugins(plugin_site: Path):
    payload = json.loads(_cli(plugin_site, "plugins", "--json", DYNBENCH_LOAD_PLUGINS="good").stdout)
    third_party = {p["name"] for p in payload["plugins"] if not p["builtin"]}
    assert third_party == {"good"}
    assert payload["failed"] == []
    by_distribution = json.loads(
        _cli(plugin_site, "plugins", "--json", DYNBENCH_LOAD_PLUGINS="dynbench_typo").stdout
    )
    assert [f["name"] for f in by_distribution["failed"]] == ["typo"]


def test_a_name_registered_twice_names_both_plugins_and_keeps_the_first():
    class Duplicate:
        @staticmethod
        @pluggy.HookimplMarker("dynbench")
        def register_methods(register):
            register(MethodSpec(name="keep_all", version="9", description="clash", command=("true",)))
            register(MethodSpec(name="dup_other", version="1", description="fine", command=("true",)))

    host = build_plugin_host(extra_plugins=(Duplicate,))
    registry = build_registry(host)
    assert registry.methods["keep_all"].source == "dynbench.plugins.baselines.plugin"
    assert registry.methods["keep_all"].version != "9"
    assert "dup_other" in registry.methods  # the plugin's other registration stands
    [failure] = host.failures
    assert failure.name == "Duplicate"
    assert "keep_all" in failure.error and "dynbench.plugins.baselines.plugin" in failure.error


def test_a_plugin_that_raises_or_registers_garbage_is_reported_and_the_rest_works():
    class Raises:
        @staticmethod
        @pluggy.HookimplMarker("dynbench")
        def register_datasets(register):
            raise RuntimeError("no network")

    class Garbage:
        @staticmethod
        @pluggy.HookimplMarker("dynbench")
        def register_metrics(register):
            register("not a spec")

    host = build_plugin_host(extra_plugins=(Raises, Garbage))
    registry = build_registry(host)
    assert {f.name: f.error for f in host.failures} == {
        "Raises": "register_datasets: RuntimeError: no network",
        "Garbage": "register_metrics: plugin 'Garbage' registered a str, not a metric spec",
    }
    assert "synthetic/kitti-urban" in registry.datasets and "pointwise" in registry.metrics


def test_an_implementation_with_fewer_arguments_than_the_spec_is_called():
    """Hooks gain arguments over time; pluggy passes an implementation only those it names."""
    seen = []

    class OldStyle:
        @staticmethod
        @pluggy.HookimplMarker("dynbench")
        def register_methods():
            seen.append("called")

    host = build_plugin_host(extra_plugins=(OldStyle,))
    build_registry(host)
    assert seen == ["called"] and host.failures == []


BROKEN_AT_REGISTRATION = '''
from dynbench import hookimpl

@hookimpl
def register_methods(register):
    raise ValueError("this plugin is broken")

@hookimpl
def register_commands(cli):
    raise ValueError("and its commands too")
'''


def test_a_plugin_raising_in_its_hooks_does_not_break_the_cli(tmp_path: Path):
    site = tmp_path / "site"
    _install_fake_distribution(site, "dynbench_raises", "0.3", {"raises": "raises_plugin"},
                               {"raises_plugin": BROKEN_AT_REGISTRATION})
    result = _cli(site, "plugins", "--json")
    assert result.returncode == 0, result.stderr
    failed = [f for f in json.loads(result.stdout)["failed"] if f["name"] == "raises"]
    assert {f["distribution"] for f in failed} == {"dynbench_raises"}
    assert [f["error"].split(":")[0] for f in failed] == ["register_methods", "register_commands"]
    assert "this plugin is broken" in failed[0]["error"]
    assert "warning: plugin 'raises' failed to load: register_methods: ValueError" in result.stderr
    assert "register_commands: ValueError: and its commands too" in result.stderr
    methods = _cli(site, "methods", "--json")
    assert methods.returncode == 0 and "keep_all" in methods.stdout


def test_every_hookspec_is_typed_and_documented():
    specs = [f for name, f in inspect.getmembers(hookspecs, inspect.isfunction) if name.startswith("register_")]
    assert {f.__name__ for f in specs} == {"register_datasets", "register_methods", "register_metrics",
                                           "register_commands"}
    docs = (Path(__file__).parents[1] / "docs" / "plugins.md").read_text()
    for spec in specs:
        assert spec.__doc__ and "Called" in spec.__doc__, spec.__name__
        signature = inspect.signature(spec)
        assert all(p.annotation is not inspect.Parameter.empty for p in signature.parameters.values())
        assert signature.return_annotation is not inspect.Parameter.empty
        assert f"`{spec.__name__}(" in docs, f"{spec.__name__} is not documented in docs/plugins.md"
