"""``drilltwin fatigue``: remaining life of the bit-string joint from a loads CSV."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from fatigue.options import CRITERIA, PROJECTIONS
from fmus.errors import InputError


def register(subparsers) -> None:
    """Add the ``fatigue`` sub-command (heavy imports stay in the handler)."""
    p = subparsers.add_parser(
        "fatigue",
        help="multiaxial fatigue life of the bit-string joint from bit-joint loads",
        description=(
            "Stress the FE model of the bit-string joint with a bit-joint load history "
            "(time,Fx,Fy,Fz,Mx,My,Mz in s, N, N.m) and compute the remaining fatigue life over its "
            "surface with the Code_Aster POST_FATIGUE non-periodic critical-plane method."
        ),
    )
    p.add_argument("--loads", required=True, help="loads CSV (as written by drilltwin simulate --loads)")
    p.add_argument("--geometry", help="joint TOML with [geometry] and [mesh] (default: packaged joint.toml)")
    p.add_argument("--material", help="material TOML (default: packaged apparatus_steel.toml)")
    p.add_argument("--criterion", choices=CRITERIA, default="MATAKE_MODI_AV",
                   help="critical-plane criterion (Code_Aster names; default %(default)s)")
    p.add_argument("--projection", choices=PROJECTIONS, default="UN_AXE",
                   help="shear-amplitude projection on the plane (default %(default)s)")
    p.add_argument("--skip", type=float, default=0.0, metavar="S",
                   help="seconds at the start of the history left out, e.g. 2 for the start-up from rest of a "
                        "`drilltwin simulate` run (the twin leaves out its scenario's settling time; default 0)")
    p.add_argument("--delta-osci", type=float, default=0.0, help="peak filter threshold DELTA_OSCI (Pa)")
    speed = p.add_mutually_exclusive_group()
    speed.add_argument("--rotary-speed", type=float, help="rotary speed in rad/s (default 100 rpm)")
    speed.add_argument("--measurements", help="surface-measurement CSV: use the mean of its rotary_speed")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--cache-dir", help="influence-tensor cache (default ~/.cache/drilltwin/fatigue)")
    p.add_argument("--no-screening", action="store_true", help="search every surface node")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Validate every input, compute, then write all outputs (atomically)."""
    # numpy, numba, scikit-fem, meshio: loaded when the command runs, not when `drilltwin` starts
    from fatigue.api import bit_joint_life
    from fatigue.geometry import load_joint
    from fatigue.loads import DEFAULT_ROTARY_SPEED, mean_rotary_speed, read_loads
    from fatigue.materials import load_material
    from fatigue.outputs import write_outputs

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    time, loads = read_loads(args.loads)
    if not (args.skip >= 0 and math.isfinite(args.skip)):
        raise InputError(f"--skip must be a non-negative number of seconds, got {args.skip}")
    if args.skip:
        keep = time >= time[0] + args.skip
        if keep.sum() < 2:
            raise InputError(f"--skip {args.skip:g} s leaves no load history of {args.loads} "
                             f"({time[-1] - time[0]:.4g} s long)")
        time, loads = time[keep], loads[keep]
    geometry, mesh_settings = load_joint(args.geometry)
    material = load_material(args.material)
    if args.rotary_speed is not None:
        if not args.rotary_speed > 0:
            raise InputError(f"--rotary-speed must be positive (rad/s), got {args.rotary_speed}")
        speed, speed_source = args.rotary_speed, "--rotary-speed"
    elif args.measurements:
        speed, speed_source = mean_rotary_speed(args.measurements), f"mean of {args.measurements}"
    else:
        speed, speed_source = DEFAULT_ROTARY_SPEED, "default 100 rpm"
    material.criterion(args.criterion, projection=args.projection, delta_osci=args.delta_osci)
    run_ = bit_joint_life(time, loads, geometry, mesh_settings, material, criterion=args.criterion,
                          projection=args.projection, delta_osci=args.delta_osci, rotary_speed=speed,
                          cache_dir=args.cache_dir, screening=not args.no_screening,
                          progress=not args.quiet and sys.stderr.isatty())  # bars for people, not for logs
    assessment = run_.assessment()
    metadata = {**run_.metadata(), "loads_file": str(args.loads), "rotary_speed_source": speed_source,
                "skipped_s": args.skip, "assessment": assessment.to_dict()}
    write_outputs(out, run_.model, run_.prognosis, time, loads, metadata)
    p = run_.prognosis
    k = p.critical_index
    print(f"minimum life {p.life_hours[k]:.4g} h at node {p.nodes[k]} ({args.criterion}): {assessment.text()}; "
          f"outputs in {out}")
    return 0
