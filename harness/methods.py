"""What a method is, as the harness sees it: a named, versioned spec run as a subprocess."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal, Mapping

from dynbench.harness.errors import DynbenchError
from dynbench.harness.method_environment import MethodEnvironment

ParameterType = Literal["int", "float", "bool", "str", "int_list", "float_list"]
OutputKind = Literal["cleaned_map", "labels", "scores"]
InputEncoding = Literal["pcd", "parquet"]

PARAMETER_TYPES: tuple[str, ...] = ("int", "float", "bool", "str", "int_list", "float_list")
OUTPUT_KINDS: tuple[str, ...] = ("cleaned_map", "labels", "scores")
INPUT_ENCODINGS: tuple[str, ...] = ("pcd", "parquet")

#: Placeholders a command template may use; each is replaced by one argument.
COMMAND_PLACEHOLDERS = ("{python}", "{bin}", "{seq}", "{params}", "{out}", "{device}", "{threads}")


@dataclass(frozen=True)
class Parameter:
    """One method parameter. ``tunable=False`` ones are not counted in the runtime table."""

    name: str
    type: ParameterType
    default: Any
    doc: str
    range: tuple[float, float] | None = None
    choices: tuple[Any, ...] | None = None
    tunable: bool = True

    def __post_init__(self) -> None:
        if self.type not in PARAMETER_TYPES:
            raise DynbenchError(f"parameter {self.name!r}: unknown type {self.type!r}")
        object.__setattr__(self, "default", self.coerce(self.default))

    def coerce(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type, or raise naming the parameter."""
        try:
            converted = _COERCERS[self.type](value)
        except (TypeError, ValueError) as err:
            raise DynbenchError(f"parameter {self.name!r}: expected {self.type}, got {value!r}") from err
        for number in converted if isinstance(converted, tuple) else (converted,):
            if isinstance(number, float) and not math.isfinite(number):
                raise DynbenchError(f"parameter {self.name!r}: {value!r} is not finite")
            if self.range is not None and not isinstance(number, (bool, str)):
                low, high = self.range
                if not low <= number <= high:
                    raise DynbenchError(
                        f"parameter {self.name!r}: {number!r} is outside its range [{low}, {high}]"
                    )
        if self.choices is not None and converted not in self.choices:
            raise DynbenchError(f"parameter {self.name!r}: {value!r} is not one of {list(self.choices)}")
        return converted


def _to_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
        return value.lower() in ("true", "1", "yes")
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    raise ValueError(value)


def _to_int(value: Any) -> int:
    if isinstance(value, bool):
        raise TypeError(value)
    if isinstance(value, float) and not value.is_integer():
        raise ValueError(value)
    return int(value)


def _to_float(value: Any) -> float:
    if isinstance(value, bool):
        raise TypeError(value)
    return float(value)


def _to_list(item: Any):
    def convert(value: Any) -> tuple:
        if isinstance(value, str):
            value = [v for v in value.replace(",", " ").split()]
        return tuple(item(v) for v in value)

    return convert


_COERCERS = {
    "int": _to_int,
    "float": _to_float,
    "bool": _to_bool,
    "str": str,
    "int_list": _to_list(_to_int),
    "float_list": _to_list(_to_float),
}


def native_command(binary: str) -> tuple[str, ...]:
    """The command of a native method built with dynbench: every such binary takes the sequence,
    the parameters file and the output folder (``dynbench::run_main``, docs/native.md)."""
    return (f"{{bin}}/{binary}", "{seq}", "{params}", "{out}")


@dataclass(frozen=True)
class MethodSpec:
    """A method the harness can run.

    ``command`` is an argument template (no shell): ``{python}`` is the harness's interpreter,
    ``{bin}`` the folder of the native binaries built with dynbench, ``{seq}`` the staged input
    sequence, ``{params}`` the parameters file (TOML), ``{out}`` the folder the method writes to,
    ``{device}`` the device it runs on and ``{threads}`` its thread count. ``environment`` says
    which interpreter or conda env runs it and which devices it can use.
    """

    name: str
    version: str
    description: str
    command: tuple[str, ...]
    parameters: tuple[Parameter, ...] = ()
    offline: bool = False
    output: OutputKind = "cleaned_map"
    input_encoding: InputEncoding = "pcd"
    env: Mapping[str, str] = field(default_factory=dict)
    environment: MethodEnvironment = field(default_factory=MethodEnvironment)
    presets: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    timeout_s: float = 3600.0
    #: ``False`` for sanity baselines such as the oracle: never put in a ranked table.
    ranked: bool = True
    #: Only the oracle baseline may see the ground truth; the adapter stages it for no one else.
    needs_ground_truth: bool = False
    #: Filled in by the registry: the plugin that registered this method.
    source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "command", tuple(self.command))
        object.__setattr__(self, "parameters", tuple(self.parameters))
        object.__setattr__(self, "env", MappingProxyType(dict(self.env)))
        object.__setattr__(self, "presets", MappingProxyType({k: dict(v) for k, v in self.presets.items()}))
        if not self.name or any(c.isspace() for c in self.name):
            raise DynbenchError(f"method name {self.name!r} must be non-empty without spaces")
        if self.output not in OUTPUT_KINDS:
            raise DynbenchError(f"method {self.name!r}: unknown output kind {self.output!r}")
        if self.input_encoding not in INPUT_ENCODINGS:
            raise DynbenchError(f"method {self.name!r}: unknown input encoding {self.input_encoding!r}")
        if not self.command:
            raise DynbenchError(f"method {self.name!r}: empty command")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise DynbenchError(f"method {self.name!r}: duplicate parameter names")
        for preset, values in self.presets.items():
            unknown = set(values) - set(names)
            if unknown:
                raise DynbenchError(f"method {self.name!r}: preset {preset!r} sets unknown {sorted(unknown)}")

    @property
    def tunable_parameter_count(self) -> int:
        return sum(1 for p in self.parameters if p.tunable)

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.parameters}

    def resolve_parameters(
        self, overrides: Mapping[str, Any] | None = None, preset: str | None = None
    ) -> dict[str, Any]:
        """Defaults, then the named preset, then ``overrides``; each value checked and typed."""
        by_name = {p.name: p for p in self.parameters}
        values = self.defaults()
        layers: list[Mapping[str, Any]] = []
        if preset is not None:
            if preset not in self.presets:
                raise DynbenchError(
                    f"method {self.name!r} has no preset {preset!r} (has: {sorted(self.presets) or 'none'})"
                )
            layers.append(self.presets[preset])
        layers.append(overrides or {})
        for layer in layers:
            for key, value in layer.items():
                if key not in by_name:
                    raise DynbenchError(f"method {self.name!r} has no parameter {key!r}")
                values[key] = by_name[key].coerce(value)
        return values
