"""Parameter tables: one declaration per physical parameter, driving validation, FMU registration,
SSP parameter sets and documentation."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    """A physical parameter of a component.

    ``low``/``high`` bound the physically meaningful range (inclusive unless ``low_open``).
    ``structural`` parameters change the model's structure (state size) and are fixed after
    instantiation; the others are tunable between runs.
    """

    name: str
    default: float
    unit: str
    description: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    integer: bool = False
    structural: bool = False

    def check(self, value) -> str | None:
        """The reason ``value`` is not acceptable, or None."""
        try:
            x = float(value)
        except (TypeError, ValueError):
            return f"{self.name} must be a number, got {value!r}"
        if math.isnan(x) or math.isinf(x):
            return f"{self.name} must be finite, got {value!r}"
        if self.integer and x != round(x):
            return f"{self.name} must be an integer, got {value!r}"
        if x < self.low or (self.low_open and x == self.low) or x > self.high:
            lo = "(" if self.low_open or math.isinf(self.low) else "["
            hi = ")" if math.isinf(self.high) else "]"  # an infinite bound is never a value
            unit = "" if self.unit == "1" else f" {self.unit}"
            return f"{self.name} = {value!r}{unit} is outside {lo}{self.low:g}, {self.high:g}{hi}"
        return None


def validate(table: tuple[Param, ...], values: dict) -> dict:
    """Complete ``values`` with defaults and check every entry against ``table``.

    Raises
    ------
    ValueError
        Naming the first unknown or non-physical parameter.
    """
    known = {p.name: p for p in table}
    for name in values:
        if name not in known:
            raise ValueError(f"unknown parameter {name!r}")
    out = {}
    for p in table:
        v = values.get(p.name, p.default)
        reason = p.check(v)
        if reason:
            raise ValueError(reason)
        out[p.name] = int(round(float(v))) if p.integer else float(v)
    return out
