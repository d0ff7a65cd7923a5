"""`drilltwin fmus ...`: build the FMUs, print their port tables."""

from __future__ import annotations

from pathlib import Path


def _build(args) -> int:
    from fmus.build import build_fmus
    from fmus.errors import InputError
    from fmus.files import check_output_dir

    names = tuple(args.only) if args.only else ("Motor", "FlexibleCoupling", "Drillstring")
    if args.fmi_version not in ("2.0", "3.0"):
        raise InputError(f"--fmi-version {args.fmi_version!r}: expected 2.0 or 3.0")
    check_output_dir(args.out)
    if args.fmi_version == "3.0":
        from fmus.build3 import build_fmus3

        built = build_fmus3(Path(args.out), names)
    else:
        built = build_fmus(Path(args.out), names)
    if args.validate:
        from fmpy.validation import validate_fmu

        bad = 0
        for name, path in built.items():
            problems = validate_fmu(str(path))
            for p in problems:
                print(f"{path}: {p}")
            bad += len(problems)
        if bad:
            return 1
    for path in built.values():
        print(path)
    return 0


def _env(args) -> int:
    from fmus.hostenv import describe, host_environment

    print(describe(host_environment()))
    return 0


def _ports(args) -> int:
    from fmus.docs import ports_markdown

    print(ports_markdown())
    return 0


def register(subparsers):
    """Add ``drilltwin fmus`` and return its actions, to which the orchestrator adds ``container``."""
    p = subparsers.add_parser(
        "fmus",
        help="build the Motor, FlexibleCoupling and Drillstring FMUs; print their ports",
        description="FMI 2.0 (pythonfmu) or FMI 3.0 (pythonfmu3) co-simulation FMUs of the drillstring system.",
    )
    sub = p.add_subparsers(dest="fmus_command", metavar="ACTION")
    b = sub.add_parser("build", help="build the three FMUs into a folder",
                       description="Build Motor.fmu, FlexibleCoupling.fmu and Drillstring.fmu (FMI 2.0 "
                                   "co-simulation, or FMI 3.0 with --fmi-version 3.0). Each FMU carries its "
                                   "physics and needs, on the machine that runs it, Python with the packages in "
                                   "its resources/requirements.txt (numpy; numba recommended); a non-Python "
                                   "importer also needs the environment `drilltwin fmus env` prints.")
    b.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    b.add_argument("--only", nargs="+", metavar="NAME", help="build only these (Motor, FlexibleCoupling, Drillstring)")
    b.add_argument("--validate", action="store_true", help="check each FMU with fmpy's validator")
    b.add_argument("--fmi-version", metavar="VERSION", default="2.0",
                   help="2.0 (default, pythonfmu) or 3.0 (pythonfmu3: the same physics and ports, no FMU "
                        "state, no status shim)")
    b.set_defaults(handler=_build)
    e = sub.add_parser("env", help="print what a non-Python importer needs to run the FMUs on this machine",
                       description="Print, for this machine's Python, the libpython to preload and the "
                                   "environment variables (LD_PRELOAD, PYTHONHOME, PYTHONPATH) a non-Python "
                                   "FMI importer (OMSimulator, Dymola, a C program) must set before it loads "
                                   "the FMUs, as shell exports, and the state of the packages they declare.")
    e.set_defaults(handler=_env)
    t = sub.add_parser("ports", help="print every FMU's ports and parameters as Markdown tables",
                       description="Print, per FMU, its inputs, outputs and parameters with units, start "
                                   "values and ranges: the port contract a vendor FMU is mapped onto.")
    t.set_defaults(handler=_ports)
    p.set_defaults(handler=lambda args: (p.print_help(), 2)[1])
    return sub
