"""The system to co-simulate: components (FMUs), connections and values; the built-in one is
motor + flexible coupling + drillstring."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field, replace
from pathlib import Path

from fmus.build import build_fmus, bundle_name
from fmus.physics import ports
from fmus.physics.jit import cache_root
from fmus.signals import INPUTS, MEASUREMENTS

from orchestrator.cosim.fmu import load_fmu
from orchestrator.cosim.master import Connection, Master, Output, SolverSettings

@dataclass(frozen=True)
class Input:
    """A system input (an SSD system's own input connector): component.variable = factor * value +
    offset, with the value in the input's unit."""

    component: str
    variable: str
    factor: float = 1.0
    offset: float = 0.0


#: The built-in component input each system input drives: (component, variable) -> input name.
INPUT_OF = {s.source: s.name for s in INPUTS}

#: Component name -> FMU model identifier of the built-in system.
BUILTIN = {c.instance: c.model_identifier for c in ports.COMPONENTS}


@dataclass(frozen=True)
class SystemSpec:
    """A co-simulation system: what an SSP archive describes.

    Attributes
    ----------
    components : dict of str to Path
        Component name -> FMU file.
    connections : tuple of Connection
        target = factor * source + offset, already including any unit conversion.
    values : dict of str to dict
        Parameter and start values per component, set before initialisation.
    settings : SolverSettings
        Default experiment: communication step, output interval.
    stop_time : float
        Default experiment stop time [s].
    aliases : dict of str to dict
        Per component played by a vendor FMU (:func:`orchestrator.system.vendor.replace_component`):
        our contract name -> the vendor variable and conversion (``.vendor``, ``.factor``,
        ``.offset``: ours = factor * vendor + offset), so values and records keep our names.
    outputs : dict of str to Output
        The system's own outputs: surface measurement name (:data:`fmus.signals.MEASUREMENTS`) ->
        the component output it is read from, converted into the measurement's unit. A
        measurement without one is read from its built-in source (``Signal.source``).
    inputs : dict of str to Input
        The system's own inputs (:data:`fmus.signals.INPUTS`) -> the component input each drives:
        a value given for an input's built-in source (a scenario's ``motor.v``) goes there.
    """

    components: dict
    connections: tuple
    values: dict = field(default_factory=dict)
    settings: SolverSettings = SolverSettings()
    stop_time: float = 20.0
    aliases: dict = field(default_factory=dict)
    outputs: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)

    def routed_input(self, comp: str, name: str) -> Input | None:
        """The system input a value for the built-in ``comp.name`` goes through (``motor.v``: the
        supply voltage, whichever component input the system connects it to), or None."""
        return self.inputs.get(INPUT_OF.get((comp, name)))

    def with_values(self, values: dict) -> "SystemSpec":
        """A copy with ``values`` merged over this system's values, per component (a system
        input's built-in name and contract names of a replaced component converted onto the
        variables that play them)."""
        merged = {k: dict(v) for k, v in self.values.items()}
        for comp, vals in values.items():
            aliases = self.aliases.get(comp, {})
            for name, value in vals.items():
                i, a = self.routed_input(comp, name), aliases.get(name)
                if i is not None:
                    merged.setdefault(i.component, {})[i.variable] = i.factor * float(value) + i.offset
                elif a is not None:
                    merged.setdefault(comp, {})[a.vendor] = a.to_vendor(float(value))
                else:
                    merged.setdefault(comp, {})[name] = value
        return replace(self, values=merged)

    def master(self, settings: SolverSettings | None = None) -> Master:
        fmus = {name: load_fmu(path) for name, path in self.components.items()}
        return Master(fmus, list(self.connections), settings or self.settings, self.aliases, self.outputs)


def builtin_fmu_dir() -> Path:
    """Folder holding this version's three FMUs, built on first use (atomically)."""
    target = cache_root() / "fmus" / bundle_name()
    if not all((target / f"{m}.fmu").exists() for m in BUILTIN.values()):
        tmp = target.with_name(target.name + f".part{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        build_fmus(tmp)
        try:
            tmp.rename(target)
        except OSError:  # built concurrently by another process
            shutil.rmtree(tmp, ignore_errors=True)
    return target


def builtin_connections() -> tuple:
    return tuple(Connection(*c) for c in ports.CONNECTIONS)


def builtin_outputs() -> dict:
    """The surface measurements as system outputs, read from their built-in sources."""
    return {s.name: Output(*s.source) for s in MEASUREMENTS}


def builtin_inputs() -> dict:
    """The system inputs, driving their built-in component inputs."""
    return {s.name: Input(*s.source) for s in INPUTS}


def builtin_system() -> SystemSpec:
    """Motor + coupling + drillstring with the default supply voltage."""
    folder = builtin_fmu_dir()
    return SystemSpec(
        components={name: folder / f"{ident}.fmu" for name, ident in BUILTIN.items()},
        connections=builtin_connections(),
        values={"motor": {"v": 12.0}},
        outputs=builtin_outputs(),
        inputs=builtin_inputs(),
    )


def builtin_master(settings: SolverSettings = SolverSettings(), fmu_paths: dict | None = None) -> Master:
    """A master over the built-in system; ``fmu_paths`` may replace components' FMUs."""
    spec = builtin_system()
    if fmu_paths:
        spec = replace(spec, components={**spec.components, **fmu_paths})
    return spec.master(settings)
