"""`drilltwin cache ...`: the extraction caches of FMUs and SSPs."""

from __future__ import annotations


def _clean(args) -> int:
    from orchestrator.cosim.archive import human_size, clean
    from orchestrator.cosim.fmu import extraction_cache

    for kind in ("FMU", "SSP"):
        folder = extraction_cache(kind)
        count, freed = clean(folder)
        print(f"{folder}: removed {count} {kind} extraction{'s' if count != 1 else ''}, {human_size(freed)} freed")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "cache", help="empty the caches of extracted FMUs and SSPs",
        description="drilltwin extracts each FMU and SSP once per content under $DRILLTWIN_CACHE (default "
                    "~/.cache/drilltwin): extracted/ and ssp/, bounded by DRILLTWIN_CACHE_ENTRIES (default 32 "
                    "per folder) and DRILLTWIN_CACHE_SIZE (default 4G per folder), least recently used first out.")
    sub = p.add_subparsers(dest="cache_command", metavar="ACTION")
    c = sub.add_parser("clean", help="remove every extracted FMU and SSP (not the built FMUs nor results)",
                       description="Remove every extraction under extracted/ and ssp/; the next run extracts "
                                   "again. Do not run it while a simulation is loading FMUs.")
    c.set_defaults(handler=_clean)
    p.set_defaults(handler=lambda args: (p.print_help(), 2)[1])
