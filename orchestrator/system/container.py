"""The whole system as one FMU: fmpy's container FMU around the three FMUs and their connections.

The container (``fmpy.container_fmu``, a native FMI 2.0 co-simulation FMU driven by a JSON
configuration) steps its components one after another at its fixed step and exchanges the
connected values after all of them have stepped: a Jacobi master, like libcosim's. It passes
values unchanged, so only identity connections can go inside it.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path

from fmus.errors import InputError
from fmus.signals import INPUTS, MEASUREMENTS

from orchestrator.cosim.fmu import load_fmu
from orchestrator.cosim.master import Output
from .spec import Input, SystemSpec


def _system_ends(spec: SystemSpec) -> tuple[dict, dict]:
    """The container's outputs and inputs, name -> (component, variable): the system's own
    connectors (the surface measurements, the supply voltage), else their built-in sources."""
    ends = []
    for kind, signals, declared, default in (("output", MEASUREMENTS, spec.outputs, Output),
                                             ("input", INPUTS, spec.inputs, Input)):
        out = {}
        for s in signals:
            e = declared.get(s.name) or default(*s.source)
            if (e.factor, e.offset) != (1.0, 0.0):
                raise InputError(f"system {kind} {s.name!r} has a transformation (factor {e.factor}, offset "
                                 f"{e.offset}): the container FMU only passes values unchanged")
            out[s.name] = (e.component, e.variable)
        ends.append(out)
    return tuple(ends)


def inner_platforms(unzipdir: Path) -> set:
    """The platforms (``linux64``, ``win64``, ...) an extracted FMU has a binary folder for."""
    binaries = Path(unzipdir) / "binaries"
    return {p.name for p in binaries.iterdir() if p.is_dir() and any(p.iterdir())} if binaries.is_dir() else set()


def export_container(spec: SystemSpec, path) -> Path:
    """Write ``spec`` as one FMI 2.0 co-simulation FMU at ``path`` (atomically).

    The container's inputs: ``supply_voltage`` [V]; outputs: the surface measurements
    (``motor_current``, ``axial_acceleration``, ``rotary_speed``, ``lateral_acceleration``);
    parameters: the spec's other values as ``component.variable``. Its fixed step is the spec's
    communication step.
    """
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from attrs import evolve
    from fmpy.model_description import (BaseUnit, CoSimulation, DefaultExperiment, ModelDescription,
                                        ModelVariable, Unit, Unknown)

    from fmus.physics import units as unit_table

    path = Path(path)
    for c in spec.connections:
        if c.factor != 1.0 or c.offset != 0.0:
            raise InputError(f"connection {c.source}.{c.source_var} -> {c.target}.{c.target_var} has a "
                             f"transformation (factor {c.factor}, offset {c.offset}): the container FMU "
                             "only passes values unchanged")
    infos = {name: load_fmu(p) for name, p in spec.components.items()}
    outputs, inputs = _system_ends(spec)
    for comp, var in [*outputs.values(), *inputs.values()]:
        if comp not in infos:
            raise InputError(f"the container needs a component {comp!r}; the system has {', '.join(infos)}")
        infos[comp].vr(var)
    with tempfile.TemporaryDirectory(prefix="drilltwin_container_") as tmp:
        tmp = Path(tmp)
        # The spec's values become container parameters mapped to the inner variables: the
        # container sets a variable's start on what it maps to, so no inner FMU is rewritten.
        components = {}
        for name, info in infos.items():
            # the container names each inner FMU's resource folder after the file's stem
            copy = tmp / "fmus" / f"{name}.fmu"
            copy.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(info.path, copy)
            components[name] = Component(name=name, filename=copy, modelDescription=info.model_description)
        # The container reserves value reference 0 for time (as in its FMI 3 form).
        variables = [ModelVariable(name="time", type="Real", causality="independent", variability="continuous",
                                   description="simulation time", unit="s")]
        mappings, used_units = {}, {"s"}

        def expose(cname, comp, var, causality, start=None):
            v = infos[comp].variables[var]
            unit = v.unit
            mv = ModelVariable(name=cname, type=v.type, causality=causality,
                               variability="fixed" if causality == "parameter" else "continuous",
                               initial={"output": "calculated", "parameter": "exact"}.get(causality),
                               description=v.description, unit=unit,
                               start=repr(float(start)) if start is not None else v.start)
            if unit:
                used_units.add(unit)
            variables.append(mv)
            mappings[mv] = [(components[comp], v)]

        for cname, (comp, var) in inputs.items():
            expose(cname, comp, var, "input", spec.values.get(comp, {}).get(var))
        for cname, (comp, var) in outputs.items():
            expose(cname, comp, var, "output")
        for comp, vals in spec.values.items():
            for var, value in vals.items():
                if (comp, var) in inputs.values():
                    continue
                v = infos[comp].variables.get(var)
                if v is None:
                    infos[comp].vr(var)
                expose(f"{comp}.{var}", comp, var, "parameter", value)
        # fmpy 0.3.32 writes a connection's FMI 2 type ("Real") where the container's reader wants
        # the FMI 3 name ("Float64"), as it already does for the container's own variables.
        def typed(comp, var):
            v = infos[comp].variables[var]
            return evolve(v, type="Float64") if v.type == "Real" else v

        connections = [Connection(components[c.source], [typed(c.source, c.source_var)],
                                  components[c.target], [typed(c.target, c.target_var)])
                       for c in spec.connections]
        unit_defs = [Unit(name=u, baseUnit=BaseUnit(**dict(zip(unit_table.BASE, unit_table.UNITS[u]))))
                     for u in sorted(used_units) if u in unit_table.UNITS]
        s = spec.settings
        md = ModelDescription(
            fmiVersion="2.0",
            modelName="DrillTwinSystem",
            instantiationToken="{" + str(uuid.uuid4()) + "}",
            description="drilltwin: motor + flexible coupling + drillstring in one container FMU (fmpy container_fmu)",
            generationTool="drilltwin + fmpy.container_fmu",
            unitDefinitions=unit_defs,
            defaultExperiment=DefaultExperiment(startTime=repr(s.start_time), stopTime=repr(spec.stop_time),
                                                stepSize=repr(s.step_size)),
            coSimulation=CoSimulation(fixedInternalStepSize=s.step_size),
            modelVariables=variables,
        )
        # The surface measurements come from states: no container output depends on an input.
        md.outputs = [Unknown(variable=v, dependencies=[]) for v in variables if v.causality == "output"]
        md.initialUnknowns = [Unknown(variable=v) for v in variables if v.causality == "output"]
        config = Configuration(parallelDoStep=False, modelDescription=md,
                               components=list(components.values()), connections=connections,
                               variableMappings=mappings)
        unzipdir = tmp / "container"
        unzipdir.mkdir()
        create_container_fmu(config, unzipdir, tmp / "container.zip")
        _write_requirements(unzipdir, infos.values())
        # fmpy zips the folder it is writing the zip into (a stray Container.zip entry): re-zip the
        # tree, then rename into place. The container's own library comes for every platform fmpy
        # ships; only those every inner FMU has a binary for are kept, so it claims no platform it
        # cannot run on.
        platforms = set.intersection(*(inner_platforms(info.unzipdir) for info in infos.values()))
        if not platforms:
            raise InputError("the components have no platform in common: "
                             + "; ".join(f"{n}: {', '.join(sorted(inner_platforms(i.unzipdir))) or 'none'}"
                                         for n, i in infos.items()))
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_name(f".{path.name}.part{os.getpid()}")
        try:
            with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
                for f in sorted(unzipdir.rglob("*")):
                    rel = f.relative_to(unzipdir)
                    if rel.parts[0] == "binaries" and len(rel.parts) > 2 and rel.parts[1] not in platforms:
                        continue
                    if f.is_file() and f.name != "Container.zip":
                        z.write(f, rel.as_posix())
            part.replace(path)
        finally:
            part.unlink(missing_ok=True)
    return path


def _write_requirements(unzipdir: Path, infos) -> None:
    """The container declares what its components declare: the union of their
    ``resources/requirements.txt`` (one pip requirement a line), in their order, at its own."""
    lines = []
    for info in infos:
        own = Path(info.unzipdir) / "resources" / "requirements.txt"
        if own.is_file():
            lines += [line for line in own.read_text().splitlines() if line.strip() and line not in lines]
    if lines:
        (unzipdir / "resources" / "requirements.txt").write_text("\n".join(lines) + "\n")
