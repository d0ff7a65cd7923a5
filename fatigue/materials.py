"""Fatigue materials as data files (TOML): elasticity, life curve and criterion constants.

A material file holds, in SI units (Pa, -)::

    name = "..."
    source = "..."            # where every number comes from; estimates say so
    [elasticity]  youngs_modulus, poissons_ratio
    [woehler]     kind = "basquin": coefficient, exponent, endurance_limit?, second_exponent?
                  kind = "table":   amplitudes = [...], cycles = [...]
                  second_slope? = "haibach" (k2 = 2k - 1) or k2 (N ~ s**-k2): below the endurance
                  limit the curve continues with that slope instead of infinite life; absent, the
                  life below the limit is infinite (or follows a Basquin second_exponent)
    [manson_coffin]  (optional, needed by FATESOCI_MODI_AV) fatigue_strength_coefficient,
                     fatigue_strength_exponent, fatigue_ductility_coefficient,
                     fatigue_ductility_exponent
    [criteria]    matake_a, coef_flex_tors, d_van_a, coef_cisa_trac, fatsoc_a
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from fatigue.criterion import Criterion
from fatigue.curves import LifeCurve
from fatigue.fe import Elasticity
from fmus.errors import InputError

MATERIALS_DIR = Path(__file__).with_name("materials")
DEFAULT_MATERIAL_FILE = MATERIALS_DIR / "apparatus_steel.toml"


@dataclass(frozen=True)
class Material:
    """A fatigue material.

    Attributes
    ----------
    name, source : str
        Identification and provenance (estimates are flagged in ``source``).
    elasticity : Elasticity
    woehler : LifeCurve
        Stress-life curve (Pa).
    manson_coffin : LifeCurve or None
        Strain-life curve, for FATESOCI_MODI_AV.
    constants : dict
        Criterion constants: matake_a, coef_flex_tors, d_van_a, coef_cisa_trac, fatsoc_a.
    """

    name: str
    source: str
    elasticity: Elasticity
    woehler: LifeCurve
    manson_coffin: LifeCurve | None
    constants: dict

    def criterion(self, name: str, projection: str = "UN_AXE", delta_osci: float = 0.0,
                  plane_selection: str = "damage") -> tuple[Criterion, LifeCurve]:
        """The criterion with this material's constants, and the life curve it uses."""
        c = self.constants
        e, nu = self.elasticity.youngs_modulus, self.elasticity.poissons_ratio
        common = {"projection": projection, "delta_osci": delta_osci, "plane_selection": plane_selection}
        if name == "MATAKE_MODI_AV":
            return Criterion(name, c["matake_a"], c["coef_flex_tors"], **common), self.woehler
        if name == "DANG_VAN_MODI_AV":
            return Criterion(name, c["d_van_a"], c["coef_cisa_trac"], **common), self.woehler
        if name == "FATESOCI_MODI_AV":
            if self.manson_coffin is None:
                raise InputError(f"material {self.name!r} has no [manson_coffin] curve, needed by FATESOCI_MODI_AV")
            return (Criterion(name, c["fatsoc_a"], 1.0, shear_modulus=e / (2 * (1 + nu)), **common),
                    self.manson_coffin)
        raise InputError(f"unknown criterion {name!r}")

    def metadata(self) -> dict:
        return {"name": self.name, "source": self.source,
                "youngs_modulus_Pa": self.elasticity.youngs_modulus,
                "poissons_ratio": self.elasticity.poissons_ratio,
                "woehler": self.woehler.description, "constants": dict(self.constants)}


def _table(data: dict, key: str, path: Path) -> dict:
    value = data.get(key)
    if not isinstance(value, dict):
        raise InputError(f"material file {path}: missing [{key}] table")
    return value


def _number(table: dict, key: str, section: str, path: Path) -> float:
    value = table.get(key)
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise InputError(f"material file {path}: [{section}] {key} must be a number, got {value!r}")
    return float(value)


def load_material(path: str | Path | None = None) -> Material:
    """Read a material TOML file (the packaged apparatus steel if omitted)."""
    path = Path(path) if path is not None else DEFAULT_MATERIAL_FILE
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"material file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"material file {path} is not valid TOML: {exc}") from None
    el = _table(data, "elasticity", path)
    elasticity = Elasticity(_number(el, "youngs_modulus", "elasticity", path),
                            _number(el, "poissons_ratio", "elasticity", path))
    w = _table(data, "woehler", path)
    kind = w.get("kind")
    if kind == "table":
        amplitudes, cycles = w.get("amplitudes"), w.get("cycles")
        if not (isinstance(amplitudes, list) and isinstance(cycles, list)):
            raise InputError(f"material file {path}: [woehler] table needs lists amplitudes and cycles")
        woehler = LifeCurve.from_table(amplitudes, cycles, description=f"table ({len(amplitudes)} points)")
    elif kind == "basquin":
        optional = {k: _number(w, k, "woehler", path) for k in ("endurance_limit", "second_exponent") if k in w}
        woehler = LifeCurve.basquin(_number(w, "coefficient", "woehler", path),
                                    _number(w, "exponent", "woehler", path), **optional,
                                    description=f"Basquin {w}")
    else:
        raise InputError(f"material file {path}: [woehler] kind must be 'table' or 'basquin', got {kind!r}")
    if "second_slope" in w:
        second = w["second_slope"]
        if "second_exponent" in w:
            raise InputError(f"material file {path}: [woehler] give second_slope or second_exponent, not both")
        if second == "haibach":
            woehler = woehler.with_second_slope()
        elif isinstance(second, (int, float)) and not isinstance(second, bool):
            woehler = woehler.with_second_slope(float(second))
        else:
            raise InputError(f"material file {path}: [woehler] second_slope must be \"haibach\" or a number, "
                             f"got {second!r}")
    manson = None
    if "manson_coffin" in data:
        mc = _table(data, "manson_coffin", path)
        keys = ("fatigue_strength_coefficient", "fatigue_strength_exponent",
                "fatigue_ductility_coefficient", "fatigue_ductility_exponent")
        manson = LifeCurve.manson_coffin(elasticity.youngs_modulus,
                                         *(_number(mc, k, "manson_coffin", path) for k in keys),
                                         description=f"Manson-Coffin {mc}")
    crit = _table(data, "criteria", path)
    constants = {k: _number(crit, k, "criteria", path)
                 for k in ("matake_a", "coef_flex_tors", "d_van_a", "coef_cisa_trac", "fatsoc_a")}
    return Material(str(data.get("name", path.stem)), str(data.get("source", "")), elasticity,
                    woehler, manson, constants)
