"""Everything the plugins registered: datasets, methods and metrics, looked up by name."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Callable, Generic, Iterator, TypeVar

from dynbench.harness.datasets import DatasetSpec
from dynbench.harness.errors import PluginError
from dynbench.harness.methods import MethodSpec
from dynbench.harness.metrics import MetricSpec
from dynbench.harness.plugins import PluginFailure, PluginHost, build_plugin_host

Spec = TypeVar("Spec", DatasetSpec, MethodSpec, MetricSpec)


@dataclass
class Catalogue(Generic[Spec]):
    kind: str
    items: dict[str, Spec] = field(default_factory=dict)

    def add(self, spec: Spec, source: str) -> None:
        if not isinstance(spec, (DatasetSpec, MethodSpec, MetricSpec)):
            raise PluginError(f"plugin {source!r} registered a {type(spec).__name__}, not a {self.kind} spec")
        if spec.name in self.items:
            other = self.items[spec.name].source
            raise PluginError(f"{self.kind} {spec.name!r} is registered by both {other!r} and {source!r}")
        self.items[spec.name] = replace(spec, source=source)

    def __getitem__(self, name: str) -> Spec:
        try:
            return self.items[name]
        except KeyError:
            known = ", ".join(sorted(self.items)) or "none"
            raise PluginError(f"unknown {self.kind} {name!r} (known: {known})") from None

    def __contains__(self, name: object) -> bool:
        return name in self.items

    def __iter__(self) -> Iterator[Spec]:
        return iter(sorted(self.items.values(), key=lambda s: s.name))

    def __len__(self) -> int:
        return len(self.items)


@dataclass
class Registry:
    host: PluginHost
    datasets: Catalogue[DatasetSpec]
    methods: Catalogue[MethodSpec]
    metrics: Catalogue[MetricSpec]


def call_each_plugin(host: PluginHost, hook_name: str, before: Callable[[str], None] | None = None,
                     **kwargs) -> None:
    """Call ``hook_name`` on one plugin at a time (``before(plugin name)`` first), through pluggy's
    hook caller, so an implementation may take fewer arguments than the spec. Plugins are called
    in the order they were registered (the built-ins first), so a name clash keeps the built-in.

    A plugin whose implementation raises is recorded in ``host.failures`` under its name; what it
    did before it raised stays, and the others are still called.
    """
    impls = getattr(host.pm.hook, hook_name).get_hookimpls()  # in registration order
    for impl in impls:
        if before is not None:
            before(impl.plugin_name)
        others = [i.plugin for i in impls if i.plugin is not impl.plugin]
        try:
            host.pm.subset_hook_caller(hook_name, remove_plugins=others)(**kwargs)
        except Exception as err:  # a broken plugin must never take the others down
            host.failures.append(PluginFailure(impl.plugin_name, f"{hook_name}: {type(err).__name__}: {err}",
                                               host.distribution_of(impl.plugin_name)))


def _collect(host: PluginHost, hook_name: str, catalogue: Catalogue) -> None:
    """Every spec the plugins register, each attributed to its plugin. A wrong type or a name taken
    already is that plugin's failure (the first registration keeps the name); the rest is kept."""
    current = [""]

    def register(spec) -> None:
        try:
            catalogue.add(spec, current[0])
        except PluginError as err:
            host.failures.append(PluginFailure(current[0], f"{hook_name}: {err}", host.distribution_of(current[0])))

    call_each_plugin(host, hook_name, before=lambda name: current.__setitem__(0, name), register=register)


def build_registry(host: PluginHost | None = None) -> Registry:
    host = host or build_plugin_host()
    registry = Registry(host, Catalogue("dataset"), Catalogue("method"), Catalogue("metric"))
    _collect(host, "register_datasets", registry.datasets)
    _collect(host, "register_methods", registry.methods)
    _collect(host, "register_metrics", registry.metrics)
    return registry


@lru_cache(maxsize=1)
def get_registry() -> Registry:
    """The process-wide registry, built on first use (never at import time)."""
    return build_registry()
