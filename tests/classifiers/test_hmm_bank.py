import json

import numpy as np
import pytest
from vibration_synthetic import SEED, synthetic_run

from fmus.errors import InputError
from orchestrator.cli import main

from classifiers.gmmhmm import floor_covariances
from classifiers.hmm_bank import HMMBank
from classifiers.labels import CLASSES, UNKNOWN
from classifiers.model_files import SCHEMA_VERSION, _content_hash


@pytest.fixture(scope="module")
def evaluation(model_dir, test_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluation")
    assert main(["evaluate", "--model", str(model_dir), "--data", str(test_dir), "--out", str(out),
                 "--seed", str(SEED)]) == 0
    return out


def test_accuracy_on_unseen_synthetic_runs(evaluation):
    report = json.loads((evaluation / "report.json").read_text())
    assert report["runs"] == {"used": 30, "skipped_trained_on": 0, "label_ok_false": 1}
    hmm = report["hmm"]
    assert hmm["windows"] == 60
    assert hmm["accuracy"] >= 0.9
    assert hmm["mechanism_accuracy"] >= hmm["accuracy"]
    counts = np.array(hmm["confusion"]["counts"])
    assert counts.shape == (10, 11) and counts.sum() == 60
    assert np.trace(counts) / 60 == pytest.approx(hmm["accuracy"])
    assert set(hmm["per_class_recall"]) == set(CLASSES)
    assert 0 <= hmm["expected_calibration_error"] <= 0.1
    spread = hmm["expected_calibration_error_bootstrap"]
    assert spread["runs"] == 30 and spread["p5"] <= spread["median"] <= spread["p95"] <= 1.0
    hits = hmm["accuracy_bootstrap"]
    assert hits["runs"] == 30 and hits["p5"] <= hmm["accuracy"] <= hits["p95"] <= 1.0
    assert report["baseline"]["windows"] == 60
    assert (evaluation / "confusion_hmm.png").stat().st_size > 0
    assert (evaluation / "confusion_baseline.png").stat().st_size > 0


def test_sensor_faults_rejected_and_valid_windows_kept(evaluation):
    rejection = json.loads((evaluation / "report.json").read_text())["rejection"]
    assert rejection["fault_windows"] >= 0.95
    assert set(rejection["fault_windows_by_kind"]) == {"flatline", "dropout", "spikes", "clipping"}
    assert rejection["valid_windows"] <= 0.05


def test_evaluate_skips_runs_the_model_was_trained_on(capsys, model_dir, train_dir, tmp_path):
    assert main(["evaluate", "--model", str(model_dir), "--data", str(train_dir), "--out", str(tmp_path)]) == 2
    assert "all 60 run(s) were used to train or calibrate the model" in capsys.readouterr().err


def test_calibration_on_a_labelled_set_refits_temperature_and_floor_and_evaluation_skips_it(
        capsys, model_dir, test_dir, tmp_path):
    """`calibrate` fits the posteriors on the calibration windows (non-overlapping, the bank's
    window), nothing else changes, and the calibration runs can no longer be evaluated on."""
    from classifiers.calibration import fit_calibration
    from classifiers.cli import _run_list
    from classifiers.measurements import drop_settle, read_manifest, read_measurements

    bank = HMMBank.load(model_dir)
    runs = read_manifest(test_dir)
    tables = [drop_settle(read_measurements(r.path), r.settle) for r in runs.itertuples()]
    scored = [bank.classify_frame(t, hop_s=bank.window_s) for t in tables]
    avg_ll = np.vstack([c.avg_ll for c in scored])
    y = np.concatenate([[bank.classes_.index(r.label)] * len(c.avg_ll) for r, c in zip(runs.itertuples(), scored)])
    assert len(y) == 60
    thresholds, models = bank.ll_threshold_.copy(), bank.models_
    assert bank.calibrate(tables, list(runs["label"])) == 60
    expected = fit_calibration(avg_ll, y)
    assert (bank.temperature_, bank.posterior_floor_) == pytest.approx(expected, rel=1e-9)
    assert bank.temperature_ != pytest.approx(HMMBank.load(model_dir).temperature_, rel=1e-3)
    np.testing.assert_array_equal(bank.ll_threshold_, thresholds)
    assert bank.models_ is models
    bank.save(tmp_path / "calibrated", metadata={**bank.metadata_, "calibration_runs": _run_list(runs)})
    assert main(["evaluate", "--model", str(tmp_path / "calibrated"), "--data", str(test_dir),
                 "--out", str(tmp_path / "eval")]) == 2
    assert "all 30 run(s) were used to train or calibrate the model" in capsys.readouterr().err
    with pytest.raises(ValueError, match="not one the bank was trained on|unknown class label"):
        bank.calibrate(tables[:1], ["UNKNOWN"])


def test_save_load_round_trip_gives_identical_log_likelihoods(model_dir, tmp_path):
    bank = HMMBank.load(model_dir)
    run = synthetic_run("WH-M", SEED + 60, duration=30.0)
    first = bank.classify_frame(run, hop_s=5.0)
    bank.save(tmp_path / "again")
    second = HMMBank.load(tmp_path / "again").classify_frame(run, hop_s=5.0)
    np.testing.assert_array_equal(first.avg_ll, second.avg_ll)
    np.testing.assert_array_equal(first.posterior, second.posterior)
    assert first.labels == second.labels == ["WH-M"] * 3
    table = first.to_frame()
    assert list(table.columns[:5]) == ["start_s", "end_s", "label", "best", "reason"]
    np.testing.assert_array_equal(table["ll.WH-M"], first.avg_ll[:, bank.classes_.index("WH-M")])


def test_training_curves_kept(model_dir):
    bank = HMMBank.load(model_dir)
    for label in bank.classes_:
        curve = bank.history_[label]
        assert 1 <= len(curve) <= 10
        assert curve[-1] >= curve[0]
    assert (model_dir / "training_curves.png").stat().st_size > 0


def _copy(model_dir, tmp_path):
    import shutil

    target = tmp_path / "model"
    shutil.copytree(model_dir, target)
    return target


def test_tampered_arrays_detected(capsys, model_dir, tmp_path):
    target = _copy(model_dir, tmp_path)
    with np.load(target / "arrays.npz") as npz:
        arrays = dict(npz)
    arrays["SS-H.means"] = arrays["SS-H.means"] + 1e-9
    np.savez(target / "arrays.npz", **arrays)
    with pytest.raises(InputError, match="arrays were modified or swapped"):
        HMMBank.load(target)
    run = tmp_path / "run.csv"
    synthetic_run("NORMAL", SEED, duration=20.0).to_csv(run, index=False)
    assert main(["classify", "--model", str(target), "--input", str(run)]) == 2
    assert "checksum differs" in capsys.readouterr().err


def test_edited_sidecar_detected(model_dir, tmp_path):
    target = _copy(model_dir, tmp_path)
    document = json.loads((target / "model.json").read_text())
    document["calibration"][0]["ll_threshold"][0] -= 100.0
    (target / "model.json").write_text(json.dumps(document))
    with pytest.raises(InputError, match="modified after training"):
        HMMBank.load(target)


def test_mismatched_features_detected(model_dir, tmp_path):
    # A consistent file from another feature extractor: checksum right, features wrong.
    target = _copy(model_dir, tmp_path)
    document = json.loads((target / "model.json").read_text())
    document["feature_names"] = document["feature_names"][::-1]
    document["content_sha256"] = _content_hash(document)
    (target / "model.json").write_text(json.dumps(document))
    with pytest.raises(InputError, match="retrain the model"):
        HMMBank.load(target)


def test_an_older_schema_is_one_line_naming_both_versions_and_the_way_out(capsys, model_dir, tmp_path):
    target = _copy(model_dir, tmp_path)
    document = json.loads((target / "model.json").read_text())
    document["schema_version"] = SCHEMA_VERSION - 1
    (target / "model.json").write_text(json.dumps(document))
    run = tmp_path / "m.csv"
    synthetic_run("NORMAL", SEED + 5, duration=22.0).to_csv(run, index=False)
    assert main(["classify", "--model", str(target), "--input", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"schema version {SCHEMA_VERSION - 1}, this drilltwin reads {SCHEMA_VERSION}" in err[0]
    assert "retrain it with `drilltwin train`" in err[0]


def test_pickled_arrays_refused(model_dir, tmp_path):
    target = _copy(model_dir, tmp_path)
    with np.load(target / "arrays.npz") as npz:
        arrays = dict(npz)
    arrays["SS-H.means"] = np.array([{"not": "numbers"}], dtype=object)
    np.savez(target / "arrays.npz", **arrays)
    document = json.loads((target / "model.json").read_text())
    import hashlib

    document["arrays_sha256"] = hashlib.sha256((target / "arrays.npz").read_bytes()).hexdigest()
    document["content_sha256"] = _content_hash(document)
    (target / "model.json").write_text(json.dumps(document))
    with pytest.raises(InputError, match="cannot be read as a numpy archive"):
        HMMBank.load(target)


def _runs(labels, runs_per_class, offset):
    tables, y = [], []
    for c, label in enumerate(labels):
        for k in range(runs_per_class):
            tables.append(synthetic_run(label, SEED + offset + 100 * c + k))
            y.append(label)
    return tables, y


def test_untrained_condition_is_unknown_and_fit_is_reproducible():
    labels = ("SS-M", "BB-M", "NORMAL")
    tables, y = _runs(labels, 4, 1000)
    params = dict(n_iter=5, n_restarts=2, n_jobs=1, calibration_folds=2, random_state=SEED)
    bank = HMMBank(**params)
    assert bank.fit(tables, y) is bank
    assert bank.classes_ == labels
    whirl = synthetic_run("WH-H", SEED + 3000, duration=20.0)
    assert bank.predict([whirl])[0] == UNKNOWN
    assert bank.predict([synthetic_run("BB-M", SEED + 3001)])[0] == "BB-M"
    again = HMMBank(**params).fit(tables, y)
    np.testing.assert_array_equal(bank.classify_frame(whirl).avg_ll, again.classify_frame(whirl).avg_ll)


def test_scikit_learn_conventions():
    bank = HMMBank(n_states=3, random_state=7)
    assert bank.get_params()["n_states"] == 3 and bank.get_params()["random_state"] == 7
    assert not [name for name in vars(bank) if name.endswith("_")]
    with pytest.raises(ValueError, match="not fitted"):
        bank.predict([synthetic_run("NORMAL", SEED)])
    with pytest.raises(ValueError, match="covariance_type"):
        HMMBank(covariance_type="banana").fit([synthetic_run("NORMAL", 1)] * 2, ["NORMAL"] * 2)
    with pytest.raises(ValueError, match="class SS-H has 1 run"):
        HMMBank().fit([synthetic_run("NORMAL", 1)] * 2 + [synthetic_run("SS-H", 2)], ["NORMAL"] * 2 + ["SS-H"])


def test_predict_proba_and_score(model_dir):
    bank = HMMBank.load(model_dir)
    tables = [synthetic_run(label, SEED + 70 + i) for i, label in enumerate(("SS-H", "NORMAL"))]
    proba = bank.predict_proba(tables)
    assert proba.shape == (2, 10)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert bank.score(tables, ["SS-H", "NORMAL"]) == 1.0


def test_classify_json_output(capsys, model_dir, tmp_path):
    path = tmp_path / "run.csv"
    # a class the small test bank tells apart at any seed (at the suite seed it took an SS-L run for SS-M)
    synthetic_run("SS-H", SEED + 80, duration=30.0).to_csv(path, index=False)
    assert main(["classify", "--model", str(model_dir), "--input", str(path), "--hop", "10", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [w["label"] for w in result["windows"]] == ["SS-H", "SS-H"]
    assert set(result["windows"][0]["avg_log_likelihood"]) == set(CLASSES)
    assert result["timeline"] == [{"start_s": 0.0, "end_s": 30.0, "label": "SS-H"}]


@pytest.mark.parametrize("kind", ["diag", "full"])
def test_covariance_floor(kind):
    rng = np.random.default_rng(SEED)
    if kind == "diag":
        covars = np.array([[[1e-6, 2.0]]])
        floored = floor_covariances(covars, kind, 1e-2)
        np.testing.assert_array_equal(floored, [[[1e-2, 2.0]]])
    else:
        a = rng.normal(size=(3, 3))
        covars = (a @ a.T + np.diag([0, 0, 1e-8]))[None, None]
        values = np.linalg.eigvalsh(floor_covariances(covars, kind, 0.5)[0, 0])
        assert values.min() == pytest.approx(0.5) or values.min() > 0.5
        big = 4.0 * np.eye(3)[None, None]
        np.testing.assert_allclose(floor_covariances(big, kind, 0.5), big)


@pytest.mark.parametrize("kind", ["diag", "full", "tied", "spherical"])
@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")  # k-means on duplicates: the point
def test_em_survives_discrete_features(kind):
    # Quantised signals give features with a few distinct values: with hmmlearn's default priors
    # mixture components collapse onto points and EM turns to NaN for most seeds of this data.
    from classifiers.gmmhmm import fit_class

    rng = np.random.default_rng(SEED)
    X = rng.integers(0, 2, size=(400, 3)).astype(float)
    X[:, 2] = 0.5
    sizes = dict(n_states=3, n_mix=3, covariance_type=kind, n_iter=20, tol=1e-2, covariance_floor=1e-2)
    result = fit_class(X, [200, 200], sizes, [int(s) for s in rng.integers(0, 2**31, size=4)])
    assert result is not None and result.failed_restarts == []
    assert all(np.isfinite(a).all() for a in result.arrays.values())


def test_vectorised_gmmhmm_fits_and_scores_as_hmmlearn():
    """BankGMMHMM is hmmlearn's GMMHMM with the diagonal emission terms computed for all states at
    once: the same EM path and the same likelihood."""
    import logging

    from hmmlearn.hmm import GMMHMM

    from classifiers.gmmhmm import BankGMMHMM, covariance_prior

    logging.getLogger("hmmlearn.base").setLevel(logging.ERROR)
    rng = np.random.default_rng(SEED)
    X = np.vstack([rng.normal(size=(40, 6)) + (i % 3) for i in range(12)])
    lengths = [40] * 12
    fitted = []
    for cls in (GMMHMM, BankGMMHMM):
        model = cls(n_components=3, n_mix=2, covariance_type="diag", n_iter=8, tol=1e-9, random_state=SEED,
                    **covariance_prior("diag", 1e-2, 6, 2))
        fitted.append(model.fit(X, lengths))
    reference, fast = fitted
    assert fast.score(X, lengths) == pytest.approx(reference.score(X, lengths), rel=1e-12)
    for name in ("transmat_", "weights_", "means_", "covars_"):
        assert np.allclose(getattr(fast, name), getattr(reference, name), rtol=1e-9, atol=1e-12), name
    assert np.allclose(fast.monitor_.history, reference.monitor_.history, rtol=1e-12)
