"""The twin's attractor search on real co-simulations: one rig (an emulated SS-M rig's true
parameters) whose initial states fall on attractors with Fz std 12-13 N and 24-26 N; the measurement
is one more initial state on the first; the weighted prognosis follows it."""

import numpy as np
import pytest

from orchestrator.calibration.oracle import oracle_calibration
from orchestrator.experiments.emulate import Perturbation, rig_parameters
from orchestrator.experiments.run import run_scenario
from orchestrator.experiments.scenarios import get_scenario
from orchestrator.twin.attractors import ensemble_figures
from orchestrator.twin.twin import TwinSettings, calibrated_ensemble

from test_calibrated_rig import COARSE_JOINT  # noqa: E402 (pytest puts this folder on the path)

#: Emulator seed of the rig; its 8 s runs from scenario seeds 0-23 (measured): Fz std 12.1-13.3 N
#: for seeds 3, 7, 12, 14, 17, 21; 24-26 N for 9, 18, 19, 20, 23; others between.
RIG_SEED = 4141
MEASURED_SEED = 12          # the "rig": Fz std 12.8 N
FIRST_SEED = 16             # the search's initial states: seeds 17-23, two of them on the measured attractor


@pytest.mark.slow  # about 60 CPU-s: nine co-simulations and three fatigue prognoses in spawned processes
def test_the_weighted_prognosis_follows_the_measured_attractor(tmp_path):
    scenario = get_scenario("SS-M")
    rig = rig_parameters(Perturbation().apply(scenario.sample(RIG_SEED), RIG_SEED))
    calibration = oracle_calibration(rig, "SS-M", n=50)
    measured = run_scenario(scenario, MEASURED_SEED, 8.0, overrides=calibration.values())
    loads = measured.loads[measured.loads["time"] >= 2.0]
    truth = float(np.std(loads["Fz"], ddof=1))
    (tmp_path / "joint.toml").write_text(COARSE_JOINT)
    settings = TwinSettings(duration=8.0, seed=FIRST_SEED, life_draws=0, attractor_states=7, workers=2,
                            geometry=str(tmp_path / "joint.toml"))
    ensemble, _ = calibrated_ensemble(calibration, "SS-M", settings, measured.measurements, identified=None)
    members = ensemble["members"]
    fz = {m["seed"]: m["Fz"] for m in members}
    print(f"measured Fz std {truth:.2f} N; members {({k: round(v, 2) for k, v in fz.items()})}; weights "
          f"{np.round(ensemble['weights'], 3).tolist()}; weighted median {ensemble['Fz']['median']:.2f} N")
    assert ensemble["searched"] == 7 and ensemble["weighted"] and sorted(fz) == list(range(17, 24))
    assert sum(abs(v / truth - 1) < 0.1 for v in fz.values()) == 2  # the two on the measured attractor
    assert ensemble["Fz"]["median"] == pytest.approx(truth, rel=0.1)
    alike = ensemble_figures(members, np.full(len(members), 1 / len(members)))
    assert alike["Fz"]["median"] > 1.5 * truth
    # the fatigue went to the members that carry the weight, and only to them
    prognosed = [m for m in members if m["min_life_s"] is not None]
    assert ensemble["prognosed"] == len(prognosed) < len(members) and ensemble["prognosed_weight"] >= 0.95
    assert {m["seed"] for m in prognosed} >= {17, 21} and all(m["Fz"] < 1.5 * truth for m in prognosed)
    assert 0 < ensemble["min_life_s"]["median"] < np.inf and ensemble["equivalent_stress_Pa"]["median"] > 0
