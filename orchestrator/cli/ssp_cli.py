"""`drilltwin ssp ...`: the system as an SSP archive (1.0, or 2.0 on request)."""

from __future__ import annotations

from pathlib import Path


def _export(args) -> int:
    from fmus.files import check_output_file

    from orchestrator.system.ssp_read import load_system
    from orchestrator.system.ssp_write import export_ssp

    check_output_file(args.out, (".ssp",))
    path = export_ssp(load_system(args.system), Path(args.out),
                      system_connectors=not args.no_system_connectors, version=args.ssp_version)
    print(path)
    return 0


def _show(args) -> int:
    from orchestrator.system.ssp_read import read_ssp

    spec = read_ssp(Path(args.file))
    s = spec.settings
    print(f"{args.file}: {len(spec.components)} components, {len(spec.connections)} connections, "
          f"system connectors: {len(spec.inputs)} in, {len(spec.outputs)} out, "
          f"step {s.step_size:g} s ({s.method}), {s.start_time:g} .. {spec.stop_time:g} s")
    for name, path in spec.components.items():
        print(f"  {name}: {path.name}, {len(spec.values.get(name, {}))} values")
    def transform(c):
        return "" if (c.factor, c.offset) == (1.0, 0.0) else f"  (x {c.factor:.10g} + {c.offset:.10g})"

    for c in spec.connections:
        print(f"  {c.source}.{c.source_var} -> {c.target}.{c.target_var}{transform(c)}")
    for name, i in spec.inputs.items():
        print(f"  system input {name} -> {i.component}.{i.variable}{transform(i)}")
    for name, o in spec.outputs.items():
        print(f"  {o.component}.{o.variable} -> system output {name}{transform(o)}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "ssp",
        help="export the system as an SSP archive (1.0 or 2.0); check and summarise an SSP",
        description="The co-simulated system as an SSP archive (SystemStructure.ssd, the FMUs and "
                    "one .ssv parameter set per component), for OMSimulator, libcosim, Dymola, fmpy "
                    "and `drilltwin simulate --system FILE.ssp`. SSP 1.0 by default: libcosim and "
                    "fmpy read only 1.0.",
    )
    sub = p.add_subparsers(dest="ssp_command", metavar="ACTION")
    e = sub.add_parser("export", help="write the built-in system (or a given SSP's) as an SSP archive",
                       description="Write the system with its FMUs inside, validated against the schemas of "
                                   "its SSP version. The supply voltage (input supply_voltage [V]) and the surface "
                                   "measurements (outputs motor_current [A], axial_acceleration [m/s2], "
                                   "rotary_speed [rad/s], lateral_acceleration [m/s2]) are the system's own "
                                   "connectors.")
    e.add_argument("--out", required=True, metavar="FILE.ssp", help="archive to write (replaced atomically)")
    e.add_argument("--system", metavar="FILE.ssp", help="re-export this SSP instead of the built-in system")
    e.add_argument("--no-system-connectors", action="store_true",
                   help="leave out the system's own connectors (supply_voltage and the surface measurements) "
                        "and their connections: libcosim (libcosimpy 0.0.6) reads only connections between "
                        "two components")
    e.add_argument("--ssp-version", metavar="VERSION", default="1.0",
                   help="SSP version to write: 1.0 (default) or 2.0 (connectors and parameters typed as in "
                        "FMI 3.0, for FMI 3.0 components; libcosim and fmpy read 1.0 only)")
    e.set_defaults(handler=_export)
    s = sub.add_parser("show", help="check an SSP and print its components, connections and experiment",
                       description="Read an SSP as `simulate --system` would (every check applied) and summarise it.")
    s.add_argument("file", metavar="FILE.ssp")
    s.set_defaults(handler=_show)
    p.set_defaults(handler=lambda args: (p.print_help(), 2)[1])
