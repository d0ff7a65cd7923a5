"""The `drilltwin` command line.

Each package contributes its sub-commands through a ``register(subparsers)`` function in its own
``cli`` module; heavy imports stay inside the command handlers so that start-up stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

from fmus.errors import DrillTwinError

from fmus.version import package_version

# Modules that contribute sub-commands, in the order they appear in --help.
COMMAND_MODULES = (
    "fmus.cli",
    "orchestrator.cli.commands",
    "orchestrator.cli.ssp_cli",
    "orchestrator.cli.cache_cli",
    "orchestrator.cli.calibrate_cli",
    "classifiers.cli",
    "fatigue.cli",
)


def _library_settle(name: str) -> float:
    from orchestrator.experiments.scenarios import library_settle

    return library_settle(name)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drilltwin",
        description=(
            "Digital twin of a vertical drillstring: build the FMUs, run scenarios, generate "
            "training sets, classify surface measurements and predict the bit joint's fatigue life."
        ),
        epilog="exit status: 0 done; 1 a run or a file operation failed; 2 bad input (one line names it); "
               "3 a simulation failed or diverged; 130 interrupted",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    parser.add_argument("--version", action="version", version=f"drilltwin {package_version()}",
                        help="print drilltwin's version and exit")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        if name == "classifiers.cli":  # a training set written before its manifest had a settle column
            actions = module.register(subparsers, settle_of=_library_settle)
        else:
            actions = module.register(subparsers)
        if name == "fmus.cli":
            from .container_cli import register as register_container

            register_container(actions)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.INFO, format="%(levelname)s: %(message)s"
    )
    if not args.debug:
        for noisy in ("skfem", "distributed", "numba"):  # libraries that log every step at INFO
            logging.getLogger(noisy).setLevel(logging.WARNING)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except DrillTwinError as exc:
        if args.debug:
            raise
        print(f"drilltwin {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # the reader went away (`drilltwin scenarios | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # a file the command could not read or write: one line, not a traceback
        if args.debug:
            raise
        print(f"drilltwin {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"drilltwin {args.command}: interrupted", file=sys.stderr)
        return 130

