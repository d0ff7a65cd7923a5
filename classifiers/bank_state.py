"""The fitted state of an HMM bank: everything training produces and a model directory holds.

:class:`classifiers.hmm_bank.HMMBank` makes it (``fit``, ``calibrate``) and reads it (its fitted
attributes); :mod:`classifiers.model_files` writes and reads it whole.  It sits below both, so
neither imports the other's internals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from classifiers.envelope import DAQEnvelope
from classifiers.features import NoiseFloor
from classifiers.measurements import CHANNELS
from classifiers.sanity import SensorLimits

#: Fitted arrays of one class model, hmmlearn attribute names without the trailing underscore.
HMM_ARRAYS = ("startprob", "transmat", "weights", "means", "covars")

#: Channels that may be absent from a window, marginalised: none, or any one.
CHANNEL_SUBSETS: tuple[tuple[str, ...], ...] = ((),) + tuple((c,) for c in CHANNELS)


@dataclass(frozen=True)
class SubsetCalibration:
    """Posterior temperature and floor and per-class likelihood thresholds of one channel subset."""

    temperature: float
    posterior_floor: float
    ll_threshold: np.ndarray


# eq=False: the fields hold arrays, whose == is elementwise; two states are compared by their fields.
@dataclass(frozen=True, eq=False)
class FittedBank:
    """A trained bank's state.

    Attributes
    ----------
    classes : tuple of str
        Trained classes, in :data:`classifiers.labels.CLASSES` order; the order of every per-class
        array below.
    feature_names : tuple of str
        Frame features the models were trained on (:data:`classifiers.features.FEATURE_NAMES`).
    hmm_arrays : dict of str to dict of str to numpy.ndarray
        Per class, the fitted GMMHMM arrays :data:`HMM_ARRAYS` in hmmlearn's native shapes.
    history : dict of str to numpy.ndarray
        Per class, the EM training curve (total log-likelihood per iteration, nats).
    converged : dict of str to bool
        Per class, whether EM stopped on ``tol`` rather than ``n_iter``.
    fit_frames : dict of str to int
        Per class, the training frames.
    scaler_mean, scaler_scale : numpy.ndarray, shape (n_features,)
        The global feature scaler (feature units).
    envelope : DAQEnvelope
        The acquisition envelope the bank was trained across.
    noise_limit : numpy.ndarray, shape (n_classes, n_channels)
        Largest noise estimate of a measurement inside the envelope, per best class (channel units).
    calibration : dict of tuple of str to SubsetCalibration
        Per channel subset marginalised out (every entry of :data:`CHANNEL_SUBSETS`).
    sensor_limits : SensorLimits
    heldout_accuracy : float
        Out-of-fold accuracy of training.
    heldout_windows : int
        Windows it was measured on.
    baseline_coef : numpy.ndarray, shape (n_classes, 2 n_features)
    baseline_intercept : numpy.ndarray, shape (n_classes,)
        The logistic-regression baseline (:mod:`classifiers.baseline`).
    metadata : dict
        JSON-serialisable facts kept with the model (for example the training runs).
    """

    classes: tuple[str, ...]
    feature_names: tuple[str, ...]
    hmm_arrays: dict[str, dict[str, np.ndarray]]
    history: dict[str, np.ndarray]
    converged: dict[str, bool]
    fit_frames: dict[str, int]
    scaler_mean: np.ndarray
    scaler_scale: np.ndarray
    envelope: DAQEnvelope
    noise_limit: np.ndarray
    calibration: dict[tuple[str, ...], SubsetCalibration]
    sensor_limits: SensorLimits
    heldout_accuracy: float
    heldout_windows: int
    baseline_coef: np.ndarray
    baseline_intercept: np.ndarray
    metadata: dict = field(default_factory=dict)

    @property
    def floor(self) -> NoiseFloor:
        """The features' noise floor, set by the envelope."""
        return NoiseFloor.of(self.envelope.max_white_noise(), self.envelope.min_rate_hz)
