"""`drilltwin fmus container`: the whole system packed as one FMU. An action of the ``fmus`` command,
registered here because packing needs the system (orchestrator), which fmus does not import."""

from __future__ import annotations

from pathlib import Path


def _container(args) -> int:
    from fmus.files import check_output_file

    from orchestrator.system.container import export_container
    from orchestrator.system.ssp_read import load_system

    check_output_file(args.out, (".fmu",))
    print(export_container(load_system(args.system), Path(args.out)))
    return 0


def register(fmus_actions) -> None:
    """Add ``container`` to the actions of ``drilltwin fmus`` (what :func:`fmus.cli.register` returns)."""
    c = fmus_actions.add_parser("container", help="pack the three FMUs and their connections into one FMU",
                                description="Write the whole system as one FMI 2.0 co-simulation FMU (fmpy's "
                                            "container FMU): input supply_voltage [V]; outputs motor_current, "
                                            "axial_acceleration, rotary_speed, lateral_acceleration. Runs with "
                                            "`fmpy simulate` or any importer.")
    c.add_argument("--out", required=True, metavar="FILE.fmu", help="FMU to write (replaced atomically)")
    c.add_argument("--system", metavar="FILE.ssp", help="pack this SSP's system instead of the built-in one")
    c.set_defaults(handler=_container)
