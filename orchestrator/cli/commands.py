"""`drilltwin simulate`, `drilltwin scenarios` and `drilltwin dataset`."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from fmus.errors import InputError

from .calibrate_cli import add_scheduler_option

log = logging.getLogger(__name__)

#: Communication steps above this [s] get a warning: the co-simulation's RMS differences from the
#: monolithic run, measured on NORMAL, SS-H and BB-L, pass 0.3 % beyond it (docs/verification.md).
COARSE_STEP = 5e-3


def _outputs_must_differ(paths: dict):
    """``paths`` maps each output option to its file (None when not asked for)."""
    given = {opt: Path(p).resolve() for opt, p in paths.items() if p}
    if len(set(given.values())) != len(given):
        raise InputError(f"{', '.join(given)} must name different files")


def _simulate(args) -> int:
    from orchestrator.experiments.io import check_writable, write_tables
    from orchestrator.cosim.master import SolverSettings
    from orchestrator.experiments.run import check_duration, parse_assignments, progress_bar, run_scenario
    from orchestrator.experiments.scenarios import check_seed, get_scenario
    from orchestrator.system.ssp_read import load_system

    scenario = get_scenario(args.scenario)
    overrides = parse_assignments(args.set)
    duration = check_duration(scenario, args.duration, labelled=False)
    if duration <= scenario.settle:
        log.warning("a %g s run ends within %s's settling time of %g s, after which the downhole truth is "
                    "measured: it gives no truth label", duration, scenario.name, scenario.settle)
    check_seed(args.seed)
    _outputs_must_differ({"--out": args.out, "--loads": args.loads, "--truth": args.truth})
    for p in (args.out, args.loads, args.truth):
        if p:
            check_writable(p)  # before the run, not after it
    system = load_system(args.system)
    if bool(args.replace) != bool(args.map):
        raise InputError("--replace COMPONENT=FILE.fmu and --map FILE.toml go together")
    if args.write_ssp:
        from fmus.files import check_output_file

        check_output_file(args.write_ssp, (".ssp",))
    if args.replace:
        from orchestrator.system.vendor import read_map, replace_component

        name, sep, fmu = args.replace.partition("=")
        if not sep or not fmu:
            raise InputError(f"--replace {args.replace!r}: expected COMPONENT=FILE.fmu")
        system = replace_component(system, name, Path(fmu), read_map(Path(args.map)))
        if args.write_ssp:
            from orchestrator.system.ssp_write import export_ssp

            export_ssp(system, Path(args.write_ssp))
            print(f"wrote {args.write_ssp} (the system with {name} replaced)")
    settings = SolverSettings(step_size=args.step, method=args.method)
    if args.step > COARSE_STEP:
        log.warning("a %g ms communication step is coarse: measured against the monolithic run, the RMS "
                    "differences grow from 0.3 %% at 5 ms to 1 %% at 10 ms and 6 %% at 20 ms (docs/verification.md)", args.step * 1e3)
    result = run_scenario(scenario, args.seed, args.duration, overrides, system, settings,
                          progress=progress_bar(f"{scenario.name} seed {args.seed}"))
    # all or none: a failure leaves every file that was there as it was
    write_tables([(df, p) for df, p in ((result.measurements, args.out), (result.loads, args.loads),
                                        (result.truth, args.truth)) if p])
    m = result.metrics
    if not result.label:
        print(f"{scenario.name} seed {args.seed}: no truth label (the run ends within the settling time)")
    else:
        verdict = "agrees with" if result.label_ok else "CONTRADICTS"
        print(f"{scenario.name} seed {args.seed}: downhole truth says {result.label} ({verdict} the scenario); "
              f"SSI {m['stick_slip_index']:.2f}, lift-off {m['liftoff_fraction']:.2f}, "
              f"load fluctuation {m['load_fluctuation']:.2f}, wall contact {m['wall_contact_duty']:.2f}, "
              f"whirl ratio {m['whirl_ratio']:.2f}")
    print(f"wrote {args.out}" + (f", {args.loads}" if args.loads else "") + (f", {args.truth}" if args.truth else ""))
    return 0


def _emulate(args) -> int:
    from classifiers.daq import DAQSettings
    from fmus.files import check_output_file

    from orchestrator.experiments.emulate import Perturbation, emulate, rig_parameters
    from orchestrator.experiments.io import check_writable, write_tables
    from orchestrator.experiments.run import check_duration, progress_bar
    from orchestrator.experiments.scenarios import check_seed, get_scenario

    _outputs_must_differ({"--out": args.out, "--loads": args.loads, "--rig": args.rig})
    for p in (args.out, args.loads):
        if p:
            check_writable(p)
    if args.rig:
        check_output_file(args.rig, (".json",))
    scenario = get_scenario(args.scenario)
    check_duration(scenario, args.duration)
    check_seed(args.seed)
    perturbation = Perturbation(n_segments=args.segments, max_shift=args.max_shift, cam_shift=args.cam_shift)
    try:
        daq = DAQSettings(sample_rate_hz=args.sample_rate, bits=args.bits)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    measured, run = emulate(scenario, args.seed, args.duration, perturbation, daq,
                            progress=progress_bar(f"emulating {scenario.name} seed {args.seed}"))
    # all or none: the measurement, the rig's true loads and its parameters describe one asset
    written = write_tables([(measured, args.out)] + ([(run.loads, args.loads)] if args.loads else []),
                           documents=[(rig_parameters(run.values), args.rig)] if args.rig else ())
    print(f"{scenario.name} seed {args.seed} on the emulated rig: downhole truth says {run.label}; "
          f"wrote {', '.join(map(str, written))}")
    return 0


def _twin(args) -> int:
    from orchestrator.twin.follow import follow
    from orchestrator.twin.twin import TwinSettings, run_twin, summary_lines

    from fmus.files import check_output_dir

    if bool(args.input) == bool(args.follow):
        raise InputError("give --input FILE, or --follow FILE for a file that is still being written")
    if args.follow and args.calibration:
        raise InputError("--calibration goes with --input: --follow prognoses the nominal rig")
    if args.calibrate and args.calibration:
        raise InputError("--calibrate makes a calibration; --calibration DIR uses one: give one of them")
    if args.recalibrate and not args.follow:
        raise InputError("--recalibrate goes with --follow")
    if args.budget is not None and not (args.recalibrate or args.calibrate):
        raise InputError("--budget goes with --calibrate or --recalibrate")
    if args.follow and args.calibrate:
        raise InputError("--calibrate goes with --input: with --follow, --recalibrate calibrates at a drift")
    if args.parameters is not None and not args.recalibrate:
        raise InputError("--parameters goes with --recalibrate")
    if args.scheduler and not args.recalibrate:
        raise InputError("--scheduler goes with --recalibrate: the calibrations at a drift run on that cluster")
    from orchestrator.calibration.rig import parameter_names

    names = parameter_names(args.parameters)
    if args.recalibrate:
        from orchestrator.calibration.calibrate import plan
        from orchestrator.calibration.rig import DEFAULT_BUDGET, rig_parameters
        from orchestrator.experiments.scenarios import library

        # refused before any work: an unknown name, or a budget too small for the condition that
        # calibrates the most parameters
        budget = DEFAULT_BUDGET if args.budget is None else args.budget
        plan(budget, max(len(rig_parameters(sc, names)[0]) for sc in library().values()), True)
        if args.scheduler:
            from orchestrator.calibration.evaluation import check_scheduler

            check_scheduler(args.scheduler)
    if args.calibration:
        from orchestrator.calibration.result import read_calibration

        read_calibration(args.calibration)  # a missing or malformed one is refused before any work
    check_output_dir(args.out)
    settings = TwinSettings(window_s=args.window, hop_s=args.hop, duration=args.sim_duration, seed=args.seed,
                            geometry=args.geometry, material=args.material, calibration=args.calibration,
                            calibrate=args.calibrate, budget=args.budget,
                            workers=args.workers,
                            **({} if args.life_draws is None else {"life_draws": args.life_draws}),
                            **({} if args.attractor_states is None else {"attractor_states": args.attractor_states}))
    if args.follow:
        on_drift = None
        if args.recalibrate:
            from orchestrator.twin.follow import recalibrating

            on_drift = recalibrating(args.out, budget, names, args.workers, args.scheduler)
        follow(args.follow, args.model, args.out, settings, max_idle_s=args.max_idle, on_drift=on_drift)
        return 0
    report = run_twin(args.input, args.model, args.out, settings, progress=sys.stderr.isatty())
    print(f"report: {Path(args.out) / 'report.html'}")
    print("\n".join(summary_lines(report)))
    return 0


def _demo(args) -> int:
    import time

    from classifiers.cli import train
    from orchestrator.experiments.dataset import DatasetSpec, generate
    from orchestrator.experiments.emulate import emulate
    from orchestrator.experiments.io import write_table
    from orchestrator.experiments.scenarios import get_scenario, library, library_settle
    from orchestrator.system.spec import builtin_fmu_dir
    from orchestrator.twin.twin import TwinSettings, run_twin, summary_lines

    from fmus.files import check_output_dir

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    out = check_output_dir(args.out)
    t0 = time.monotonic()

    def step(text):
        print(f"[{time.monotonic() - t0:6.0f} s] {text}", flush=True)

    step("building the FMUs")
    builtin_fmu_dir()
    step(f"generating the training set: {len(library())} classes x {args.runs_per_class} runs x {args.duration:g} s")
    data = out / "training_set"
    manifest = generate(DatasetSpec(out=str(data.resolve()), classes=tuple(library()),
                                    runs_per_class=args.runs_per_class, duration=args.duration),
                        workers=args.workers, progress=sys.stderr.isatty(), train_window=args.window)
    print(_dataset_summary(manifest, data))
    step("training the HMM bank")
    model = out / "model"
    print(train(data, model, settle_of=library_settle, window=args.window, restarts=2, n_iter=30, daq_copies=1))
    step(f"emulating a measurement of the physical rig in {args.condition}")
    measured, run = emulate(get_scenario(args.condition), seed=1000, duration=args.duration)
    write_table(measured, out / "measurement.csv")
    step(f"running the twin on it (the emulated rig's downhole truth: {run.label})")
    report = run_twin(out / "measurement.csv", model, out / "twin",
                      TwinSettings(window_s=args.window, duration=args.duration), progress=sys.stderr.isatty())
    step(f"report in {out / 'twin' / 'report.html'}")
    *details, last = summary_lines(report)
    print("\n".join(details))
    step(last)
    return 0


def _scenarios(args) -> int:
    from orchestrator.experiments.scenarios import library
    from orchestrator.experiments.truth import thresholds

    from fmus.physics import ports

    units = ports.units()

    def unit(key):
        u = units.get(key, "1")
        return "" if u == "1" else f" {u}"

    for s in library().values():
        print(f"{s.name:7s} {s.mechanism:10s} {s.severity or '-':2s} {s.description}")
        print(f"          duration {s.duration:g} s, truth measured after the settling time {s.settle:g} s")
        for k, v in s.operating.items():
            var = s.variation.get(k)
            print(f"          {k} = {v:g}{unit(k)}" + (f"   varies: {var}" if var else ""))
        for k, v in s.variation.items():
            if k not in s.operating:
                print(f"          {k}   varies: {v}")
    print("\nTruth thresholds (label = first mechanism that holds: whirl, stick-slip, bit bounce; else NORMAL):")
    for mech, t in thresholds().items():
        print(f"  {mech}: " + ", ".join(f"{k} = {v}" for k, v in t.items()))
    return 0


def _dataset(args) -> int:
    from fmus.files import check_output_dir

    from orchestrator.experiments.dataset import DatasetSpec, generate
    from orchestrator.experiments.scenarios import library

    if args.workers is not None and args.scheduler:
        raise InputError("give --workers or --scheduler, not both")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    classes = tuple(args.classes) if args.classes else tuple(library())
    if not classes:
        raise InputError("the scenario library is empty")
    check_output_dir(args.out, make=False)  # made once the set's settings are checked
    spec = DatasetSpec(out=str(Path(args.out).resolve()), classes=classes, runs_per_class=args.runs_per_class,
                       duration=args.duration, first_seed=args.first_seed, file_format=args.format,
                       loads=args.loads, model_variation=args.model_variation, emulate=args.emulate,
                       segments=args.segments, max_shift=args.max_shift, cam_shift=args.cam_shift, fill=args.fill)
    manifest = generate(spec, workers=args.workers, scheduler=args.scheduler, progress=sys.stderr.isatty())
    print(_dataset_summary(manifest, args.out))
    return 0 if (manifest["status"] == "ok").all() else 1


def _dataset_summary(manifest, out) -> str:
    ok = manifest[manifest["status"] == "ok"]
    bad_labels = ok[~ok["label_ok"].astype(bool)]
    return (f"{len(ok)} of {len(manifest)} runs ok in {out}/manifest.csv; "
            f"{len(bad_labels)} contradict their scenario by downhole truth"
            + (f": {', '.join(bad_labels['run_id'])}" if len(bad_labels) else ""))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate", help="run one scenario through the co-simulated FMUs and write CSV/Parquet",
        description="Co-simulate the motor, coupling and drillstring FMUs (fmpy, fixed step) for one "
                    "scenario and seed. Writes the surface measurements (time, motor_current [A], "
                    "axial_acceleration [m/s2], rotary_speed [rad/s], lateral_acceleration [m/s2]), "
                    "optionally the bit-joint loads (time, Fx, Fy, Fz [N], Mx, My, Mz [N.m]) and the "
                    "downhole truth, and prints the label the truth decides.")
    p.add_argument("--scenario", required=True, help="scenario name (see `drilltwin scenarios`) or a .toml file")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time [s], longer than the scenario's settling time (see `drilltwin scenarios`; "
                        "default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run-to-run variation (default 0)")
    p.add_argument("--set", action="append", metavar="COMPONENT.PARAM=VALUE",
                   help="override any FMU parameter or start value, e.g. drillstring.n_segments=18 (repeatable)")
    p.add_argument("--out", required=True, metavar="FILE", help="measurement table (.csv or .parquet)")
    p.add_argument("--loads", metavar="FILE", help="bit-joint load table (.csv or .parquet)")
    p.add_argument("--truth", metavar="FILE", help="downhole truth table (.csv or .parquet)")
    p.add_argument("--system", metavar="FILE.ssp", help="simulate this SSP system instead of the built-in one")
    p.add_argument("--replace", metavar="COMPONENT=FILE.fmu", help="play a component by another FMU, e.g. motor=Vendor.fmu")
    p.add_argument("--map", metavar="FILE.toml", help="with --replace: how the FMU's variables map onto the component's ports")
    p.add_argument("--write-ssp", metavar="FILE.ssp", help="with --replace: also write the resulting system as an SSP")
    p.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 1e-3; coarser than 5e-3 is warned about)")
    p.add_argument("--method", choices=("gauss-seidel", "jacobi"), default="gauss-seidel", help="coupling scheme")
    p.set_defaults(handler=_simulate)
    d = subparsers.add_parser(
        "dataset", help="generate a synthetic training set: seeded runs per class, parallel and resumable",
        description="Run every class of the scenario library N times with seeds first-seed.. and write one "
                    "Parquet (or CSV) file per run plus DIR/manifest.csv (scenario, seed, every value, truth "
                    "metrics, label by truth, status, error, package version, FMU checksums). Runs in local "
                    "processes by default, or on a Dask cluster with --scheduler. Run the same command again "
                    "to complete an interrupted set: finished runs are not redone.")
    d.add_argument("--out", required=True, metavar="DIR", help="dataset folder")
    d.add_argument("--runs-per-class", type=int, required=True, metavar="N", help="seeded runs of each class")
    d.add_argument("--duration", type=float, required=True, metavar="S",
                   help="simulated seconds per run, longer than the classes' settling time")
    d.add_argument("--classes", nargs="+", metavar="NAME", help="subset of the scenario library (default: all)")
    d.add_argument("--first-seed", type=int, default=0, help="seed of each class's first run (default 0)")
    d.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    d.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="address of a Dask distributed scheduler")
    d.add_argument("--format", choices=("parquet", "csv"), default="parquet", help="run file format")
    d.add_argument("--loads", action="store_true", help="also write each run's bit-joint loads")
    d.add_argument("--model-variation", type=float, default=0.0, metavar="F",
                   help="domain randomisation: spread stiffness, damping, friction, motor constants and cam step "
                        "by up to this fraction per run, on the training model's form (default 0: nominal)")
    d.add_argument("--fill", action="store_true",
                   help="run further seeds of a scenario until its class holds N runs by downhole truth "
                        "(at most 5 N runs of a scenario; for training sets)")
    d.add_argument("--emulate", action="store_true",
                   help="run every job on the physical-twin emulator (as `drilltwin emulate`): an evaluation set "
                        "of 'measured' data, labelled by the emulated run's downhole truth")
    d.add_argument("--segments", type=int, default=12, help="with --emulate: segments of the emulated rig (default 12)")
    d.add_argument("--max-shift", type=float, default=0.15,
                   help="with --emulate: largest relative parameter shift (default 0.15)")
    d.add_argument("--cam-shift", type=float, default=0.15, help="with --emulate: largest relative cam-step shift (default 0.15)")
    d.set_defaults(handler=_dataset)
    e = subparsers.add_parser(
        "emulate", help="emulate a measurement of the physical rig (perturbed model + DAQ) as CSV",
        description="A stand-in for measured data: the scenario run on a rig that differs from the "
                    "training model (more segments; stiffness, damping, friction and motor constants "
                    "shifted by up to --max-shift; a different cam step), recorded through the DAQ model "
                    "(anti-alias filter, sampling, 12-bit quantisation over the sensor ranges, noise, gain "
                    "and offset error). Same CSV schema as `simulate`. With --loads and --rig, also the rig's "
                    "true bit-joint loads and its parameter values, to check a twin against an asset whose "
                    "truth is known; the files are written all or none.")
    e.add_argument("--scenario", required=True, help="scenario name (see `drilltwin scenarios`) or a .toml file")
    e.add_argument("--seed", type=int, default=0, help="seed of the run and of the rig's differences (default 0)")
    e.add_argument("--duration", type=float, default=None,
                   help="simulated time [s], longer than the scenario's settling time (default: the scenario's)")
    e.add_argument("--out", required=True, metavar="FILE", help="emulated measurement (.csv or .parquet)")
    e.add_argument("--loads", metavar="FILE",
                   help="the emulated rig's true bit-joint loads, before any DAQ (time [s], Fx, Fy, Fz [N], "
                        "Mx, My, Mz [N.m]; .csv or .parquet)")
    e.add_argument("--rig", metavar="FILE.json",
                   help="the emulated rig's parameter values as {\"component.parameter\": value}: every value "
                        "its run was given (the operating point and the scenario's draws, every shifted parameter, "
                        "the cam step, drillstring.n_segments)")
    e.add_argument("--segments", type=int, default=12, help="segments of the emulated rig (default 12)")
    e.add_argument("--max-shift", type=float, default=0.15, help="largest relative parameter shift (default 0.15)")
    e.add_argument("--cam-shift", type=float, default=0.15, help="largest relative cam-step shift (default 0.15)")
    e.add_argument("--sample-rate", type=float, default=1000.0, help="DAQ sample rate [Hz] (default 1000)")
    e.add_argument("--bits", type=int, default=12, help="ADC resolution (default 12)")
    e.set_defaults(handler=_emulate)
    t = subparsers.add_parser(
        "twin", help="the digital twin: classify a measurement, re-run its condition, predict the joint's life",
        description="Classify the measured surface signals (HMM bank), re-run the bond-graph system in every "
                    "plausible condition to get the bit-joint load history (kept in a database and reused), "
                    "run the fatigue prognosis and write report.html, report.json, loads.csv and the VTU life "
                    "field. With --calibration, on the calibrated rig. With --follow, keep classifying a file as "
                    "rows are appended (only the new rows are read at each poll) and report, with their time, "
                    "changes of condition (with the new prognosis), parameter drifts (the statistics that moved; "
                    "with --recalibrate, the parameters) and sensor faults; DIR/follow.json says how far the twin "
                    "has read.")
    t.add_argument("--input", metavar="FILE", help="measurement CSV (or Parquet)")
    t.add_argument("--follow", metavar="FILE", help="measurement CSV still being written (live DAQ)")
    t.add_argument("--model", required=True, metavar="MODEL", help="model directory from `drilltwin train`")
    t.add_argument("--out", required=True, metavar="DIR", help="report folder")
    t.add_argument("--window", type=float, default=None, help="classification window [s] (default: the model's)")
    t.add_argument("--hop", type=float, default=None, help="hop between windows [s]")
    t.add_argument("--sim-duration", type=float, default=10.0, help="length of each reconfigured run [s] (default 10)")
    t.add_argument("--seed", type=int, default=0, help="seed of the reconfigured runs")
    t.add_argument("--geometry", metavar="FILE.toml", help="joint geometry for the fatigue model")
    t.add_argument("--material", metavar="FILE.toml", help="material data for the fatigue model")
    t.add_argument("--calibration", metavar="DIR",
                   help="calibration from `drilltwin calibrate`: prognose the calibrated rig (its values and segment "
                        "count over the condition's scenario), beside the nominal rig and with a life interval")
    t.add_argument("--calibrate", action="store_true",
                   help="calibrate the rig on the measurement first (as `drilltwin calibrate` does, into "
                        "DIR/calibration) and prognose the calibrated rig; about 10 CPU-minutes for 30 s of data")
    t.add_argument("--life-draws", type=int, default=None, metavar="K",
                   help="with --calibration: posterior parameter sets propagated into the 5-95 %% life interval, "
                        "each one reconfigured run from an initial state of its own and one fatigue prognosis, "
                        "weighted by how well its surface statistics match the measurement's "
                        "(default 15; 0: none)")
    t.add_argument("--attractor-states", type=int, default=None, metavar="N",
                   help="with --calibration: initial states searched at the posterior medians for the rig's attractor "
                        "(the drillstring's motion has several for one set of parameters): each a reconfigured run "
                        "for its loads and surface statistics only, weighed with the draws; the fatigue runs only for "
                        "the members that hold 95 %% of the weight (default 48, about 1.4 CPU-s each for 12 s; 0: none)")
    compute = t.add_mutually_exclusive_group()
    compute.add_argument("--workers", type=int, default=None,
                         help="with --calibration: local processes for the nominal run and the draws (default: one per "
                              "core); with --calibrate or --recalibrate also the calibration's")
    add_scheduler_option(compute)
    t.add_argument("--max-idle", type=float, default=None, help="with --follow: stop after this many seconds without new rows")
    t.add_argument("--recalibrate", action="store_true",
                   help="with --follow: at a parameter drift, calibrate the rig on the rows before and after its onset "
                        "(`drilltwin calibrate`) and report the parameters that moved, writing both calibrations "
                        "to DIR/drift_<onset>s/")
    t.add_argument("--budget", type=int, default=None, metavar="N",
                   help="with --calibrate or --recalibrate: co-simulations per calibration (default: calibrate's, 240)")
    t.add_argument("--parameters", metavar="LIST",
                   help="with --recalibrate: comma-separated component.parameter names to recalibrate, e.g. "
                        "drillstring.bit_mu_c,drillstring.bit_mu_brk (default: as `drilltwin calibrate`, the condition's "
                        "operating values, the emulator's shifted parameters and the cam step); fewer names need a "
                        "smaller --budget")
    t.set_defaults(handler=_twin)
    dm = subparsers.add_parser(
        "demo", help="the whole twin on a fresh machine: FMUs, training set, training, an emulated measurement, the report",
        description="Build the FMUs, generate a small training set, train the HMM bank, emulate a measurement "
                    "of the physical rig (perturbed model + DAQ) and run the twin on it, writing the report.")
    dm.add_argument("--out", required=True, metavar="DIR", help="folder for the set, the model and the report")
    dm.add_argument("--runs-per-class", type=int, default=4, help="training runs per class (default 4)")
    dm.add_argument("--duration", type=float, default=12.0, help="seconds per training run and of the measurement")
    dm.add_argument("--window", type=float, default=8.0, help="classification window [s]")
    dm.add_argument("--condition", default="BB-M", help="condition of the emulated measurement (default BB-M)")
    dm.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    dm.set_defaults(handler=_demo)
    s = subparsers.add_parser(
        "scenarios", help="list the scenario library with its parameters and truth thresholds",
        description="Print the ten scenarios (stick-slip, bit bounce and whirl at three severities, and "
                    "NORMAL): operating point, run-to-run variation, default duration and settling time, "
                    "and the downhole-truth thresholds that decide a run's label.")
    s.set_defaults(handler=_scenarios)
