"""The twin on a calibrated rig: an oracle calibration (the emulated rig's true parameters, written
in calibrate's format with a small spread) moves the twin's loads from the nominal model's to the
rig's own, and the report carries the calibrated prognosis."""

import json

import numpy as np
import pytest

from fmus.errors import InputError
from orchestrator.calibration.oracle import oracle_calibration
from orchestrator.calibration.result import FIT_FIGURE, read_calibration, save_estimates
from orchestrator.cli import main
from orchestrator.twin.twin import TwinSettings, applicable, load_history, rig_calibration

#: A coarse mesh of the default joint: the prognosis machinery, not the stress's convergence.
COARSE_JOINT = """
[geometry]
string_diameter = 6.35e-3
shank_diameter = 9.525e-3
fillet_radius = 0.635e-3
string_length = 19.05e-3
shank_length = 14.2875e-3
[mesh]
fillet_size = 1.0
far_size = 1.0
"""


def amplitudes(loads, settle=2.0):
    """std of Fz [N], Mz [N.m] and the bending moment [N.m] after the start-up."""
    late = loads[loads["time"] >= settle]
    return np.array([late["Fz"].std(), late["Mz"].std(), np.hypot(late["Mx"], late["My"]).std()])


@pytest.fixture(scope="module")
def whirl_rig(tmp_path_factory):
    """An emulated WH-L rig on an unseen seed: its true loads, and its oracle calibration's folder."""
    import pandas as pd

    root = tmp_path_factory.mktemp("rig")
    assert main(["emulate", "--scenario", "WH-L", "--seed", "4242", "--duration", "6", "--out", str(root / "meas.csv"),
                 "--loads", str(root / "loads.parquet"), "--rig", str(root / "rig.json")]) == 0
    from orchestrator.experiments.emulate import read_rig

    calibration = oracle_calibration(read_rig(root / "rig.json"), "WH-L", spread=0.02, n=100)
    save_estimates(calibration, root / "cal")
    return root, pd.read_parquet(root / "loads.parquet")


def test_calibrated_rig_moves_the_loads_from_the_nominal_models_to_the_rigs(whirl_rig):
    root, true_loads = whirl_rig
    settings = TwinSettings(duration=6.0, calibration=str(root / "cal"))
    calibration = rig_calibration(settings, root / "meas.csv", "WH-L")
    assert calibration.n_segments == 12 and calibration.values()["drillstring"]["n_segments"] == 12
    truth = amplitudes(true_loads)
    nominal, _, _ = load_history("WH-L", settings)
    calibrated, record, reused = load_history("WH-L", settings, overrides=calibration.values())
    err_nominal, err_calibrated = amplitudes(nominal) / truth - 1, amplitudes(calibrated) / truth - 1
    print(f"twin / truth - 1 (Fz, Mz, bending std): nominal {np.round(err_nominal, 3)}, calibrated {np.round(err_calibrated, 3)}")
    # measured: nominal +700 %, +490 %, +390 % (the 9-segment nominal string whirls far harder);
    # calibrated -39 %, -34 %, +12 % (another realisation of the rig's motion: its initial state is not calibrated)
    assert (np.abs(err_calibrated) < np.abs(err_nominal) / 4).all()
    assert (np.abs(err_calibrated) < 0.6).all()
    # the database keys the calibrated rig by its values: a history of its own, reused when asked again
    assert not reused and record["values"]["drillstring"]["n_segments"] == 12
    assert load_history("WH-L", settings, overrides=calibration.values())[2] is True
    assert not (calibrated["Fz"].to_numpy() == nominal["Fz"].to_numpy()).all()


def test_a_calibration_in_another_condition_lends_only_the_rigs_parameters():
    values = {"motor": {"v": -8.4, "R": 2.3}, "drillstring": {"wob": 19.0, "cam_step": 4.4e-3, "bit_mu_c": 0.33,
                                                            "E": 2.1e11, "n_segments": 12}}
    assert applicable(values, "SS-M", "SS-M") == values
    # SS-M's operating point and the parameters WH-L sets itself stay WH-L's; stiffness, motor resistance
    # and the segment count are the rig's whatever it drills
    assert applicable(values, "SS-M", "WH-L") == {"motor": {"R": 2.3}, "drillstring": {"E": 2.1e11, "n_segments": 12}}


def test_a_calibration_from_another_condition_is_warned_about_and_reported(whirl_rig, tmp_path):
    """The whole calibrated report, with the interval, is checked end to end in
    twin_end_to_end_checks.py; here the part a calibration from another condition changes."""
    from orchestrator.twin.report import calibration_section
    from orchestrator.twin.twin import calibrated_prognosis

    root, _ = whirl_rig
    (tmp_path / "joint.toml").write_text(COARSE_JOINT)
    (root / "cal" / FIT_FIGURE).write_bytes(b"\x89PNG fit")
    settings = TwinSettings(duration=4.0, calibration=str(root / "cal"), life_draws=0,
                            geometry=str(tmp_path / "joint.toml"))
    part = calibrated_prognosis(read_calibration(root / "cal"), "SS-M", settings, tmp_path)
    cal = part["calibration"]
    assert cal["warning"] and "made in WH-L" in cal["warning"] and "operating point" in cal["warning"]
    assert {p["name"] for p in cal["parameters"]} >= {"motor.v", "drillstring.bit_mu_c", "drillstring.wall_clearance"}
    wob = next(p for p in cal["parameters"] if p["name"] == "drillstring.wob")
    assert wob["prior_low"] < wob["q05"] < wob["median"] < wob["q95"] < wob["prior_high"] and wob["identifiable"]
    assert part["life_interval"] is None and part["nominal_and_interval_cost"]["prognoses"] == 1
    assert 0 < part["nominal_life_s"] < np.inf
    assert (tmp_path / "calibration_fit.png").read_bytes() == b"\x89PNG fit" and cal["fit_figure"] == "calibration_fit.png"
    page = "".join(calibration_section({**part, "identified_life_s": 3600.0}))
    assert "drillstring.wob" in page and "Warning: the calibration was made in WH-L" in page
    json.dumps(part)  # what report.json holds


def test_bad_calibration_directories_are_one_line_and_exit_2(tmp_path, capsys):
    meas = tmp_path / "meas.csv"
    meas.write_text("time\n0\n")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "calibration.json").write_text("{not json")
    unknown = tmp_path / "unknown"
    cases = [(["--calibration", str(tmp_path / "missing")], "not a calibration directory"),
             (["--calibration", str(bad)], "malformed calibration"),
             (["--calibration", str(bad), "--life-draws", "1"], "malformed calibration"),
             (["--follow", str(meas), "--calibration", str(bad)], "--calibration goes with --input")]
    for extra, message in cases:
        args = ["twin", "--model", str(tmp_path / "model"), "--out", str(tmp_path / "out"), *extra]
        if "--follow" not in extra:
            args += ["--input", str(meas)]
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out").exists()
    with pytest.raises(InputError, match="--life-draws"):
        TwinSettings(life_draws=1)
    # a calibration naming a parameter the system lacks is refused before any run
    from orchestrator.calibration.result import Calibration, Estimate, Prior
    import pandas as pd

    wrong = Calibration("SS-M", (Estimate("drillstring.bit_mu", "1", Prior(0.3, 0.2, 0.4), 0.3, 0.29, 0.31, True),),
                        pd.DataFrame({"drillstring.bit_mu": [0.3], "weight": [1.0]}), {})
    save_estimates(wrong, unknown)
    with pytest.raises(InputError, match="bit_mu_c"):
        rig_calibration(TwinSettings(calibration=str(unknown)), meas, "SS-M")
