"""Saving and loading an HMM bank without pickle.

A model is a directory with two files:

``model.json``
    Schema version, library versions, the bank's parameters, class list, feature names and
    channels, HMM sizes, scaler, the DAQ envelope the bank was trained across (with its noise
    floors and the noise limits of ``classify``), the posterior temperature and floor and the
    likelihood thresholds of every channel subset, sensor limits, free-form
    metadata (the training runs), the SHA-256 of ``arrays.npz`` and the SHA-256 of its own content.
``arrays.npz``
    Every array: per class ``CLASS.startprob``, ``.transmat``, ``.weights``, ``.means``,
    ``.covars`` (hmmlearn's native shapes) and ``.history`` (the EM training curve), and
    ``baseline.coef`` / ``baseline.intercept``.  Loaded with ``allow_pickle=False``.

The two hashes catch a file edited or swapped after training (an integrity check against accidents,
not a signature); the feature names and channels catch a model made by a different feature
extractor.  Every problem raises :class:`fmus.errors.InputError` naming the file.
"""

from __future__ import annotations

import hashlib
import json
import logging
import platform
import zipfile
from datetime import datetime, timezone
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from fmus.errors import InputError
from fmus.files import file_sha256

from classifiers.bank_state import CHANNEL_SUBSETS, HMM_ARRAYS, FittedBank, SubsetCalibration
from classifiers.envelope import DAQEnvelope
from classifiers.features import FEATURE_NAMES
from classifiers.labels import CLASSES
from classifiers.measurements import CHANNELS
from classifiers.sanity import SensorLimits

log = logging.getLogger(__name__)

#: 2: sanity spike/clip statistics redefined and lateral_acceleration.mean dropped (version-1 limits do not apply).
#: 3: rail-code share of the clipping check (``max_rail`` in the sensor limits), posterior floor,
#: spike statistic on a sample's isolation (version-2 spike limits do not apply).
#: 4: band-limited features above the envelope's noise floor; the DAQ envelope, its noise limits
#: and one calibration per channel subset (a channel marginalised out).
SCHEMA_VERSION = 4
KIND = "drilltwin.classifiers.HMMBank"
JSON_NAME = "model.json"
ARRAYS_NAME = "arrays.npz"


def library_versions() -> dict[str, str]:
    """Versions of Python and the libraries whose numerics a model depends on."""
    versions = {"python": platform.python_version()}
    for name in ("drilltwin", "numpy", "scipy", "hmmlearn", "scikit-learn"):
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def _content_hash(document: dict) -> str:
    body = {k: v for k, v in document.items() if k != "content_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def save_bank(path: Path, params: dict, state: FittedBank) -> None:
    """Write a fitted bank to directory ``path`` (created if needed, files replaced).

    Parameters
    ----------
    path : Path
        Model directory.
    params : dict
        The bank's constructor parameters (``HMMBank.get_params()``, JSON-serialisable).
    state : FittedBank
        Its fitted state, written whole.
    """
    path.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for label in state.classes:
        for name in HMM_ARRAYS:
            arrays[f"{label}.{name}"] = np.asarray(state.hmm_arrays[label][name], dtype=float)
        arrays[f"{label}.history"] = np.asarray(state.history[label], dtype=float)
    arrays["baseline.coef"] = state.baseline_coef
    arrays["baseline.intercept"] = state.baseline_intercept
    arrays_path = path / ARRAYS_NAME
    tmp = path / (ARRAYS_NAME + ".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(arrays_path)
    limits = state.sensor_limits
    n_states, n_mix, n_features = state.hmm_arrays[state.classes[0]]["means"].shape
    document = {
        "kind": KIND,
        "schema_version": SCHEMA_VERSION,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": library_versions(),
        "params": dict(params),
        "classes": list(state.classes),
        "channels": list(CHANNELS),
        "feature_names": list(state.feature_names),
        "hmm_sizes": {"n_states": n_states, "n_mix": n_mix, "covariance_type": params["covariance_type"],
                      "n_features": n_features},
        "scaler": {"mean": state.scaler_mean.tolist(), "scale": state.scaler_scale.tolist()},
        "daq_envelope": state.envelope.to_dict(),
        "noise_floor_variance": state.floor.variance.tolist(),
        "noise_limit": state.noise_limit.tolist(),
        "calibration": [{"absent": list(absent), "temperature": c.temperature, "posterior_floor": c.posterior_floor,
                         "ll_threshold": c.ll_threshold.tolist()} for absent, c in state.calibration.items()],
        "sensor_limits": {"min_std": list(limits.min_std), "max_spike": list(limits.max_spike),
                          "max_clip": list(limits.max_clip), "max_rail": list(limits.max_rail)},
        "heldout": {"accuracy": state.heldout_accuracy, "windows": state.heldout_windows},
        "converged": dict(state.converged),
        "fit_frames": dict(state.fit_frames),
        "metadata": state.metadata,
        "arrays_file": ARRAYS_NAME,
        "arrays_sha256": file_sha256(arrays_path),
    }
    document["content_sha256"] = _content_hash(document)
    tmp_json = path / (JSON_NAME + ".tmp")
    tmp_json.write_text(json.dumps(document, indent=2) + "\n")
    tmp_json.replace(path / JSON_NAME)


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise InputError(message)


def load_bank(path: Path) -> tuple[dict, FittedBank]:
    """Read a bank written by :func:`save_bank`: its constructor parameters and its fitted state.

    Raises
    ------
    InputError
        Missing files, invalid JSON, another schema version, a hash mismatch (edited or swapped
        file), features or channels this version does not compute, arrays of the wrong shape.
    """
    json_path = path / JSON_NAME
    _require(path.is_dir(), f"{path}: " + ("is a file, not a model directory (a folder from `drilltwin train`)"
                                           if path.exists() else "model directory not found"))
    _require(json_path.is_file(), f"{path}: no {JSON_NAME}; not a drilltwin model directory")
    try:
        document = json.loads(json_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{json_path}: not valid JSON ({exc})") from exc
    _require(isinstance(document, dict) and document.get("kind") == KIND, f"{json_path}: not a drilltwin HMM bank")
    version = document.get("schema_version")
    _require(version == SCHEMA_VERSION, f"{json_path}: schema version {version!r}, this drilltwin reads {SCHEMA_VERSION}")
    _require(document.get("content_sha256") == _content_hash(document),
             f"{json_path}: content does not match its checksum; the file was modified after training")
    arrays_path = path / str(document.get("arrays_file"))
    _require(arrays_path.is_file(), f"{arrays_path}: array file missing")
    _require(file_sha256(arrays_path) == document.get("arrays_sha256"),
             f"{arrays_path}: checksum differs from {JSON_NAME}; the arrays were modified or swapped")
    _require(document["channels"] == list(CHANNELS),
             f"{json_path}: model channels {document['channels']} differ from this drilltwin's {list(CHANNELS)}")
    _require(document["feature_names"] == list(FEATURE_NAMES),
             f"{json_path}: model was trained on features {document['feature_names']}, "
             f"this drilltwin computes {list(FEATURE_NAMES)}; retrain the model")
    classes = tuple(document["classes"])
    _require(len(classes) >= 2 and all(c in CLASSES for c in classes), f"{json_path}: invalid class list {classes}")
    for name, installed in library_versions().items():
        saved = document["versions"].get(name)
        if name == "hmmlearn" and saved != installed:
            log.warning("%s: trained with hmmlearn %s, running %s", json_path, saved, installed)

    try:
        with np.load(arrays_path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        raise InputError(f"{arrays_path}: cannot be read as a numpy archive ({exc})") from exc
    n_features, n_classes = len(FEATURE_NAMES), len(classes)
    try:
        params = dict(document["params"])
        sizes = document["hmm_sizes"]
        _require(sizes["n_features"] == n_features and sizes["covariance_type"] == params.get("covariance_type"),
                 f"{json_path}: HMM sizes {sizes} do not match the parameters")
        hmm_arrays = {}
        for label in classes:
            parts = {name: arrays[f"{label}.{name}"] for name in HMM_ARRAYS}
            _require(parts["means"].shape == (sizes["n_states"], sizes["n_mix"], n_features),
                     f"{arrays_path}: {label}.means has shape {parts['means'].shape}, expected "
                     f"{(sizes['n_states'], sizes['n_mix'], n_features)}")
            _require(all(np.isfinite(a).all() for a in parts.values()), f"{arrays_path}: {label} holds non-finite values")
            hmm_arrays[label] = parts
        limits = document["sensor_limits"]
        state = FittedBank(
            classes=classes,
            feature_names=FEATURE_NAMES,
            hmm_arrays=hmm_arrays,
            history={label: arrays[f"{label}.history"] for label in classes},
            converged={label: bool(document["converged"][label]) for label in classes},
            fit_frames={label: int(document["fit_frames"][label]) for label in classes},
            scaler_mean=np.array(document["scaler"]["mean"], dtype=float),
            scaler_scale=np.array(document["scaler"]["scale"], dtype=float),
            envelope=DAQEnvelope.from_dict(document["daq_envelope"], str(json_path)),
            noise_limit=np.array(document["noise_limit"], dtype=float),
            calibration={tuple(c["absent"]): SubsetCalibration(float(c["temperature"]), float(c["posterior_floor"]),
                                                               np.array(c["ll_threshold"], dtype=float))
                         for c in document["calibration"]},
            sensor_limits=SensorLimits(tuple(limits["min_std"]), tuple(limits["max_spike"]), tuple(limits["max_clip"]),
                                       tuple(limits["max_rail"])),
            heldout_accuracy=float(document["heldout"]["accuracy"]),
            heldout_windows=int(document["heldout"]["windows"]),
            baseline_coef=arrays["baseline.coef"],
            baseline_intercept=arrays["baseline.intercept"],
            metadata=document["metadata"],
        )
        _require(np.allclose(state.floor.variance, document["noise_floor_variance"], rtol=1e-9),
                 f"{json_path}: the model's noise floor differs from what this drilltwin derives from its envelope; "
                 "retrain the model")
        _require(set(state.calibration) == set(CHANNEL_SUBSETS), f"{json_path}: calibration of channel subsets "
                 f"{sorted(state.calibration)}, expected {list(CHANNEL_SUBSETS)}")
    except KeyError as exc:
        raise InputError(f"{path}: model lacks entry {exc}") from exc
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{path}: inconsistent model ({exc})") from exc
    _require(state.scaler_mean.shape == (n_features,) and state.scaler_scale.shape == (n_features,)
             and all(c.ll_threshold.shape == (n_classes,) for c in state.calibration.values())
             and state.floor.variance.shape == (len(CHANNELS),) and state.noise_limit.shape == (n_classes, len(CHANNELS))
             and state.baseline_coef.shape == (n_classes, 2 * n_features)
             and state.baseline_intercept.shape == (n_classes,),
             f"{path}: scaler, thresholds or baseline do not match {n_classes} classes and {n_features} features")
    return params, state
