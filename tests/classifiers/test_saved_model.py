"""A model directory written by an earlier drilltwin loads and classifies as it did when it was saved.

``data/saved_bank`` is a small bank trained and saved by drilltwin 96e4b0c, with ``expected.json``: that
code's ``classify_frame`` of one synthetic run.  A model directory holds JSON and an npz read without pickle,
no class or module paths, so moving the bank's classes between modules must leave both unchanged.  After a
schema change (old models are then refused on purpose) rewrite the files with this version:
``PYTHONPATH=. python tests/classifiers/test_saved_model.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from vibration_synthetic import SEED, synthetic_run

from classifiers.hmm_bank import HMMBank

SAVED = Path(__file__).parent / "data" / "saved_bank"
EXPECTED = SAVED / "expected.json"
CLASSES = ("SS-H", "SS-M")  # in classifiers.labels.CLASSES order, as the bank keeps them


def _probe():
    """The run classified: unseen by the bank, two windows long."""
    return synthetic_run("SS-M", SEED + 7001, duration=40.0)


def test_a_model_saved_by_an_earlier_version_loads_and_classifies_as_it_did():
    expected = json.loads(EXPECTED.read_text())
    bank = HMMBank.load(SAVED / "model")
    assert bank.classes_ == CLASSES
    result = bank.classify_frame(_probe())
    assert result.labels == expected["labels"]
    np.testing.assert_allclose(result.avg_ll, expected["avg_ll"], rtol=1e-12)
    np.testing.assert_allclose(result.posterior, expected["posterior"], rtol=1e-12, atol=1e-300)


def _write() -> None:
    runs = [synthetic_run(label, SEED + 7000 + 10 * c + k) for c, label in enumerate(CLASSES) for k in range(2)]
    labels = [label for label in CLASSES for _ in range(2)]
    bank = HMMBank(n_states=2, n_mix=1, n_iter=5, n_restarts=1, calibration_folds=2, daq_copies=0, n_jobs=1,
                   random_state=SEED).fit(runs, labels)
    bank.save(SAVED / "model")
    result = bank.classify_frame(_probe())
    EXPECTED.write_text(json.dumps({"labels": result.labels, "avg_ll": result.avg_ll.tolist(),
                                    "posterior": result.posterior.tolist()}, indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(_write())
