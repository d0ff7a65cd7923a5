"""`drilltwin calibrate`: fit the rig's operating point and uncertain parameters to a measurement."""

from __future__ import annotations

import sys
from pathlib import Path

from fmus.errors import InputError


def _condition(args, table) -> str:
    """The condition to calibrate in: ``--condition``, else the model's answer for the measurement."""
    if args.condition:
        return args.condition
    if not args.model:
        raise InputError("give --model MODEL to classify the measurement, or --condition X")
    from classifiers.hmm_bank import HMMBank
    from classifiers.labels import UNKNOWN

    from orchestrator.twin.twin import TwinSettings, overall_condition

    bank = HMMBank.load(Path(args.model))
    result = bank.classify_frame(table, source=str(args.input))
    condition, _, unknown = overall_condition(result, TwinSettings().max_unknown)
    if condition == UNKNOWN:
        raise InputError(f"{args.input}: {100 * unknown:.0f} % of the windows are UNKNOWN (a sensor fault or a "
                         "condition never trained): no condition to calibrate in; give --condition X to force one")
    return condition


def _calibrate(args) -> int:
    from fmus.files import file_sha256

    from classifiers.measurements import read_measurements
    from orchestrator.calibration.evaluation import check_scheduler
    from orchestrator.calibration.files import check_output_dir, write_calibration
    from orchestrator.calibration.form import parse_segments, system_segments
    from orchestrator.calibration.rig import calibrate_rig, parameter_names
    from orchestrator.calibration.statistics import check_acquisition
    from orchestrator.experiments.scenarios import check_seed, get_scenario
    from orchestrator.system.ssp_read import load_system

    check_output_dir(args.out)
    check_seed(args.seed)
    check_acquisition(args.acquisition)
    if args.budget < 1:
        raise InputError(f"--budget must be a positive number of evaluations, got {args.budget}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    names = parameter_names(args.parameters)
    if args.scheduler:
        check_scheduler(args.scheduler)
    table = read_measurements(Path(args.input))
    scenario = get_scenario(_condition(args, table))
    system = load_system(args.system)
    segments = parse_segments(args.segments, system_segments(system))
    if args.duration is not None and not args.duration > scenario.settle:
        raise InputError(f"--duration {args.duration:g} s must exceed {scenario.name}'s settling time of {scenario.settle:g} s")
    t = table["time"].to_numpy(float)
    source = {"path": str(args.input), "sha256": file_sha256(args.input), "duration": float(t[-1] - t[0])}
    calibration, study, model = calibrate_rig(
        table, scenario, system, names, args.budget, args.duration, args.workers, args.scheduler, args.seed,
        progress=sys.stderr.isatty(), n_segments=segments, source=source, acquisition=args.acquisition)
    form = study["form"]
    write_calibration(args.out, calibration, system, model.values, {**study["sensitivity"],
                      "not_calibrated": study["not_calibrated"], "evaluations": study["evaluations"]},
                      form.to_json() if form else None)
    print(f"{scenario.name}: {study['evaluations']} evaluations ({study['simulated_runs']} simulated, the rest "
          f"from the cache); fit distance {calibration.fit['distance']:.2f} (1 is the chaos noise)")
    if form:
        print(form.summary())
    print(f"{'parameter':36s} {'prior':>23s} {'median':>11s} {'5-95 %':>23s}  identifiable")
    for e in calibration.estimates:
        print(f"{e.name:36s} [{e.prior.low:10.4g},{e.prior.high:10.4g}] {e.median:11.5g} "
              f"[{e.q05:10.4g},{e.q95:10.4g}]  {'yes' if e.identifiable else 'no (kept at nominal)'}")
    for n in study["not_calibrated"]:
        print(f"{n:36s} not calibrated: its value in {scenario.name} is zero, no relative prior")
    print(f"wrote {args.out}/ (calibration.json, posterior.csv, calibrated.ssv, calibrated.ssp, "
          "calibrated-libcosim.ssp, fit.png)")
    return 0


def add_scheduler_option(parser) -> None:
    """``--scheduler``, where calibration evaluations run: ``calibrate``'s and ``twin --recalibrate``'s."""
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="run the calibration's evaluations (co-simulations) on this Dask cluster instead of "
                             "local processes; an address that does not answer is refused before any work")


def register(subparsers) -> None:
    from fractions import Fraction

    from orchestrator.calibration.form import AUTO, FORM_SEEDS
    from orchestrator.calibration.rig import DEFAULT_BUDGET
    from orchestrator.calibration.statistics import DEFAULT_ACQUISITION

    p = subparsers.add_parser(
        "calibrate", help="calibrate the rig's operating point and parameters to a surface measurement",
        description="Estimate, from a surface measurement alone, the operating point (supply voltage, weight "
                    "on bit, whatever the condition's scenario varies) and the rig's uncertain parameters "
                    "(those the emulator shifts, and the cam step): the measurement's channel statistics are "
                    "matched by co-simulating the system; a Morris study tells which parameters they "
                    "determine, a surrogate posterior sampled by emcee gives their 5-95 % intervals. Writes "
                    "DIR/calibration.json, posterior.csv, calibrated.ssv, calibrated.ssp (drilltwin, fmpy), "
                    "calibrated-libcosim.ssp (libcosim) and fit.png, all or none.")
    p.add_argument("--input", required=True, metavar="MEAS.csv", help="surface measurement table (CSV or Parquet)")
    p.add_argument("--model", metavar="MODEL", help="trained classifier bank folder: names the condition to calibrate in")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (new, empty or a previous calibration)")
    p.add_argument("--condition", metavar="X", help="calibrate in this condition (a scenario name or TOML) instead of classifying")
    p.add_argument("--parameters", metavar="LIST",
                   help="comma-separated component.parameter names to calibrate (default: the scenario's varied "
                        "operating values, the emulator's shifted parameters and the cam step)")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET, metavar="N",
                   help=f"evaluations (co-simulations) to spend (default {DEFAULT_BUDGET}; about 2.5 CPU-s each per 30 s)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, metavar="K", help="local worker processes (default: one per core)")
    add_scheduler_option(group)
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds per evaluation (default: the measurement's span)")
    p.add_argument("--segments", metavar="N|N,M,...|auto",
                   help="drillstring segments of the calibrated model: a count, candidate counts the measurement "
                        f"chooses among (the simplest within the chaos noise of the best fit, {FORM_SEEDS} evaluations "
                        f"each of the budget), or auto (the system's count times {', '.join(str(Fraction(a).limit_denominator(6)) for a in AUTO)}) "
                        "(default: the system's: "
                        "the statistics of stick-slip and bit bounce do not tell segment counts apart)")
    p.add_argument("--system", metavar="FILE.ssp", help="the system to calibrate (default: the built-in drillstring)")
    # Not argparse choices: a wrong name is one line and exit 2, as every other bad input.
    p.add_argument("--acquisition", default=DEFAULT_ACQUISITION, metavar="{daq,none}",
                   help="the chain the measurement went through: daq, the paper's 12-bit DAQ (its noise is taken "
                        "out of the statistics and one step floors them; a rig's or drilltwin emulate's), or none, "
                        "an exact record (drilltwin simulate's: floors at the numerical level only, so vibration far "
                        f"below one DAQ step still counts) (default {DEFAULT_ACQUISITION})")
    p.add_argument("--seed", type=int, default=0, help="seed of the designs, the evaluations' nuisance and the sampler (default 0)")
    p.set_defaults(handler=_calibrate)
