"""The co-simulation master: step order, time grid, accuracy against the monolithic run, clean-up."""

import numpy as np
import pytest

from fmus.errors import InputError, SimulationError
from orchestrator.master import SolverSettings
from orchestrator.monolithic import at_half_step, perturbed, run_monolithic

SURFACE = [("motor", "i"), ("drillstring", "platform.a"), ("drillstring", "top.w"), ("drillstring", "top.a_lat")]
CASE = {"motor": {"v": 12.0}, "drillstring": {"cam_step": 0.004, "lateral_disturbance": 2e-3, "bit_imbalance": 1e-3}}


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_gauss_seidel_order_follows_causality(system):
    m = system.master()
    # the coupling's outputs depend on its inputs: it is stepped after the motor and the drillstring
    assert m.order.index("coupling") > m.order.index("motor")
    assert m.order.index("coupling") > m.order.index("drillstring")


def test_time_grid_and_output_interval(system):
    with system.master(SolverSettings(step_size=1e-3, output_interval=5e-3)) as m:
        r = m.run(0.1, values=CASE, record=[("motor", "i")])
    assert len(r.time) == 21
    assert np.array_equal(r.time, np.arange(21) * 5e-3)
    with pytest.raises(InputError, match="whole multiple"):
        SolverSettings(step_size=1e-3, output_interval=2.5e-3)


# RMS agreement of each surface signal with the monolithic run at a 1 ms communication step, within
# the 1 % target. Measured on this bit-bounce case: current 0.01 %, platform axial acceleration
# 0.22 %, rotary speed 0.02 %, lateral acceleration 0.15 % (it used to miss on both accelerations,
# 1.8 and 2.0 %, with the coupling's torque held over the step); the reference itself moves by at
# most 0.14 % at half its internal step or with a 1e-7 change of its supply voltage.
TOLERANCE = 0.01


def test_cosimulation_matches_monolithic_run(system):
    with system.master() as m:
        cosim = m.run(5.0, values=CASE, record=SURFACE)
    mono = run_monolithic(CASE, 5.0, 1e-3, record=SURFACE)
    skip = 1000
    for key in SURFACE:
        a, b = rms(cosim[key][skip:]), rms(mono[key][skip:])
        print(key, a, b, f"{100 * abs(a - b) / b:.2f} %")
        assert abs(a - b) <= TOLERANCE * b, key


# Every scenario (issue 3: "within 1 % on the RMS of each surface signal for a 5 s run of every
# scenario"), seed 0, RMS after the first second. Where the 1 % does not hold, the entry is an
# expected failure with the measured difference, how far the monolithic reference itself moves
# when its internal step is halved, and how far it moves when its supply voltage or initial bow is
# changed by 1e-7 of itself (1.2 uV in 12 V)
# (python tests/benchmarks/bench_cosim_accuracy.py --half-step --sensitivity).
# Holding the coupling's torque over the 1 ms step was the main error (18 misses, NORMAL axial
# 22.7 %); both the drillstring and the motor now follow the coupling's expansion through the step,
# each extrapolating the other side with its speed and its acceleration over the last step (README,
# "The FMUs and their ports"); the 20 entries of the regular scenarios are within 0.16 %. What
# misses is runs whose RMS is decided by their trajectory's sensitivity (impacts, grazing wall
# contact, stick-slip transitions): a 1e-7 relative perturbation, far below any interface error,
# moves seven of them by 0.46-1.7 %, and 1e-5 the other three (BB-H lateral, WH-M) by 0.45-10 %,
# so only a bit-identical replay of the monolithic run could match them to 1 %. Over 40 seeds
# (bench_cosim_accuracy.py --seeds 40) the mean RMS of every one of these scenarios agrees within
# 1 % (largest: WH-H axial, -0.85 %). Over seeds 0..19 of every scenario, every entry whose
# reference determines its own RMS to 0.5 % (half step and 1e-7 perturbation) is within 1 %
# (bench_cosim_accuracy.py --determinacy 20); each excused miss below is checked to be one whose
# reference does not (test_every_excused_miss_is_an_entry_its_reference_does_not_determine).
MEASURED_MISS = {  # (scenario, signal): (measured, monolithic at dt/2, monolithic perturbed by 1e-7) [%]
    ("SS-M", "motor_current"): (1.68, 1.41, 1.17), ("SS-M", "rotary_speed"): (1.13, 0.73, 0.61),
    ("SS-M", "lateral_acceleration"): (1.55, 1.60, 0.46),
    ("BB-H", "axial_acceleration"): (2.56, 0.80, 1.61), ("BB-H", "lateral_acceleration"): (2.03, 2.27, 0.002),
    ("WH-H", "axial_acceleration"): (11.2, 10.9, 1.73),
    ("WH-M", "axial_acceleration"): (5.98, 5.02, 0.008), ("WH-M", "lateral_acceleration"): (2.21, 4.53, 0.09),
    ("WH-L", "axial_acceleration"): (7.54, 4.79, 1.59), ("WH-L", "lateral_acceleration"): (4.98, 7.35, 1.13),
}


def _scenario_cases():
    from fmus.signals import MEASUREMENTS
    from orchestrator.scenarios import library

    for scen in library():
        for sig in MEASUREMENTS:
            miss = MEASURED_MISS.get((scen, sig.name))
            marks = [pytest.mark.xfail(reason=f"measured {miss[0]} % (target 1 %; the monolithic run moves by "
                                              f"{miss[1]} % with half its internal step and by {miss[2]} % when "
                                              "perturbed by 1e-7)", strict=False)] if miss else []
            yield pytest.param(scen, sig.name, sig.source, marks=marks, id=f"{scen}-{sig.name}")


@pytest.fixture(scope="module")
def scenario_rms(system):
    """RMS after 1 s of every surface signal, co-simulated and monolithic, per scenario (5 s runs)."""
    from fmus.signals import MEASUREMENTS
    from orchestrator.scenarios import get_scenario, library

    keys = [sig.source for sig in MEASUREMENTS]
    out = {}
    with system.master() as m:
        for scen in library():
            values = get_scenario(scen).sample(0)
            cosim = m.run(5.0, values=values, record=keys)
            mono = run_monolithic(values, 5.0, 1e-3, record=keys)
            out[scen] = {k: (rms(cosim[k][1000:]), rms(mono[k][1000:])) for k in keys}
    return out


def test_the_misses_are_runs_a_rounding_level_perturbation_moves_and_the_passes_are_not():
    """The reason the misses are excused, checked: a 1e-7 relative change of the supply voltage
    (1.2 uV) moves SS-M's monolithic axial-acceleration RMS by more than the 1 % target, and leaves
    a regular run (SS-H) unmoved to 0.01 % (it responds in proportion: 3e-4 %)."""
    from orchestrator.scenarios import get_scenario

    key = ("drillstring", "platform.a")
    moved = {}
    for scen in ("SS-M", "SS-H"):
        values = get_scenario(scen).sample(0)
        bumped = dict(values, motor=dict(values["motor"], v=values["motor"]["v"] * (1 + 1e-7)))
        a, b = (rms(run_monolithic(v, 5.0, 1e-3, record=[key])[key][1000:]) for v in (values, bumped))
        moved[scen] = abs(a - b) / a
    print({k: f"{100 * v:.4f} %" for k, v in moved.items()})
    assert moved["SS-M"] > 0.01
    assert moved["SS-H"] < 1e-4


def test_every_excused_miss_is_an_entry_its_reference_does_not_determine(scenario_rms):
    """An expected failure above is excused only where the monolithic reference is itself not a
    number to the tolerance: at half its internal step, or with its supply voltage or initial bow
    changed by 1e-7 of itself, its RMS moves by at least half the 1 % target."""
    from fmus.signals import MEASUREMENTS
    from orchestrator.scenarios import get_scenario

    moved = {}
    for scen in sorted({s for s, _ in MEASURED_MISS}):
        values = get_scenario(scen).sample(0)
        sigs = [sig for sig in MEASUREMENTS if (scen, sig.name) in MEASURED_MISS]
        keys = [sig.source for sig in sigs]
        runs = [run_monolithic(v, 5.0, 1e-3, record=keys) for v in (at_half_step(values), *perturbed(values))]
        for sig in sigs:
            b = scenario_rms[scen][sig.source][1]
            moved[scen, sig.name] = max(abs(rms(r[sig.source][1000:]) - b) / b for r in runs)
    print({f"{s} {n}": f"{100 * v:.2f} %" for (s, n), v in moved.items()})
    assert moved.keys() == MEASURED_MISS.keys()
    determinate = [k for k, v in moved.items() if v < 0.005]
    assert not determinate, f"excused, but the reference determines them to 0.5 %: {determinate}"


@pytest.mark.parametrize("scenario,signal,source", list(_scenario_cases()))
def test_cosimulation_matches_monolithic_run_in_every_scenario(scenario_rms, scenario, signal, source):
    a, b = scenario_rms[scenario][source]
    print(f"{scenario} {signal}: co-sim {a:.6g}, monolithic {b:.6g}, {100 * abs(a - b) / b:.3f} %")
    assert abs(a - b) <= 0.01 * b


def test_gauss_seidel_beats_jacobi_against_the_monolithic_run(system):
    # Jacobi feeds the coupling one step older motions: a step more lag in the torque loop.
    key = ("drillstring", "top.w")
    with system.master(SolverSettings(method="jacobi")) as m:
        jac = rms(m.run(3.0, values=CASE, record=[key])[key][1000:])
    with system.master() as m:
        gs = rms(m.run(3.0, values=CASE, record=[key])[key][1000:])
    mono = rms(run_monolithic(CASE, 3.0, 1e-3, record=[key])[key][1000:])
    print(f"top.w RMS: monolithic {mono:.4f}, Gauss-Seidel {gs:.4f}, Jacobi {jac:.4f}")
    assert abs(gs - mono) < abs(jac - mono)
    assert abs(jac - mono) < 0.15 * mono


def test_failed_run_reports_the_fmu_message_and_frees_instances(system):
    m = system.master()
    with pytest.raises(SimulationError, match="diverged at t = "):
        m.run(0.5, values={"drillstring": {"max_step": 2e-4}}, record=SURFACE)
    assert m.slaves == {}
    # the same master runs again afterwards
    r = m.run(0.05, values=CASE, record=SURFACE)
    assert np.all(np.isfinite(r[("motor", "i")]))
    m.close()


def test_fmu_messages_reach_their_own_master_after_another_master_is_gone(system):
    """fmpy's logger proxy forwards every FMU's messages to one process-wide callback, the last
    registered (orchestrator.master._route): a message from a live instance must still reach its
    own master once a master registered later is closed and collected (it used to crash)."""
    import gc

    first, second = system.master(), system.master()
    first.run(0.01, values=CASE, record=SURFACE)
    second.run(0.01, values=CASE, record=SURFACE)  # registered last
    second.close()
    del second
    gc.collect()
    with pytest.raises(SimulationError, match=r"drillstring: .*diverged at t = "):
        first.run(0.5, values={"drillstring": {"max_step": 2e-4}}, record=SURFACE)
    texts = list(first.messages.by_instance["drillstring"])
    assert any("diverged at t = " in t for t in texts), texts
    first.close()


def test_zero_copy_inputs_and_outputs_change_no_result(system, monkeypatch):
    """The FMUs' C layer reads outputs and writes inputs straight from and into the Python slaves'
    vectors (fmus/status_shim.c): every instance says so, and turning it off gives the very same
    numbers."""
    rec = SURFACE + [("coupling", "twist"), ("drillstring", "bit.w")]
    on = system.master()
    a = on.run(0.3, values=CASE, record=rec)
    said = {name for name, texts in on.messages.by_instance.items() if any("zero-copy" in t for t in texts)}
    on.close()
    assert said == {"motor", "coupling", "drillstring"}
    monkeypatch.setenv("DRILLTWIN_FMU_ZERO_COPY", "0")
    off = system.master()
    b = off.run(0.3, values=CASE, record=rec)
    assert not any("zero-copy" in t for texts in off.messages.by_instance.values() for t in texts)
    off.close()
    for key in rec:
        assert np.array_equal(a[key], b[key]), key
    assert np.ptp(a[("drillstring", "bit.w")]) > 1.0  # the string really turned


def test_bad_connections_and_records_are_named(system):
    from orchestrator.master import Connection, Master
    from orchestrator.fmu import load_fmu

    fmus = {n: load_fmu(p) for n, p in system.components.items()}
    with pytest.raises(InputError, match="no variable 'flange.torque'"):
        Master(fmus, [Connection("coupling", "flange_a.tau", "motor", "flange.torque")])
    with pytest.raises(InputError, match="no component 'pump'"):
        Master(fmus, [Connection("pump", "q", "motor", "v")])


def test_a_coupling_without_its_expansion_holds_the_torque(system, tmp_path):
    # The coupling's expansion outputs are optional: our own coupling FMU plugged in through a map
    # that leaves them out (a vendor coupling without them) drops their connections, the
    # drillstring's expansion inputs keep their start value 0 and the torque is held over each
    # step, the co-simulation as it was before the expansion: NORMAL's platform acceleration
    # misses the monolithic run by 22.7 % (measured, 3 s run), against 0.21 % with the expansion.
    from fmus.physics import ports
    from orchestrator.scenarios import get_scenario
    from orchestrator.vendor import read_map, replace_component

    core = [p.name for p in ports.COUPLING.ports if not p.optional]
    optional = [p.name for p in ports.COUPLING.ports if p.optional]
    path = tmp_path / "map.toml"
    path.write_text("[variables]\n" + "".join(f'"{n}" = "{n}"\n' for n in core + optional[:1]))
    with pytest.raises(InputError, match="map all or none"):
        replace_component(system, "coupling", system.components["coupling"], read_map(path))
    path.write_text("[variables]\n" + "".join(f'"{n}" = "{n}"\n' for n in core))
    held = replace_component(system, "coupling", system.components["coupling"], read_map(path))
    assert len(held.connections) == len([c for c in system.connections
                                         if not (c.source == "coupling" and c.source_var in optional)])
    assert not any(c.target == "motor" and c.target_var != "flange.tau" and c.source == "coupling"
                   for c in held.connections)  # the motor's expansion inputs lost their source too
    values = get_scenario("NORMAL").sample(0)
    key = ("drillstring", "platform.a")
    mono = rms(run_monolithic(values, 3.0, 1e-3, record=[key])[key][1000:])
    out = {}
    for name, spec in (("held", held), ("expanded", system)):
        with spec.master() as m:
            out[name] = rms(m.run(3.0, values=values, record=[key])[key][1000:])
    print(f"platform.a RMS: monolithic {mono:.6g}, held {out['held']:.6g}, expanded {out['expanded']:.6g}")
    assert abs(out["held"] - mono) > 0.1 * mono
    assert abs(out["expanded"] - mono) < 0.01 * mono


_REPLAY = """
import hashlib, sys
from orchestrator.scenarios import get_scenario
from orchestrator.system import builtin_master
keys = [("motor", "i"), ("drillstring", "platform.a"), ("drillstring", "top.w"), ("drillstring", "top.a_lat")]
with builtin_master() as m:
    r = m.run(3.0, values=get_scenario("WH-H").sample(0), record=keys)
print(hashlib.sha256(b"".join(r[k].tobytes() for k in keys)).hexdigest())
"""


def test_a_seeded_run_is_bit_identical_whether_its_kernels_were_compiled_or_loaded_from_the_cache(tmp_path):
    # WH-H turns a last-bit difference into per-cent RMS differences within 3 s; with numba's fast
    # math ('reassoc', 'contract') the first process after a cold cache, which compiles the FMUs'
    # kernels, gave other bits than every later one, which loads them (measured, before the fix).
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, DRILLTWIN_CACHE=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[2]), os.environ.get("PYTHONPATH", "")]))
    runs = [subprocess.run([sys.executable, "-c", _REPLAY], env=env, capture_output=True, text=True, timeout=600)
            for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr[-2000:]
    cold, warm = (r.stdout.split()[-1] for r in runs)
    assert cold == warm
