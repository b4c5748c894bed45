"""Parameter spaces: named, bounded grasp parameters and the unit cube.

The optimiser works in the unit hypercube (the paper's eq. 20); the objective, the wire
protocol and the user work in physical units (``distance_m``, ``offset_m``, ``angle_rad``).
A :class:`ParameterSpace` is the one place that maps between the two.

A parameter is continuous (``kind="float"``) or an integer (``kind="int"``), on a linear or a
log scale (``log=True``, ``low > 0``: the unit axis is linear in ``log(value)``). An integer
owns an equal share of its axis (``[low - 1/2, high + 1/2]`` cut into unit cells, on the log
scale too) and the model sees each value at its cell, as Optuna and BoTorch round integers at
the boundary of the model: the GP is continuous, the objective gets the integer.

Notation: ``d`` = number of parameters; ``u`` = a point of ``[0, 1]^d``; ``params`` = a
mapping ``name -> value`` in physical units.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from graspbo_common.bounded_file import read_bounded
from graspbo_common.errors import GraspboError

__all__ = ["MAX_SPACE_FILE_BYTES", "Parameter", "ParameterError", "ParameterSpace"]

# A space of a few dozen parameters is a few kilobytes of TOML: a file much larger than this
# is not a space, and reading it whole could take the optimiser's memory.
MAX_SPACE_FILE_BYTES = 1 << 20


class ParameterError(GraspboError, ValueError):
    """A parameter space or a parameter value is not what it must be."""


KINDS = ("float", "int")


@dataclass(frozen=True)
class Parameter:
    """One parameter ``low <= value <= high`` with its unit: a float or an integer, on a linear
    or a log scale."""

    name: str
    low: float
    high: float
    unit: str = ""
    description: str = ""
    kind: str = "float"
    log: bool = False

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ParameterError(
                f"parameter name {self.name!r} is not an identifier: use letters, digits and '_'"
            )
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ParameterError(
                f"parameter {self.name!r}: bounds must be finite, got [{self.low}, {self.high}]"
            )
        if self.low >= self.high:
            raise ParameterError(
                f"parameter {self.name!r}: low must be < high, got low={self.low} high={self.high}"
            )
        if self.kind not in KINDS:
            raise ParameterError(
                f"parameter {self.name!r}: unknown type {self.kind!r}: expected float or int"
            )
        if self.kind == "int" and not (
            float(self.low).is_integer() and float(self.high).is_integer()
        ):
            raise ParameterError(
                f"parameter {self.name!r}: an int parameter needs integer bounds, got "
                f"low={self.low} high={self.high}"
            )
        if self.log and self.low <= 0:
            raise ParameterError(
                f"parameter {self.name!r}: a log-scale parameter needs low > 0, got {self.low}"
            )

    @property
    def plain(self) -> bool:
        """A continuous parameter on a linear scale (the unit map is the plain affine one)."""
        return self.kind == "float" and not self.log

    def _axis(self) -> tuple[float, float]:
        """The ends of the unit axis in the model's coordinate (value, or log of it)."""
        lo, hi = (self.low - 0.5, self.high + 0.5) if self.kind == "int" else (self.low, self.high)
        return (math.log(lo), math.log(hi)) if self.log else (lo, hi)

    def to_unit(self, value: float) -> float:
        lo, hi = self._axis()
        return ((math.log(value) if self.log else value) - lo) / (hi - lo)

    def from_unit(self, u: float) -> float | int:
        lo, hi = self._axis()
        t = lo + min(max(u, 0.0), 1.0) * (hi - lo)
        x = math.exp(t) if self.log else t
        if self.kind == "int":
            return int(min(max(round(x), self.low), self.high))
        return min(max(x, self.low), self.high)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "unit": self.unit,
            "description": self.description,
        }
        if self.kind != "float":
            out["type"] = self.kind
        if self.log:
            out["log"] = True
        return out


@dataclass(frozen=True)
class ParameterSpace:
    """An ordered tuple of parameters; the order fixes the axes of the unit cube."""

    parameters: tuple[Parameter, ...]
    _index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.parameters:
            raise ParameterError("a parameter space needs at least one parameter")
        names = [p.name for p in self.parameters]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ParameterError(f"duplicate parameter names: {', '.join(duplicates)}")
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(names)})

    @classmethod
    def of(cls, parameters: Iterable[Parameter]) -> ParameterSpace:
        return cls(tuple(parameters))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def dim(self) -> int:
        return len(self.parameters)

    @property
    def lows(self) -> NDArray[np.float64]:
        return np.array([p.low for p in self.parameters], dtype=float)

    @property
    def highs(self) -> NDArray[np.float64]:
        return np.array([p.high for p in self.parameters], dtype=float)

    @property
    def plain(self) -> bool:
        """Every parameter continuous and linear (the unit map is the affine one)."""
        return all(p.plain for p in self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        try:
            return self.parameters[self._index[name]]
        except KeyError:
            raise ParameterError(
                f"unknown parameter {name!r}: expected one of {', '.join(self.names)}"
            ) from None

    def validate(self, params: Mapping[str, float]) -> dict[str, float]:
        """Return ``params`` as floats in space order, or raise naming what is wrong."""
        missing = [n for n in self.names if n not in params]
        extra = sorted(set(params) - set(self.names))
        if missing or extra:
            parts = []
            if missing:
                parts.append(f"missing {', '.join(missing)}")
            if extra:
                parts.append(f"unknown {', '.join(extra)}")
            raise ParameterError(
                f"parameters do not match the space ({'; '.join(parts)}): "
                f"expected exactly {', '.join(self.names)}"
            )
        out: dict[str, float] = {}
        for p in self.parameters:
            try:
                value = float(params[p.name])
            except (TypeError, ValueError):
                raise ParameterError(
                    f"parameter {p.name!r} must be a number, got {params[p.name]!r}"
                ) from None
            value = _onto_bounds(value, p.low, p.high)
            if not math.isfinite(value) or not (p.low <= value <= p.high):
                unit = f" {p.unit}" if p.unit else ""
                raise ParameterError(
                    f"parameter {p.name!r}={value}{unit} is outside its bounds "
                    f"[{p.low}, {p.high}]{unit}"
                )
            if p.kind == "int":
                if not value.is_integer():
                    raise ParameterError(f"parameter {p.name!r}={value} is not an integer")
                out[p.name] = int(value)
                continue
            out[p.name] = value
        return out

    def to_unit(self, params: Mapping[str, float]) -> NDArray[np.float64]:
        """Physical values -> a point of the unit cube (validated)."""
        values = self.validate(params)
        if not self.plain:
            return np.array([p.to_unit(values[p.name]) for p in self.parameters], dtype=float)
        x = np.array([values[n] for n in self.names], dtype=float)
        return (x - self.lows) / (self.highs - self.lows)

    def from_unit(self, u: NDArray[np.float64] | Iterable[float]) -> dict[str, float]:
        """A point of the unit cube -> physical values, clipped onto the bounds."""
        unit = np.clip(np.asarray(u, dtype=float).reshape(-1), 0.0, 1.0)
        if unit.shape[0] != self.dim:
            raise ParameterError(
                f"expected a point with {self.dim} coordinates, got {unit.shape[0]}"
            )
        if not self.plain:
            return {
                p.name: p.from_unit(float(v)) for p, v in zip(self.parameters, unit, strict=True)
            }
        x = self.lows + unit * (self.highs - self.lows)
        return {n: float(v) for n, v in zip(self.names, x, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        return {"parameters": [p.to_dict() for p in self.parameters]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ParameterSpace:
        """Build from ``{"parameters": [{name, low, high, unit?}, ...]}`` or a TOML table
        ``{"parameters": {name: {low, high, unit?}}}``."""
        raw = data.get("parameters")
        if isinstance(raw, Mapping):
            items = [{"name": k, **v} for k, v in raw.items()]
        elif isinstance(raw, list):
            items = list(raw)
        else:
            raise ParameterError(
                "a parameter space needs a 'parameters' table, e.g. "
                "[parameters.distance_m] low = 0.0 high = 0.1 unit = 'm'"
            )
        params = []
        for item in items:
            try:
                params.append(_parameter_of(item))
            except KeyError as exc:
                raise ParameterError(
                    f"parameter {item.get('name', '?')!r} lacks {exc.args[0]!r}: "
                    "each parameter needs low and high"
                ) from None
            except (TypeError, ValueError) as exc:
                if isinstance(exc, ParameterError):
                    raise
                raise ParameterError(
                    f"parameter {item.get('name', '?')!r}: low and high must be numbers"
                ) from None
        return cls(tuple(params))

    @classmethod
    def from_toml(cls, path: str | Path) -> ParameterSpace:
        """The space in a TOML file of at most :data:`MAX_SPACE_FILE_BYTES` bytes; anything
        but a regular file (a FIFO, ``/dev/zero``) is refused before a byte is read."""
        path = Path(path)
        raw = read_bounded(
            path, MAX_SPACE_FILE_BYTES, f"space file {path}", "a TOML file", ParameterError
        )
        try:
            data = tomllib.loads(raw.decode())
        except UnicodeDecodeError:
            raise ParameterError(
                f"space file {path} is not UTF-8 text: expected a TOML file"
            ) from None
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"space file {path} is not valid TOML: {exc}") from None
        try:
            return cls.from_dict(data)
        except ParameterError as exc:
            raise ParameterError(f"space file {path}: {exc}") from None


def _parameter_of(item: Mapping[str, Any]) -> Parameter:
    """A :class:`Parameter` from one entry of a space file or dict."""
    known = {"name", "low", "high", "unit", "description", "type", "log"}
    unknown = sorted(set(item) - known)
    if unknown:
        raise ParameterError(
            f"parameter {item.get('name', '?')!r}: unknown key {unknown[0]!r}: expected "
            f"{', '.join(sorted(known))}"
        )
    log = item.get("log", False)
    if not isinstance(log, bool):
        raise ParameterError(f"parameter {item.get('name', '?')!r}: log must be true or false")
    return Parameter(
        name=str(item["name"]),
        low=float(item["low"]),
        high=float(item["high"]),
        unit=str(item.get("unit", "")),
        description=str(item.get("description", "")),
        kind=str(item.get("type", "float")),
        log=log,
    )


# A value this many ulps past a bound is that bound: what ``low + (high - low) * 1.0`` and
# other rounding give for the bound itself. Anything farther is out of bounds.
BOUND_ULPS = 4


def _onto_bounds(value: float, low: float, high: float) -> float:
    """``value`` clamped to [low, high] if it is within BOUND_ULPS ulps outside them."""
    if value < low and low - value <= BOUND_ULPS * max(math.ulp(low), math.ulp(high - low)):
        return low
    if value > high and value - high <= BOUND_ULPS * max(math.ulp(high), math.ulp(high - low)):
        return high
    return value
