"""The plugin manager: built-ins, then third-party plugins from the ``dynbench`` entry points.

Environment switches (the same idea as pytest's and llm's):

- ``DYNBENCH_DISABLE_PLUGIN_AUTOLOAD=1``: load no third-party plugin, only the built-ins;
- ``DYNBENCH_LOAD_PLUGINS=a,b``: load only the entry points (or distributions) named; an empty
  value loads none.

A plugin that fails to import, implements a hook the specs do not have, raises in a hook or
registers something invalid (a wrong type, a name another plugin has) is recorded in
:attr:`PluginHost.failures` with its name; the others still load.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from types import ModuleType

import pluggy

import dynbench
from dynbench.harness import hookspecs

PROJECT_NAME = "dynbench"
ENTRY_POINT_GROUP = "dynbench"
DISABLE_AUTOLOAD_ENV = "DYNBENCH_DISABLE_PLUGIN_AUTOLOAD"
ALLOW_LIST_ENV = "DYNBENCH_LOAD_PLUGINS"

#: Built-in plugins, registered by module name exactly like third-party ones.
BUILTIN_PLUGINS: tuple[str, ...] = (
    "dynbench.plugins.metrics.plugin",
    "dynbench.plugins.baselines.plugin",
    "dynbench.plugins.erasor.plugin",
    "dynbench.plugins.removert.plugin",
    "dynbench.plugins.beautymap.plugin",
    "dynbench.plugins.octomap.plugin",
    "dynbench.plugins.dufomap.plugin",
    "dynbench.datasets.plugin",
    "dynbench.harness.user_methods",
)


@dataclass(frozen=True)
class PluginInfo:
    name: str
    version: str
    hooks: tuple[str, ...]
    builtin: bool
    distribution: str | None = None


@dataclass(frozen=True)
class PluginFailure:
    name: str
    error: str
    distribution: str | None = None


@dataclass
class PluginHost:
    pm: pluggy.PluginManager
    failures: list[PluginFailure] = field(default_factory=list)
    _meta: dict[str, tuple[str, bool, str | None]] = field(default_factory=dict)

    def distribution_of(self, name: str) -> str | None:
        return self._meta.get(name, ("", False, None))[2]

    def plugins(self) -> list[PluginInfo]:
        infos = []
        for name, plugin in self.pm.list_name_plugin():
            version, builtin, dist = self._meta.get(name, ("", False, None))
            hooks = tuple(sorted(h.name for h in self.pm.get_hookcallers(plugin) or ()))
            infos.append(PluginInfo(name, version, hooks, builtin, dist))
        return sorted(infos, key=lambda p: (not p.builtin, p.name))


def _autoload_allowed(names: tuple[str, ...]) -> bool:
    if os.environ.get(DISABLE_AUTOLOAD_ENV, "").strip() not in ("", "0", "false", "False"):
        return False
    allow = os.environ.get(ALLOW_LIST_ENV)
    if allow is None:
        return True
    allowed = {n.strip() for n in allow.split(",") if n.strip()}
    return any(n in allowed for n in names if n)


def _register(host: PluginHost, plugin: ModuleType | object, name: str) -> None:
    """Register one plugin and check its hooks; unregister it again if the check fails."""
    host.pm.register(plugin, name=name)
    try:
        host.pm.check_pending()
    except pluggy.PluginValidationError as err:
        host.pm.unregister(name=name)
        raise err


def build_plugin_host(extra_plugins: tuple[object, ...] = ()) -> PluginHost:
    """Create a plugin manager with the specs, the built-ins, entry points and ``extra_plugins``."""
    pm = pluggy.PluginManager(PROJECT_NAME)
    pm.add_hookspecs(hookspecs)
    host = PluginHost(pm)

    for module_name in BUILTIN_PLUGINS:
        _register(host, importlib.import_module(module_name), module_name)
        host._meta[module_name] = (dynbench.__version__, True, "dynbench")

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        dist_name = ep.dist.name if ep.dist is not None else None
        dist_version = ep.dist.version if ep.dist is not None else ""
        if pm.has_plugin(ep.name) or not _autoload_allowed((ep.name, dist_name or "")):
            continue
        try:
            _register(host, ep.load(), ep.name)
        except Exception as err:  # a broken plugin must never hide the others
            host.failures.append(PluginFailure(ep.name, f"{type(err).__name__}: {err}", dist_name))
            continue
        host._meta[ep.name] = (dist_version, False, dist_name)

    for plugin in extra_plugins:
        name = getattr(plugin, "__name__", None) or repr(plugin)
        _register(host, plugin, name)
        host._meta[name] = ("", False, None)
    return host
