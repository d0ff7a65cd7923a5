"""The HMM bank: one Gaussian-mixture HMM per vibration condition (paper Section VI).

Each class model is a :class:`hmmlearn.hmm.GMMHMM` (:mod:`classifiers.gmmhmm`) trained by EM on the
frame-feature sequences (:mod:`classifiers.features`) of that class's training runs.  A window is
given to the class whose model scores the highest average log-likelihood per frame (the paper's
rule, Table 2); on top of the paper, the bank gives calibrated posteriors and answers ``UNKNOWN``
for a window that is out of distribution.

Training, in order:

1. The runs are dealt, by run and stratified by class, into ``calibration_folds`` folds; windows of
   one run never land on both sides of a split.
2. One global scaler (per-feature mean and standard deviation over the fitting frames).  Windows
   are never normalised on their own: severity is amplitude.
3. Per class, ``n_restarts`` EM runs from different seeds, in parallel processes with BLAS
   threads capped at one; the best (highest training log-likelihood after the covariance floor) is
   kept with its training curve.  hmmlearn applies ``min_covar`` only at initialisation, so the
   covariances are floored at ``covariance_floor`` (in scaled units) after fitting.
4. Cross-fitting: steps 2-3 once per fold without that fold, scoring the fold's windows, so every
   run has out-of-fold scores; from them the temperature of the posteriors and each class's
   log-likelihood threshold (:mod:`classifiers.calibration`).  Then steps 2-3 on every run give
   the bank itself (its thresholds are slightly conservative: it saw more data than the fold models).
5. Sensor-sanity limits from every training window (:mod:`classifiers.sanity`) and the
   logistic-regression baseline on the same windows (:mod:`classifiers.baseline`).

Before step 1, every run gets ``daq_copies`` copies recorded through acquisition chains drawn
across the declared DAQ envelope (:mod:`classifiers.envelope`), each in its source run's fold; the
features (:mod:`classifiers.features`) put their noise floors at the envelope's upper end.

A measurement may lack a channel, or hold one stuck or dropped: such a window is classified on the
other channels by marginalisation (each state's Gaussian emissions lose the channel's dimensions,
:func:`classifiers.gmmhmm.marginal_arrays`), with the temperature, floor and thresholds cross-fitted
for that channel subset in step 4, so its posteriors carry the confidence of a model without the
channel.  A measurement whose estimated noise or sample rate lies outside the envelope is
``UNKNOWN``, the channel and the figure named.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
from hmmlearn.hmm import GMMHMM
from sklearn.exceptions import NotFittedError
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from fmus.errors import InputError

from classifiers import DEFAULT_WINDOW_S, calibration
from classifiers.bank_state import CHANNEL_SUBSETS, FittedBank, SubsetCalibration
from classifiers.baseline import baseline_proba, fit_baseline, window_summary
from classifiers.classification import Classification, Windows
from classifiers.envelope import DAQEnvelope, load_envelope
from classifiers.features import (FEATURE_NAMES, FrameSettings, NoiseFloor, frame_features, noise_rms,
                                  window_starts)
from classifiers.gmmhmm import average_log_likelihood, build_gmmhmm, fit_class, kept_features, marginal_arrays
from classifiers.labels import CLASSES, UNKNOWN, check_label
from classifiers.measurements import CHANNELS, UNITS, check_measurements, sample_rate
from classifiers.model_files import load_bank, save_bank
from classifiers.sanity import SensorLimits, window_statistics
from classifiers.timeline import condition_timeline

class TooShort(InputError):
    """A measurement shorter than one window: a complete file is refused, a growing one waited for."""


class RunsTooShort(ValueError):
    """Training runs shorter than the bank's window; ``available_s`` is what the shortest holds."""

    def __init__(self, run: str, available_s: float, window_s: float):
        super().__init__(f"{run}: {available_s:.4g} s of data, shorter than one {window_s:g} s window")
        self.available_s = available_s
        self.window_s = window_s


log = logging.getLogger(__name__)

COVARIANCE_TYPES = ("spherical", "diag", "full", "tied")

#: A measurement's noise estimate above this many times the largest any training chain gave (and
#: the envelope's own upper end) is outside the envelope.
NOISE_MARGIN = 1.5
#: Quantile over frames of the noise estimate held against the envelope: the recording's quietest
#: tenth, which the drillstring's own intermittent upper band (backward whirl's lateral impacts)
#: lifts far less than the median does, so noise a few times the envelope's is not taken for it.
QUIET_QUANTILE = 0.1
#: Relative tolerance of the envelope's sample-rate bounds.
RATE_TOLERANCE = 0.01


def _cap_blas_threads() -> None:
    # Worker initialiser: one BLAS thread per process, the processes give the parallelism.
    threadpool_limits(1)


@dataclass(frozen=True)
class _Prepared:
    noise: np.ndarray  # white-noise rms per channel
    quiet: np.ndarray  # the same in the recording's quietest frames (QUIET_QUANTILE)
    frames: np.ndarray  # frame features, shape (n_frames, n_features)
    sanity: np.ndarray  # sanity statistics of every window, shape (n_windows, n_channels, 4)


def _prepare_run(table: pd.DataFrame, name: str, copy_rngs: list, envelope: DAQEnvelope, floor: NoiseFloor,
                 frame_s: float, window_frames: int, hop_frames: int) -> list[_Prepared]:
    """A training run and its copies recorded through chains drawn across ``envelope``, prepared."""
    settings = FrameSettings(frame_s)
    out = []
    for rng in [None] + list(copy_rngs):
        recorded = table if rng is None else check_measurements(envelope.record(table, rng), name)
        noise = noise_rms(recorded)
        frames = frame_features(recorded, settings, floor, noise)
        n = settings.samples_per_frame(sample_rate(recorded))
        slices = [slice(s * n, (s + window_frames) * n) for s in window_starts(len(frames), window_frames, hop_frames)]
        out.append(_Prepared(noise, noise_rms(recorded, QUIET_QUANTILE), frames, window_statistics(recorded, slices)))
    return out


class _Fitted:
    """A fitted attribute, scikit-learn's trailing underscore: the field of the bank's fitted state
    without it (``classes_`` is ``fitted_.classes``); before fitting, :class:`NotFittedError`."""

    def __set_name__(self, owner, name: str):
        self.field = name[:-1]

    def __get__(self, bank, owner=None):
        if bank is None:
            return self
        return getattr(bank._state(), self.field)


class HMMBank:
    """Bank of per-class Gaussian-mixture HMMs over frame features (scikit-learn conventions).

    Parameters
    ----------
    n_states : int
        Hidden states per class model.
    n_mix : int
        Gaussian mixture components per state.
    covariance_type : {'diag', 'full', 'spherical', 'tied'}
    n_iter : int
        Maximum EM iterations per restart.
    tol : float
        EM stops when the total log-likelihood gains less than this (nats).
    n_restarts : int
        EM runs per class from different seeds; the best is kept.
    covariance_floor : float
        Smallest variance after fitting, in units of the global feature variance.  1e-2 (a tenth
        of a global standard deviation) leaves room for the shift between simulation and rig.
    frame_s : float
        Frame length (s), see :class:`classifiers.features.FrameSettings`.
    window_s : float
        Classification window (s); calibration and thresholds are made for this length.
    calibration_folds : int
        Folds of the cross-fitting that gives every training run out-of-fold scores for the
        temperature and thresholds (fewer if a class has fewer runs).
    unknown_sigma : float
        Width of the accepted log-likelihood band below each class's out-of-fold mean, in
        out-of-fold standard deviations (default 5).
    mean_dwell_s : float
        Expected time in one condition for the smoothed timeline (s).
    daq_copies : int
        Extra copies of every training run, each recorded through an acquisition chain drawn at
        random across ``envelope`` (:meth:`classifiers.envelope.DAQEnvelope.record`), so that the
        bank learns the classes over every chain the envelope allows (default 2).  0: train on the
        runs as given.
    envelope : DAQEnvelope, optional
        The declared acquisition envelope (default: :data:`classifiers.envelope.DEFAULT_ENVELOPE`):
        where the copies' chains are drawn, the features' noise floors, and what ``classify``
        checks a measurement against.  Not part of :meth:`get_params` (saved on its own).
    n_jobs : int
        Processes fitting class models in parallel (1: in this process).
    random_state : int
        The one seed every random choice of training derives from.

    Attributes
    ----------
    fitted_ : FittedBank
        Everything :meth:`fit` (or :meth:`load`) gives, saved whole
        (:class:`classifiers.bank_state.FittedBank`).  Each of its fields reads as a fitted
        attribute with a trailing underscore (``classes_``, ``history_``, ``calibration_``...).
    models_ : list of GMMHMM
        The class models, scoring-ready, in ``classes_`` order.
    """

    def __init__(self, n_states: int = 4, n_mix: int = 2, covariance_type: str = "diag", n_iter: int = 50,
                 tol: float = 1e-2, n_restarts: int = 3, covariance_floor: float = 1e-2, frame_s: float = 0.25,
                 window_s: float = DEFAULT_WINDOW_S, calibration_folds: int = 4, unknown_sigma: float = 5.0,
                 mean_dwell_s: float = 30.0, daq_copies: int = 2, n_jobs: int = 2, random_state: int = 0,
                 envelope: DAQEnvelope | None = None):
        self.n_states = n_states
        self.n_mix = n_mix
        self.covariance_type = covariance_type
        self.n_iter = n_iter
        self.tol = tol
        self.n_restarts = n_restarts
        self.covariance_floor = covariance_floor
        self.frame_s = frame_s
        self.window_s = window_s
        self.calibration_folds = calibration_folds
        self.unknown_sigma = unknown_sigma
        self.mean_dwell_s = mean_dwell_s
        self.daq_copies = daq_copies
        self.n_jobs = n_jobs
        self.random_state = random_state
        self.envelope = envelope

    classes_ = _Fitted()
    feature_names_ = _Fitted()
    history_ = _Fitted()
    converged_ = _Fitted()
    fit_frames_ = _Fitted()
    scaler_mean_ = _Fitted()
    scaler_scale_ = _Fitted()
    envelope_ = _Fitted()
    floor_ = _Fitted()
    noise_limit_ = _Fitted()
    calibration_ = _Fitted()
    sensor_limits_ = _Fitted()
    heldout_accuracy_ = _Fitted()
    heldout_windows_ = _Fitted()
    baseline_coef_ = _Fitted()
    baseline_intercept_ = _Fitted()
    metadata_ = _Fitted()

    PARAMS = ("n_states", "n_mix", "covariance_type", "n_iter", "tol", "n_restarts", "covariance_floor",
              "frame_s", "window_s", "calibration_folds", "unknown_sigma", "mean_dwell_s", "daq_copies", "n_jobs",
              "random_state")

    def get_params(self) -> dict:
        """Constructor parameters, as scikit-learn's ``get_params``."""
        return {name: getattr(self, name) for name in self.PARAMS}

    def _check_params(self) -> None:
        for name in ("n_states", "n_mix", "n_iter", "n_restarts", "n_jobs"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not isinstance(self.daq_copies, (int, np.integer)) or self.daq_copies < 0:
            raise ValueError(f"daq_copies must be a non-negative integer, got {self.daq_copies!r}")
        if self.covariance_type not in COVARIANCE_TYPES:
            raise ValueError(f"covariance_type must be one of {COVARIANCE_TYPES}, got {self.covariance_type!r}")
        for name in ("tol", "covariance_floor", "frame_s", "window_s", "unknown_sigma", "mean_dwell_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not isinstance(self.calibration_folds, (int, np.integer)) or self.calibration_folds < 2:
            raise ValueError(f"calibration_folds must be an integer of at least 2, got {self.calibration_folds!r}")
        if self.window_s < 2 * self.frame_s:
            raise ValueError(f"window_s ({self.window_s}) must hold at least two frames of {self.frame_s} s")
        if self.envelope is not None and not isinstance(self.envelope, DAQEnvelope):
            raise ValueError(f"envelope must be a DAQEnvelope, got {type(self.envelope).__name__}")

    # ------------------------------------------------------------------ training
    def fit(self, runs: Sequence[pd.DataFrame], y: Sequence[str], run_names: Sequence[str] | None = None,
            progress: bool = False) -> "HMMBank":
        """Train the bank on whole runs.

        Parameters
        ----------
        runs : sequence of pandas.DataFrame, each shape (n_samples, 5)
            Measurement tables (:data:`fmus.signals.MEASUREMENT_COLUMNS`), each at least one
            window long.
        y : sequence of str, length n_runs
            Class of each run (decided from downhole truth), among :data:`CLASSES`; at least two
            classes with at least two runs each.
        run_names : sequence of str, optional
            Names used in error messages (default ``run 0``, ``run 1``...).
        progress : bool
            Show progress bars.

        Returns
        -------
        HMMBank
            ``self``, fitted.
        """
        self._check_params()
        if len(runs) != len(y):
            raise ValueError(f"{len(runs)} runs but {len(y)} labels")
        names = list(run_names) if run_names is not None else [f"run {i}" for i in range(len(runs))]
        labels = [check_label(str(label), names[i]) for i, label in enumerate(y)]
        classes = tuple(c for c in CLASSES if c in set(labels))
        if len(classes) < 2:
            raise ValueError(f"training needs at least two classes, got {classes}")
        settings = FrameSettings(self.frame_s)
        window_frames = settings.frames(self.window_s)
        split_seq, class_seq, baseline_seq, daq_seq = np.random.SeedSequence(self.random_state).spawn(4)
        envelope = self.envelope if self.envelope is not None else load_envelope()
        floor = NoiseFloor.of(envelope.max_white_noise(), envelope.min_rate_hz)
        tables = [check_measurements(df, names[i]) for i, df in enumerate(runs)]
        hop = max(1, window_frames // 4)
        # Each run and its recorded copies (which stay in its group: a run and its copies share a
        # fold), prepared in parallel: noise estimates, frame features and sanity statistics.
        prepared = self._map(_prepare_run, [
            (table, names[i], [np.random.default_rng(seq) for seq in copy_seq.spawn(self.daq_copies)], envelope,
             floor, self.frame_s, window_frames, hop)
            for i, (table, copy_seq) in enumerate(zip(tables, daq_seq.spawn(len(runs))))], progress, "features")
        del tables
        groups = [i for i, copies in enumerate(prepared) for _ in copies]
        labels = [labels[i] for i in groups]
        names = [names[i] if k == 0 else f"{names[i]} (DAQ copy {k})" for i, copies in enumerate(prepared)
                 for k in range(len(copies))]
        quiet = np.array([p.quiet for copies in prepared for p in copies])
        table_class = np.array([classes.index(label) for label in labels])
        frames = [p.frames for copies in prepared for p in copies]
        window_stats = [p.sanity for copies in prepared for p in copies]
        # What the quiet-frame noise estimate reads on chains inside the envelope, per class: the
        # drillstring's own upper band is in it (backward whirl rings the lateral channel up there).
        # A measurement above its best class's, by NOISE_MARGIN, is outside the envelope.
        noise_limit = NOISE_MARGIN * np.maximum(
            envelope.max_white_noise(), np.array([np.nanmax(quiet[table_class == c], axis=0) for c in range(len(classes))]))
        shortest = int(np.argmin([len(f) for f in frames]))
        if len(frames[shortest]) < window_frames:
            raise RunsTooShort(names[shortest], len(frames[shortest]) * self.frame_s, self.window_s)
        y_idx = np.array([classes.index(label) for label in labels])
        folds = self._folds(y_idx, np.array(groups), classes, np.random.default_rng(split_seq))
        n_folds = int(folds.max()) + 1

        # Part k < n_folds leaves fold k out for calibration; the last part, on every run, is the bank.
        parts = [folds != k for k in range(n_folds)] + [np.ones(len(frames), dtype=bool)]
        scalers = [self._fit_scaler(frames, mask) for mask in parts]
        jobs = []
        for p, (mask, seq) in enumerate(zip(parts, class_seq.spawn(len(parts)))):
            mean, scale = scalers[p]
            for c, class_seq_c in enumerate(seq.spawn(len(classes))):
                members = [(frames[i] - mean) / scale for i in np.flatnonzero((y_idx == c) & mask)]
                seeds = [int(v) for v in class_seq_c.generate_state(self.n_restarts)]
                jobs.append(((p, classes[c]), np.vstack(members), [len(m) for m in members], seeds))
        fitted = self._run_fits(jobs, progress)

        # Out-of-fold scores: every run is scored by models that never saw it, with every channel
        # and with each channel marginalised out (a measurement may lack one).
        oof = {absent: [] for absent in CHANNEL_SUBSETS}
        oof_y = []
        for k in range(n_folds):
            mean, scale = scalers[k]
            for absent in CHANNEL_SUBSETS:
                keep = kept_features(absent)
                models = [build_gmmhmm(marginal_arrays(fitted[(k, c)].arrays, self.covariance_type, keep),
                                       self.covariance_type) for c in classes]
                for i in np.flatnonzero(folds == k):
                    scaled = ((frames[i] - mean) / scale)[:, keep]
                    oof[absent].append(average_log_likelihood(models, scaled, window_starts(len(scaled), window_frames, hop),
                                                               window_frames))
                    if not absent:
                        oof_y.append(np.full(len(oof[absent][-1]), y_idx[i]))
        oof_y = np.concatenate(oof_y)
        oof = {absent: np.vstack(v) for absent, v in oof.items()}
        oof_ll = oof[()]

        last = len(parts) - 1
        mean, scale = scalers[last]
        converged = {c: fitted[(last, c)].converged for c in classes}
        for c in classes:
            if not converged[c]:
                log.warning("class %s: EM stopped at n_iter=%d before the gain fell below tol=%g", c, self.n_iter, self.tol)
        calibrations = {}
        for absent, ll in oof.items():
            temperature, posterior_floor = calibration.fit_calibration(ll, oof_y)
            calibrations[absent] = SubsetCalibration(
                temperature, posterior_floor, calibration.likelihood_thresholds(ll, oof_y, self.unknown_sigma))

        summaries, summary_y = [], []
        for i, f in enumerate(frames):
            scaled = (f - mean) / scale
            starts = window_starts(len(f), window_frames, hop)
            summaries.extend(window_summary(scaled[s : s + window_frames]) for s in starts)
            summary_y.extend([y_idx[i]] * len(starts))
        baseline_coef, baseline_intercept = fit_baseline(
            np.array(summaries), np.array(summary_y), len(classes), int(baseline_seq.generate_state(1)[0])
        )
        self.fitted_ = FittedBank(
            classes=classes,
            feature_names=FEATURE_NAMES,
            hmm_arrays={c: fitted[(last, c)].arrays for c in classes},
            history={c: fitted[(last, c)].history for c in classes},
            converged=converged,
            fit_frames={c: int(sum(len(frames[i]) for i in np.flatnonzero(y_idx == k))) for k, c in enumerate(classes)},
            scaler_mean=mean,
            scaler_scale=scale,
            envelope=envelope,
            noise_limit=noise_limit,
            calibration=calibrations,
            sensor_limits=SensorLimits.fit(np.concatenate(window_stats)),
            heldout_accuracy=float(np.mean(oof_ll.argmax(axis=1) == oof_y)),
            heldout_windows=int(len(oof_y)),
            baseline_coef=baseline_coef,
            baseline_intercept=baseline_intercept,
        )
        log.info("out-of-fold accuracy %.3f on %d windows, temperature %.4g nats/frame, posterior floor %.3g",
                 self.heldout_accuracy_, self.heldout_windows_, self.temperature_, self.posterior_floor_)
        return self

    def calibrate(self, runs: Sequence[pd.DataFrame], y: Sequence[str], run_names: Sequence[str] | None = None) -> int:
        """Refit the posterior temperature and floor on labelled runs the bank was not trained on.

        The out-of-fold scores of :meth:`fit` measure how the class models generalise within the
        training set; a labelled calibration set recorded on the rig (here its emulator), disjoint
        from the runs the bank is evaluated on, shows the shift between simulation and rig that
        the posteriors must allow for.  Each run gives its non-overlapping windows of the bank's
        window length (as :func:`classifiers.evaluation.evaluate_bank` cuts them), scored by the
        fitted class models; the temperature and floor of least NLL on them
        (:func:`classifiers.calibration.fit_calibration`) replace the out-of-fold ones.  The class
        models and the likelihood thresholds of ``UNKNOWN`` stay those of the training runs.

        Returns
        -------
        int
            Number of calibration windows.
        """
        self._check_fitted()
        if len(runs) != len(y):
            raise ValueError(f"{len(runs)} calibration runs but {len(y)} labels")
        names = list(run_names) if run_names is not None else [f"calibration run {i}" for i in range(len(runs))]
        window_frames, _ = self.frames_per_window(None, None)
        avg_ll = {absent: [] for absent in CHANNEL_SUBSETS}
        y_idx = []
        for i, df in enumerate(runs):
            label = check_label(str(y[i]), names[i])
            if label not in self.classes_:
                raise ValueError(f"{names[i]}: class {label} is not one the bank was trained on")
            table = check_measurements(df, names[i])
            for absent in CHANNEL_SUBSETS:
                # Each channel subset's posteriors are refitted on the runs with those channels gone.
                reduced = table.assign(**{c: np.nan for c in absent})
                scored = self._classify_table(reduced, window_frames, window_frames, names[i])
                avg_ll[absent].append(scored.avg_ll)
            y_idx.extend([self.classes_.index(label)] * len(scored.avg_ll))
        if not y_idx:
            raise ValueError("no calibration window")
        refitted = {}
        for absent, ll in avg_ll.items():
            temperature, floor = calibration.fit_calibration(np.vstack(ll), np.array(y_idx))
            refitted[absent] = SubsetCalibration(temperature, floor, self.calibration_[absent].ll_threshold)
        self.fitted_ = replace(self.fitted_, calibration=refitted)
        log.info("calibrated on %d windows: temperature %.4g nats/frame, posterior floor %.3g", len(y_idx),
                 self.temperature_, self.posterior_floor_)
        return len(y_idx)

    # The full-channel calibration, as the bank's headline figures.
    @property
    def temperature_(self) -> float:
        return self.calibration_[()].temperature

    @property
    def posterior_floor_(self) -> float:
        return self.calibration_[()].posterior_floor

    @property
    def ll_threshold_(self) -> np.ndarray:
        return self.calibration_[()].ll_threshold

    def _folds(self, y_idx: np.ndarray, groups: np.ndarray, classes: tuple[str, ...], rng: np.random.Generator) -> np.ndarray:
        """Fold index of every table, by group (source run), stratified by class."""
        group_ids, first = np.unique(groups, return_index=True)
        group_class = y_idx[first]
        counts = np.bincount(group_class, minlength=len(classes))
        if counts.min() < 2:
            label = classes[int(counts.argmin())]
            raise ValueError(f"class {label} has {counts.min()} run; at least two are needed (one is held out)")
        n_folds = int(min(self.calibration_folds, counts.min()))
        group_fold = np.empty(len(group_ids), dtype=int)
        for c in range(len(classes)):
            members = rng.permutation(np.flatnonzero(group_class == c))
            group_fold[members] = np.arange(members.size) % n_folds
        return group_fold[np.searchsorted(group_ids, groups)]

    @staticmethod
    def _fit_scaler(frames: list[np.ndarray], mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        stacked = np.vstack([f for f, keep in zip(frames, mask) if keep])
        scale = stacked.std(axis=0)
        return stacked.mean(axis=0), np.where(scale > 0, scale, 1.0)

    def _map(self, function, arguments: list, progress: bool, desc: str) -> list:
        """``[function(*a) for a in arguments]``, in parallel processes unless ``n_jobs == 1``."""
        bar = tqdm(total=len(arguments), desc=desc, disable=not progress, unit="run")
        if self.n_jobs == 1:
            out = []
            for a in arguments:
                out.append(function(*a))
                bar.update()
        else:
            context = multiprocessing.get_context("spawn")
            workers = min(self.n_jobs, len(arguments), os.cpu_count() or 1)
            with ProcessPoolExecutor(workers, mp_context=context, initializer=_cap_blas_threads) as pool:
                futures = [pool.submit(function, *a) for a in arguments]
                for future in futures:
                    future.add_done_callback(lambda _: bar.update())
                out = [future.result() for future in futures]
        bar.close()
        return out

    def _run_fits(self, jobs: list, progress: bool) -> dict:
        """Fit every (part, class) job, in parallel processes unless ``n_jobs == 1``."""
        sizes = {"n_states": self.n_states, "n_mix": self.n_mix, "covariance_type": self.covariance_type,
                 "n_iter": self.n_iter, "tol": self.tol, "covariance_floor": self.covariance_floor}
        results = {}
        bar = tqdm(total=len(jobs), desc="HMM training", disable=not progress, unit="model")
        if self.n_jobs == 1:
            for key, X, lengths, seeds in jobs:
                results[key] = fit_class(X, lengths, sizes, seeds)
                bar.update()
        else:
            # spawn: a clean interpreter per worker, whatever threads the caller runs.
            context = multiprocessing.get_context("spawn")
            workers = min(self.n_jobs, len(jobs), os.cpu_count() or 1)
            with ProcessPoolExecutor(workers, mp_context=context, initializer=_cap_blas_threads) as pool:
                futures = {pool.submit(fit_class, X, lengths, sizes, seeds): key for key, X, lengths, seeds in jobs}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update()
        bar.close()
        for (part, label), result in results.items():
            if result is None:
                raise ValueError(f"class {label}: every EM restart failed numerically; "
                                 f"try a larger covariance_floor or fewer states/mixtures")
            for failure in result.failed_restarts:
                log.warning("class %s, fit %d: EM restart dropped (%s)", label, part, failure)
        return results

    # ------------------------------------------------------------------ scoring
    def scale_frames(self, frames: np.ndarray) -> np.ndarray:
        """Frame features (shape (n_frames, n_features)) in the bank's scaled units."""
        return (frames - self.scaler_mean_) / self.scaler_scale_

    def _windows_of(self, table: pd.DataFrame, frames: np.ndarray, settings: FrameSettings, window_frames: int,
                    hop_frames: int) -> Windows:
        fs = sample_rate(table)
        return Windows(
            frames=self.scale_frames(frames),
            starts=window_starts(len(frames), window_frames, hop_frames),
            window_frames=window_frames, samples_per_frame=settings.samples_per_frame(fs),
            t0=float(table["time"].iloc[0]), fs=fs,
        )

    def _state(self) -> FittedBank:
        state = self.__dict__.get("fitted_")
        if state is None:
            raise NotFittedError("this HMMBank is not fitted: call fit() or HMMBank.load()")
        return state

    def _check_fitted(self) -> None:
        self._state()

    def frames_per_window(self, window_s: float | None, hop_s: float | None) -> tuple[int, int]:
        """Frames in a window of ``window_s`` and in a hop of ``hop_s`` (default: the bank's window,
        a quarter of it); ValueError if either is shorter than a frame."""
        settings = FrameSettings(self.frame_s)
        window_s = self.window_s if window_s is None else window_s
        hop_s = window_s / 4 if hop_s is None else hop_s
        for name, value in (("window", window_s), ("hop", hop_s)):
            if not (np.isfinite(value) and value >= self.frame_s):
                raise ValueError(f"{name} of {value!r} s is shorter than one {self.frame_s} s frame")
        return settings.frames(window_s), settings.frames(hop_s)

    def classify_frame(self, df: pd.DataFrame, window_s: float | None = None, hop_s: float | None = None,
                       source: str = "input") -> Classification:
        """Classify a measurement table window by window.

        Parameters
        ----------
        df : pandas.DataFrame, shape (n_samples, 5)
            Measurement table (:data:`fmus.signals.MEASUREMENT_COLUMNS`, SI units, any uniform
            sample rate at which a frame holds at least 8 samples).
        window_s : float, optional
            Window length in s (default: the training window, for which calibration holds).
            Rounded to whole frames.
        hop_s : float, optional
            Hop between window starts in s (default: a quarter window).
        source : str
            Name of the input in error messages.

        Returns
        -------
        Classification

        Raises
        ------
        InputError
            Bad table (see :func:`classifiers.measurements.check_measurements`) or shorter than one
            window.
        """
        self._check_fitted()
        table = check_measurements(df, source)
        try:
            window_frames, hop_frames = self.frames_per_window(window_s, hop_s)
        except ValueError as exc:
            raise InputError(f"{source}: {exc}") from exc
        return self._classify_table(table, window_frames, hop_frames, source)

    def _classify_table(self, table: pd.DataFrame, window_frames: int | None, hop_frames: int | None,
                        source: str) -> Classification:
        """Classify a checked table; ``window_frames=None`` takes every whole frame as one window."""
        settings = FrameSettings(self.frame_s)
        noise = noise_rms(table)
        try:
            frames = frame_features(table, settings, self.floor_, noise)
        except ValueError as exc:
            raise InputError(f"{source}: {exc}") from exc
        if window_frames is None:
            window_frames = hop_frames = max(1, len(frames))
        windows = self._windows_of(table, frames, settings, window_frames, hop_frames) if len(frames) >= 2 else None
        if windows is None or len(windows.starts) == 0:
            duration = float(table["time"].iloc[-1] - table["time"].iloc[0])
            raise TooShort(f"{source}: {duration:.4g} s of data is shorter than one {window_frames * self.frame_s:.4g} s window")
        return self._classify_windows(table, windows, noise)

    def acquisition(self, table: pd.DataFrame, noise: np.ndarray | None = None, best_class: int | None = None,
                    quiet: np.ndarray | None = None, explained: bool = True) -> tuple[list[dict], list[str]]:
        """What a checked table's acquisition chain did, estimated from the table, against the envelope.

        The noise estimate of the quietest frames (``quiet``, :data:`QUIET_QUANTILE`; default: from
        the table) is held against what chains inside the envelope give for ``best_class`` (index
        into ``classes_``; default: the most any class gives); the figure reported is the median
        estimate ``noise``, which white noise does not bias.  ``explained=False`` (the measurement
        is unlikely under its best class) holds it against the least any class gives instead: the
        upper band a class allows for its own signal (backward whirl's lateral impacts) explains
        nothing in a measurement that class does not explain.

        Returns
        -------
        report : list of dict
            One per channel present: ``channel``, ``unit``, ``noise_rms`` (white noise at the
            table's rate), ``offset`` (accelerations: their mean, zero physically),
            ``clipped_share`` (samples on the channel's extreme values when those repeat) and,
            outside the envelope, ``outside``: what and by how much.
        outside : list of str
            One line per channel (and for the sample rate) outside the envelope; empty inside it.
        """
        noise = noise_rms(table) if noise is None else noise
        quiet = noise_rms(table, QUIET_QUANTILE) if quiet is None else quiet
        fs = sample_rate(table)
        envelope_noise = self.envelope_.max_white_noise()
        if not explained:
            limit = self.noise_limit_.min(axis=0)
        else:
            limit = self.noise_limit_.max(axis=0) if best_class is None else self.noise_limit_[best_class]
        report, outside = [], []
        if not self.envelope_.min_rate_hz * (1 - RATE_TOLERANCE) <= fs <= self.envelope_.max_rate_hz * (1 + RATE_TOLERANCE):
            outside.append(f"sample rate {fs:.6g} Hz outside the envelope's {self.envelope_.min_rate_hz:g}-"
                           f"{self.envelope_.max_rate_hz:g} Hz")
        for j, channel in enumerate(CHANNELS):
            x = table[channel].to_numpy(dtype=float)
            if np.isnan(x).all():
                continue
            extremes = np.count_nonzero(x == x.max()) + np.count_nonzero(x == x.min())
            entry = {"channel": channel, "unit": UNITS[channel], "noise_rms": float(noise[j]),
                     "offset": float(x.mean()) if UNITS[channel] == "m/s2" else None,
                     "clipped_share": float(extremes / len(x)) if extremes > 2 and x.max() > x.min() else 0.0}
            if np.isfinite(quiet[j]) and quiet[j] > limit[j]:
                entry["outside"] = (f"{channel}: noise {noise[j]:.3g} {UNITS[channel]} rms, {noise[j] / envelope_noise[j]:.3g} x "
                                    f"the envelope's {envelope_noise[j]:.3g} {UNITS[channel]}")
                outside.append(entry["outside"])
            report.append(entry)
        return report, outside

    @property
    def models_(self) -> list[GMMHMM]:
        """The class models, scoring-ready, in ``classes_`` order."""
        return self._models_for(())

    def window_log_likelihood(self, frames: np.ndarray, absent: tuple[str, ...] = ()) -> np.ndarray:
        """Average log-likelihood per frame (nats) of one window under each class model, shape
        (n_classes,): ``frames`` scaled (:meth:`scale_frames`), shape (n_frames, n_features), the
        features of the ``absent`` channels marginalised out."""
        keep = kept_features(absent)
        return average_log_likelihood(self._models_for(absent), frames[:, keep], np.array([0]), len(frames))[0]

    def _models_for(self, absent: tuple[str, ...]) -> list[GMMHMM]:
        """Class models with the features of the ``absent`` channels marginalised out.

        Built once per fitted state's arrays: ``calibrate`` replaces the state but keeps its arrays.
        """
        state = self._state()
        arrays, cache = self.__dict__.get("_models", (None, {}))
        if arrays is not state.hmm_arrays:
            cache = {}
            self._models = (state.hmm_arrays, cache)
        if absent not in cache:
            keep = kept_features(absent)
            cache[absent] = [build_gmmhmm(marginal_arrays(state.hmm_arrays[c], self.covariance_type, keep)
                                          if absent else state.hmm_arrays[c], self.covariance_type)
                             for c in state.classes]
        return cache[absent]

    def _classify_windows(self, table: pd.DataFrame, windows: Windows, noise: np.ndarray) -> Classification:
        n_windows, n_classes = len(windows.starts), len(self.classes_)
        stats = window_statistics(table, windows.sample_slices())
        reasons = self.sensor_limits_.faults(stats, flat=False)
        rejected = np.array([bool(r) for r in reasons], dtype=bool)
        missing = [c for c in CHANNELS if np.isnan(table[c].to_numpy()).all()]
        dead = self.sensor_limits_.flat(stats)
        avg_ll = np.zeros((n_windows, n_classes))
        log_post = np.full((n_windows, n_classes), -np.log(n_classes))
        thresholds = np.full((n_windows, n_classes), -np.inf)
        used, groups = [], {}
        for i in range(n_windows):
            absent = tuple(c for j, c in enumerate(CHANNELS) if c in missing or dead[i, j])
            used.append(tuple(c for c in CHANNELS if c not in absent))
            if absent not in self.calibration_:
                rejected[i] = True
                reasons[i] = "; ".join(filter(None, [reasons[i], f"{', '.join(absent)} missing or dead: at most one "
                                                                 "channel is marginalised"]))
                continue
            groups.setdefault(absent, []).append(i)
        for absent, members in groups.items():
            keep = kept_features(absent)
            members = np.array(members)
            ll = average_log_likelihood(self._models_for(absent), windows.frames[:, keep], windows.starts[members],
                                         windows.window_frames)
            cal = self.calibration_[absent]
            avg_ll[members] = ll
            log_post[members] = calibration.log_posteriors(ll, cal.temperature, cal.posterior_floor)
            thresholds[members] = cal.ll_threshold
            if absent:
                note = (f"{', '.join(absent)} {'missing' if set(absent) <= set(missing) else 'flat-lined'}: classified on "
                        f"{', '.join(c for c in CHANNELS if c not in absent)}")
                for i in members:
                    reasons[i] = "; ".join(filter(None, [reasons[i], note]))
        best_idx = avg_ll.argmax(axis=1)
        rows = np.arange(n_windows)
        below = avg_ll[rows, best_idx] < thresholds[rows, best_idx]
        quiet = noise_rms(table, QUIET_QUANTILE)
        keys = [(int(b), bool(u)) for b, u in zip(best_idx, below)]
        checked = {key: self.acquisition(table, noise, key[0], quiet, explained=not key[1]) for key in set(keys)}
        acquisition = checked[max(set(keys), key=keys.count)][0]
        for i, key in enumerate(keys):
            outside = checked[key][1]
            if outside:
                rejected[i] = True
                reasons[i] = "; ".join(filter(None, [reasons[i], "outside the DAQ envelope: " + "; ".join(outside)]))
        unlikely = ~rejected & below
        labels, best = [], []
        for i, b in enumerate(best_idx):
            best.append(self.classes_[b])
            if unlikely[i]:
                reasons[i] = "; ".join(filter(None, [reasons[i], (
                    f"likelihood {avg_ll[i, b]:.3g} under best class {self.classes_[b]} is below "
                    f"its threshold {thresholds[i, b]:.3g} nats/frame")]))
            labels.append(UNKNOWN if rejected[i] or unlikely[i] else self.classes_[b])
        start_s = windows.start_s()
        window_s = windows.window_frames * windows.samples_per_frame / windows.fs
        timeline = condition_timeline(log_post, rejected, unlikely, self.classes_, start_s, window_s, self.mean_dwell_s)
        return Classification(self.classes_, start_s, start_s + window_s, labels, best, avg_ll,
                              np.exp(log_post), reasons, timeline, used, acquisition, sample_rate(table))

    def classify_whole(self, X: Sequence[pd.DataFrame]) -> list[Classification]:
        """Classify each table as one window, whatever its length (see :meth:`classify_frame`)."""
        self._check_fitted()
        return [self._classify_table(check_measurements(df, f"table {i}"), None, None, f"table {i}")
                for i, df in enumerate(X)]

    def predict(self, X: Sequence[pd.DataFrame]) -> np.ndarray:
        """Label (a class or ``UNKNOWN``) of each table, each taken as one window; shape (n_tables,)."""
        return np.array([r.labels[0] for r in self.classify_whole(X)], dtype=object)

    def predict_proba(self, X: Sequence[pd.DataFrame]) -> np.ndarray:
        """Calibrated posteriors, shape (n_tables, n_classes), each table taken as one window."""
        return np.vstack([r.posterior[:1] for r in self.classify_whole(X)])

    def score(self, X: Sequence[pd.DataFrame], y: Sequence[str]) -> float:
        """Accuracy of :meth:`predict` against ``y`` (an ``UNKNOWN`` answer counts as wrong)."""
        return float(np.mean(self.predict(X) == np.asarray(y, dtype=object)))

    def baseline_predict_proba(self, frames: np.ndarray) -> np.ndarray:
        """Baseline class probabilities of one window's scaled frames, shape (n_classes,)."""
        return baseline_proba(window_summary(frames), self.baseline_coef_, self.baseline_intercept_)[0]

    # ------------------------------------------------------------------ persistence
    def save(self, path: Path, metadata: dict | None = None) -> None:
        """Write the fitted bank to directory ``path`` (see :mod:`classifiers.model_files`).

        ``metadata`` (JSON-serialisable, for example the training runs) is kept in the sidecar and
        comes back as ``metadata_`` on load.
        """
        state = self._state()
        if metadata is not None:
            self.fitted_ = state = replace(state, metadata=metadata)
        save_bank(Path(path), self.get_params(), state)

    @classmethod
    def load(cls, path: Path) -> "HMMBank":
        """Read a bank written by :meth:`save`; a tampered or mismatched model raises InputError."""
        params, state = load_bank(Path(path))
        try:
            bank = cls(**params, envelope=state.envelope)
            bank._check_params()
            bank.fitted_ = state
            bank._models_for(())  # hmmlearn checks every class model's arrays
        except (TypeError, ValueError) as exc:
            raise InputError(f"{path}: inconsistent model ({exc})") from exc
        return bank
