"""The scenario library: the paper's nine vibration conditions and a normal one, as TOML data files.

A scenario file (``orchestrator/experiments/scenarios/<NAME>.toml``)::

    name = "SS-M"
    mechanism = "stick-slip"          # stick-slip | bit-bounce | whirl | normal
    severity = "M"                    # H | M | L | "" (normal)
    description = "..."
    duration = 20.0                   # default run length [s]
    settle = 2.0                      # start-up transient left out of truth metrics [s]

    [operating]                       # nominal values, component.parameter = value
    "motor.v" = -11.0                 # supply voltage [V]; its sign sets the direction
    "drillstring.wob" = 20.0

    [variation]                       # run-to-run variation, drawn from the run's seed
    "drillstring.wob" = { normal = 1.0 }                    # absolute standard deviation
    "drillstring.wall_mu_c" = { relative = 0.05 }           # normal, sd = 5 % of nominal
    "drillstring.cam_phase" = { uniform = [0.0, 2.0] }      # replaces the nominal value
    "drillstring.lateral_disturbance" = { uniform = [0.5e-3, 2e-3] }

Every value is an FMU parameter or start value; the sampled values of a run are recorded whole in
its metadata. The label of a run is decided from downhole truth (:mod:`orchestrator.experiments.truth`), not
from the scenario's name.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from fmus.errors import InputError

SCENARIO_DIR = Path(__file__).parent / "scenarios"
MECHANISMS = ("stick-slip", "bit-bounce", "whirl", "normal")
SEVERITIES = ("H", "M", "L")


def check_seed(seed) -> int:
    """``seed`` if it is a non-negative integer (what the run-to-run variation draws from)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"the seed must be a non-negative integer, got {seed!r}")
    return seed


def split_key(key: str) -> tuple[str, str]:
    """'drillstring.wall_mu_c' -> ('drillstring', 'wall_mu_c'); the variable may contain dots."""
    comp, _, var = key.partition(".")
    if not comp or not var:
        raise InputError(f"{key!r} is not of the form component.variable")
    return comp, var


@dataclass(frozen=True)
class Scenario:
    """One operating condition with its run-to-run variation."""

    name: str
    mechanism: str
    severity: str
    description: str
    operating: dict
    variation: dict = field(default_factory=dict)
    duration: float = 20.0
    settle: float = 2.0

    def __post_init__(self):
        if self.mechanism not in MECHANISMS:
            raise InputError(f"scenario {self.name}: mechanism {self.mechanism!r} not in {MECHANISMS}")
        if self.mechanism != "normal" and self.severity not in SEVERITIES:
            raise InputError(f"scenario {self.name}: severity {self.severity!r} not in {SEVERITIES}")
        if not (self.duration > self.settle >= 0):
            raise InputError(f"scenario {self.name}: needs duration > settle >= 0")
        for key, spec in self.variation.items():
            split_key(key)
            if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in ("normal", "relative", "uniform"):
                raise InputError(f"scenario {self.name}: variation of {key} must be one of "
                                 "{normal = sd}, {relative = fraction}, {uniform = [low, high]}")
            if key not in self.operating and "uniform" not in spec:
                raise InputError(f"scenario {self.name}: {key} varies around a nominal value it does not set")

    def sample(self, seed: int) -> dict:
        """The run's values per component, drawn reproducibly from ``seed``.

        Returns
        -------
        dict of str to dict
            {component: {variable: value}} with every operating value and its variation applied.
        """
        check_seed(seed)
        rng = np.random.default_rng([seed, _stable_hash(self.name)])
        flat = dict(self.operating)
        for key in sorted(self.variation):
            (kind, arg), = self.variation[key].items()
            nominal = flat.get(key)
            if kind == "normal":
                flat[key] = nominal + float(arg) * rng.standard_normal()
            elif kind == "relative":
                flat[key] = nominal * (1.0 + float(arg) * rng.standard_normal())
            else:
                lo, hi = arg
                flat[key] = float(rng.uniform(lo, hi))
        values: dict = {}
        for key, v in flat.items():
            comp, var = split_key(key)
            values.setdefault(comp, {})[var] = v
        return values


def _stable_hash(text: str) -> int:
    h = 2166136261
    for ch in text.encode():
        h = ((h ^ ch) * 16777619) & 0xFFFFFFFF
    return h


def load_scenario_file(path: Path) -> Scenario:
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path}: cannot read scenario: {exc}") from None
    known = {"name", "mechanism", "severity", "description", "operating", "variation", "duration", "settle"}
    unknown = set(data) - known
    if unknown:
        raise InputError(f"{path}: unknown scenario keys {sorted(unknown)}")
    try:
        return Scenario(name=data["name"], mechanism=data["mechanism"], severity=data.get("severity", ""),
                        description=data.get("description", ""), operating=dict(data.get("operating", {})),
                        variation=dict(data.get("variation", {})), duration=float(data.get("duration", 20.0)),
                        settle=float(data.get("settle", 2.0)))
    except KeyError as exc:
        raise InputError(f"{path}: missing scenario key {exc}") from None


@cache
def library() -> dict:
    """All scenarios shipped with the package, by name (library order: SS, BB, WH by severity, NORMAL)."""
    scenarios = {}
    for f in sorted(SCENARIO_DIR.glob("*.toml")):
        if f.name.startswith("_"):
            continue
        s = load_scenario_file(f)
        scenarios[s.name] = s
    order = [f"{m}-{s}" for m in ("SS", "BB", "WH") for s in SEVERITIES] + ["NORMAL"]
    return {k: scenarios[k] for k in sorted(scenarios, key=lambda k: order.index(k) if k in order else 99)}


def library_settle(name: str) -> float:
    """The settling time (s) of the library scenario ``name``; 0 for a name the library does not know."""
    known = library()
    return float(known[name].settle) if name in known else 0.0


def get_scenario(name: str) -> Scenario:
    lib = library()
    if name in lib:
        return lib[name]
    path = Path(name)
    if path.suffix == ".toml":
        if not path.is_file():
            raise InputError(f"scenario file not found: {path}")
        return load_scenario_file(path)
    import difflib

    folded = {k.casefold(): k for k in lib}  # names are upper case; a user types them in any case
    near = ([folded[name.casefold()]] if name.casefold() in folded else
            [folded[k] for k in difflib.get_close_matches(name.casefold(), list(folded), n=3, cutoff=0.3)])
    hint = f" (did you mean {', '.join(near)}?)" if near else ""
    raise InputError(f"unknown scenario {name!r}{hint}; known: {', '.join(lib)}")

