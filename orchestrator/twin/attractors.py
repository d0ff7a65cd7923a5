"""Which of the twin's ensemble members move like the rig: weights from the surface statistics.

The drillstring's motion has coexisting attractors: one rig started from two initial states (cam
phase, lateral offset) can settle into motions whose bit-joint loads differ by a factor of two,
for as long as it runs. A calibration of statistics estimates the rig's parameters, not its initial
state, so the twin runs an ensemble (posterior draws, each from an initial state of its own) and
weights each member by how close its surface statistics come to the measurement's, as ABC does
(Beaumont, Zhang and Balding 2002, kernel-weighted rejection): on the distance the calibration
uses (each statistic's difference over its scale, :func:`orchestrator.calibration.statistics.scales`).
Its prognosis is the weighted median over the members, the load amplitudes regression-adjusted to
the measurement where a guard finds it helps (:func:`regression_adjustment`) and the stress and life
those of the members' loads scaled to their adjusted amplitudes (:func:`scaled_history`); its 5-95 %
interval carries what the few effective members leave out, part by part (:func:`ensemble_figures`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmus.errors import InputError


#: Share of the ensemble the weights keep as effective members, at least (Kish's ``1 / sum w^2``) ...
KEPT_SHARE = 0.25
#: ... but no more effective members than this: in a large attractor search, the tempering would
#: otherwise spread the weight over members far from the measurement, and blur a rare attractor
#: that a few members found.
KEPT_MOST = 4.0
#: Share of the weight whose members get a fatigue prognosis (the smallest set of the heaviest):
#: the other members count in the load amplitudes only, so the fatigue's cost stays bounded.
CARRIED = 0.95
#: Fatigue prognoses of one ensemble at most (the heaviest members), or its posterior draws and
#: their medians' run where those are more: an ensemble whose members all match alike needs no more.
MAX_PROGNOSED = 16


def member_weights(simulated, observed, scale, kept_share: float = KEPT_SHARE, kept_most: float = KEPT_MOST) -> np.ndarray:
    """ABC weights of the ensemble members, shape (n_members,), summing to 1.

    Parameters
    ----------
    simulated : array, shape (n_members, n_statistics)
        Each member's surface statistics.
    observed : array, shape (n_statistics,)
        The measurement's.
    scale : array, shape (n_statistics,)
        Scale of each statistic's distance (the calibration's).
    kept_share : float
        Least effective share of the members the weights keep ...
    kept_most : float
        ... up to this many effective members.

    The kernel is Gaussian in the chi-square ``D2 = sum(((y - observed) / scale) ** 2)``, tempered:
    ``w ~ exp(-D2 / (2 tau))`` with the smallest ``tau >= 1`` that keeps ``kept_share`` of the members
    (at most ``kept_most``) effective (the tolerance chosen by the effective sample size, as in Del Moral, Doucet and Jasra
    2012, adaptive ABC-SMC). At ``tau = 1`` it is the Gaussian likelihood of the statistics on their
    scales; a larger ``tau`` keeps a few members where the closest one would take all the weight.
    """
    y = np.atleast_2d(np.asarray(simulated, float))
    obs, s = np.asarray(observed, float), np.asarray(scale, float)
    if y.shape[1:] != obs.shape or obs.shape != s.shape or not np.all(s > 0):
        raise ValueError(f"simulated {y.shape}, observed {obs.shape} and positive scale {s.shape} must agree")
    if not 0.0 < kept_share <= 1.0:
        raise ValueError(f"kept_share must be in (0, 1], got {kept_share}")
    d2 = np.sum(((y - obs) / s) ** 2, axis=1)
    if not np.all(np.isfinite(d2)):
        raise InputError("a member's surface statistics are not finite")
    d2 = d2 - d2.min()

    def weights(log_tau: float) -> np.ndarray:
        w = np.exp(-0.5 * d2 / np.exp(log_tau))
        return w / w.sum()

    def effective(log_tau: float) -> float:
        return 1.0 / np.sum(weights(log_tau) ** 2)

    kept = min(kept_share * len(d2), kept_most)
    if effective(0.0) >= kept:
        return weights(0.0)
    lo, hi = 0.0, np.log(max(d2.max(), 1.0)) + 10.0  # at hi every weight is within 1e-4 of uniform
    for _ in range(60):  # bisection: the effective count grows with tau
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if effective(mid) >= kept else (mid, hi)
    return weights(hi)


def weighted_quantiles(values, weights, q) -> np.ndarray:
    """Quantiles ``q`` of ``values`` under ``weights`` (the midpoint rule of the weighted empirical CDF)."""
    v, w = np.asarray(values, float), np.asarray(weights, float)
    order = np.argsort(v)
    v, w = v[order], w[order]
    cdf = (np.cumsum(w) - 0.5 * w) / w.sum()
    return np.interp(np.asarray(q, float), cdf, v)


#: What the ensemble prognoses per member: the bit-joint load stds [N, N.m, N.m], the equivalent
#: stress on the critical plane [Pa] and the remaining life [s].
FIGURES = ("Fz", "Mz", "bending", "equivalent_stress_Pa", "min_life_s")
#: The :data:`FIGURES` that take a fatigue prognosis.
FATIGUE_FIGURES = ("equivalent_stress_Pa", "min_life_s")
#: The load amplitudes of :data:`FIGURES`, and the load columns each is the std of.
CHANNELS = ("Fz", "Mz", "bending")
CHANNEL_LOADS = {"Fz": ("Fz",), "Mz": ("Mz",), "bending": ("Mx", "My")}


def _amplitudes(loads) -> dict:
    bending = np.hypot(loads["Mx"].to_numpy(float), loads["My"].to_numpy(float))
    return {"Fz": float(np.std(loads["Fz"], ddof=1)), "Mz": float(np.std(loads["Mz"], ddof=1)),
            "bending": float(np.std(bending, ddof=1))}


def load_figures(loads) -> dict:
    """Std of Fz, Mz and the bending moment |(Mx, My)| of ``loads`` (after the start-up) [N, N.m,
    N.m], and under ``"halves"`` each one's log std over the first half of the record minus the
    second's (what a finite record leaves undetermined, :func:`ensemble_figures`)."""
    half = len(loads) // 2
    first, second = _amplitudes(loads.iloc[:half]), _amplitudes(loads.iloc[half:])
    return {**_amplitudes(loads), "halves": {c: float(np.log(first[c] / second[c])) for c in CHANNELS}}


def member_figures(loads, life: dict) -> dict:
    """A member's :data:`FIGURES`: :func:`load_figures` of ``loads``, and the stress and life of its
    fatigue prognosis ``life``."""
    return {**load_figures(loads), "equivalent_stress_Pa": float(life["equivalent_stress_Pa"]),
            "min_life_s": float(life["min_life_s"])}


def scaled_differences(members: list, observed: dict | None, scale: dict | None = None) -> np.ndarray | None:
    """Each member's surface statistics minus ``observed``, over their scales: shape (n_members,
    n_statistics); None when the members cannot be weighed (no ``observed``, or a member without
    statistics).

    Parameters
    ----------
    members : list of dict
        Each member's ``"surface_statistics"`` (``{name: value}``, or None when its run was too short
        for them).
    observed : dict or None
        The measurement's surface statistics.
    scale : dict or None
        Scale of each statistic's distance, ``{name: scale}`` (the calibration's); None takes the
        members' own spread over the statistics' floors
        (:func:`orchestrator.calibration.statistics.scales`).
    """
    from orchestrator.calibration.statistics import STATISTICS, scales

    stats = [m.get("surface_statistics") for m in members]
    if observed is None or any(s is None for s in stats):
        return None
    table = tuple(s for s in STATISTICS if s.name in observed)
    names = [s.name for s in table]
    y = np.array([[s[k] for k in names] for s in stats])
    obs = np.array([observed[k] for k in names])
    if scale is None:
        spread = y.std(axis=0, ddof=1) if len(y) > 1 else np.zeros(len(names))
        sigma = scales(table, spread, np.median(y, axis=0))
    else:
        sigma = np.array([scale[k] for k in names])
    return (y - obs) / sigma


def ensemble_weights(members: list, observed: dict | None, scale: dict | None = None) -> dict:
    """How much each of ``members`` counts: ABC weights (:func:`member_weights`) of their
    :func:`scaled_differences` (same arguments) from the measurement's statistics.

    Returns
    -------
    dict
        ``"weights"``, ``"effective_members"`` (Kish's ``1 / sum w^2``), ``"distances"`` (each
        member's rms scaled distance, None unweighted), ``"weighted"``, and
        ``"differences"`` (the scaled differences, None unweighted).
    """
    n = len(members)
    if n == 0:
        raise ValueError("an ensemble prognosis needs members")
    z = scaled_differences(members, observed, scale)
    if z is None:
        w, distances = np.full(n, 1.0 / n), None
    else:
        w = member_weights(z, np.zeros(z.shape[1]), np.ones(z.shape[1]))
        distances = np.sqrt(np.mean(z**2, axis=1)).tolist()
    return {"weighted": z is not None, "weights": w.tolist(), "effective_members": float(1.0 / np.sum(w**2)),
            "distances": distances, "differences": None if z is None else z.tolist()}


#: Share of the members the regression adjustment's kernel keeps effective: wider than the weights',
#: as a linear fit over the statistics needs more members than the closest few.
REGRESSION_SHARE = 0.5
#: Least number of members per statistic for a regression adjustment.
REGRESSION_MEMBERS_PER_STATISTIC = 2
#: Two-sided 90 % of a normal distribution: the 5-95 % interval is the median -+ this many sds.
Z90 = 1.6448536269514722


@dataclass(frozen=True)
class Adjustment:
    """A load amplitude's regression adjustment (:func:`regression_adjustment`) and whether it helps.

    ``values`` are the members' log amplitudes moved to the measurement (fit + leave-one-out
    residual); ``shift`` the move it makes to the weighted members, ``-beta . zbar`` (``zbar`` the
    weighted mean of their scaled differences), and ``shift_se`` that move's standard error.
    Applied, the reading's squared error is ``shift_se**2``; declined, it is the bias the weights
    keep, estimated without bias by ``shift**2 - shift_se**2`` (``E[shift^2]`` is the bias squared
    plus ``shift_se**2``). So the adjustment helps, in expected squared error, where
    ``shift**2 > 2 shift_se**2``; and only where the measurement lies ``inside`` the members' cloud
    (its leverage no larger than the largest member's: Montgomery, Peck and Vining, "hidden
    extrapolation"), as a fit's standard error says nothing of its bias outside the data
    (:attr:`applied`). ``residual_var`` is the weighted variance of ``values`` under the
    regression's kernel (the members the statistics do not tell apart).
    """

    values: np.ndarray
    shift: float
    shift_se: float
    residual_var: float
    inside: bool

    @property
    def applied(self) -> bool:
        return self.inside and self.shift**2 > 2.0 * self.shift_se**2

    @property
    def error_var(self) -> float:
        """Squared error of the reading the guard chooses, at the measurement (see the class)."""
        return self.shift_se**2 if self.applied else max(self.shift**2 - self.shift_se**2, 0.0)


def regression_kernel(differences) -> np.ndarray:
    """Weights of the members in the regression adjustment, summing to 1: the ABC kernel
    (:func:`member_weights`) on their scaled ``differences``, keeping :data:`REGRESSION_SHARE` of them."""
    z = np.asarray(differences, float)
    return member_weights(z, np.zeros(z.shape[1]), np.ones(z.shape[1]), kept_share=REGRESSION_SHARE, kept_most=np.inf)


def regression_adjustment(log_values, differences, weights) -> Adjustment | None:
    """``log_values`` (one per member) moved to the measurement's statistics by the local-linear
    regression adjustment of Beaumont, Zhang and Balding (2002), and its guard.

    The adjusted values are the fit's value at the measurement plus each member's residual,
    ``log v - beta . z``, with ``beta`` the weighted ridge regression of ``log v`` on the scaled
    differences ``z`` (:func:`scaled_differences`) under a kernel keeping :data:`REGRESSION_SHARE` of
    the members, its penalty chosen by generalised cross-validation (scikit-learn's ``RidgeCV``). The
    residuals are the leave-one-out ones (``r / (1 - h)``, ``h`` the fit's leverage): in-sample
    residuals of a fit with many statistics understate the scatter, and the interval with them.

    The guard (:attr:`Adjustment.applied`) compares the move the fit makes to the ``weights``'
    members, ``-beta . zbar``, with its standard error from the slopes' posterior covariance
    ``s2 G^-1`` (``G = C' W C + alpha I``, ``C`` the centred differences, ``s2`` the weighted
    residual variance over the fit's residual degrees of freedom; the ridge penalty read as a
    Gaussian prior on the slopes, Bishop 2006, section 3.3). The estimator's own covariance
    ``s2 G^-1 C' W C G^-1`` would not do: along a direction the members hardly span, the penalty
    pulls the slope to zero and its variance with it, and what is uncertain there is the slope's
    bias, which the prior's share of ``G^-1`` carries. Where the measurement
    lies off the members' cloud along a direction they hardly span, the fit extrapolates: the move is
    large and its error larger (WH-L's bending: +0.74 in log, standard error 5.0, the measurement's
    leverage 1600 against the members' 18 at most), and the guard keeps the weights' reading.

    None for an ensemble with fewer than :data:`REGRESSION_MEMBERS_PER_STATISTIC` members per statistic.

    Why: the weights alone stop at the resolution of the statistics' noise: the closest members may
    lie on a neighbouring attractor whose loads differ by 10 %, while across the ensemble the load
    amplitudes vary smoothly with the statistics (the current's log std and Fz std at r = 0.98 at
    SS-M's true parameters), so the fit carries each member to where the measurement lies.
    """
    from sklearn.linear_model import RidgeCV

    z = np.asarray(differences, float)
    v = np.asarray(log_values, float)
    if len(v) < REGRESSION_MEMBERS_PER_STATISTIC * z.shape[1]:
        return None
    w = len(v) * regression_kernel(z)
    fit = RidgeCV(alphas=np.logspace(-3, 3, 25)).fit(z, v, sample_weight=w)
    centred = z - np.average(z, axis=0, weights=w)
    cwc = centred.T @ (w[:, None] * centred)
    gram_inv = np.linalg.inv(cwc + fit.alpha_ * np.eye(z.shape[1]))
    leverage = w * (1.0 / w.sum() + np.einsum("ij,jk,ik->i", centred, gram_inv, centred))
    fitted = fit.predict(z)
    dof = max(w.sum() - leverage.sum(), 1.0)
    s2 = float(np.sum(w * (v - fitted) ** 2) / dof)
    adjusted = fit.intercept_ + (v - fitted) / np.maximum(1.0 - leverage, 1e-3)
    zbar = np.average(z, axis=0, weights=np.asarray(weights, float))
    shift_se = float(np.sqrt(s2 * zbar @ gram_inv @ zbar))
    mean = np.average(adjusted, weights=w)
    at_measurement = -np.average(z, axis=0, weights=w)  # z = 0, centred
    inside = bool(at_measurement @ gram_inv @ at_measurement <= np.max(np.einsum("ij,jk,ik->i", centred, gram_inv, centred)))
    return Adjustment(adjusted, float(-fit.coef_ @ zbar), shift_se, float(np.average((adjusted - mean) ** 2, weights=w)),
                      inside)


def carrying(weights, share: float = CARRIED, most: int = MAX_PROGNOSED) -> list[int]:
    """Indices of the heaviest members that together hold ``share`` of ``weights`` (at most ``most``
    of them), heaviest first: the ones worth a fatigue prognosis."""
    w = np.asarray(weights, float)
    order = np.argsort(-w, kind="stable")
    n = int(np.searchsorted(np.cumsum(w[order]) / w.sum(), share - 1e-12)) + 1
    return order[: min(n, most, len(w))].tolist()


def channel_adjustments(members: list, weights, differences) -> dict:
    """Per load amplitude (``"Fz"``, ``"Mz"``, ``"bending"``), its :func:`regression_adjustment` over
    ``members`` under ``weights``, None where none is made (no ``differences``, or too few members)."""
    if differences is None:
        return dict.fromkeys(CHANNELS)
    return {c: regression_adjustment(np.log([m[c] for m in members]), differences, weights) for c in CHANNELS}


def load_scales(members: list, adjustments: dict) -> list[dict]:
    """Per member, ``{channel: adjusted / raw amplitude}`` for each channel whose adjustment the guard
    applies (:attr:`Adjustment.applied`): what :func:`scaled_history` scales its loads by before the
    fatigue, so that its stress and life follow its adjusted amplitudes."""
    applied = {c: a for c, a in adjustments.items() if a is not None and a.applied}
    return [{c: float(np.exp(a.values[i] - np.log(m[c]))) for c, a in applied.items()} for i, m in enumerate(members)]


def scaled_history(loads, scales: dict):
    """``loads`` with each channel's load columns (:data:`CHANNEL_LOADS`) scaled about their means
    by ``scales[channel]``: the std of Fz and Mz scale by it exactly; the bending moment's, the std of
    ``|(Mx, My)|``, too where its mean is small against its swing or large against it (a whirl about
    the axis, or a steady bend with a small oscillation), the two motions of the drillstring."""
    out = loads.copy()
    for channel, k in scales.items():
        for column in CHANNEL_LOADS[channel]:
            x = out[column].to_numpy(float)
            out[column] = x.mean() + k * (x - x.mean())
    return out


def _record_var(members: list, weights, channel: str) -> float:
    """Variance of a member's log amplitude of ``channel`` from the finiteness of its record, from the
    halves of the members' runs (``"halves"``: log std of the first half minus the second's): the
    halves' variances are twice the whole run's, so their difference's variance over 4, taken about
    its weighted mean, as the start-up's decay makes the first half's the larger in every member
    alike (by 1.9 in log in WH-L's bending), and what every run shares is no noise; 0 for members
    without halves."""
    d = [m.get("halves", {}).get(channel) for m in members]
    if any(x is None for x in d):
        return 0.0
    d = np.asarray(d, float)
    return float(np.average((d - np.average(d, weights=weights)) ** 2, weights=weights) / 4.0)


def _parts(x, w, spread_w, record_var: float, record_ratio: float, error_var: float) -> dict:
    """The variances of a figure's log around the weighted median of ``x`` under ``w``, by what
    causes them (see :func:`ensemble_figures`); the members' record noise is part of their spread,
    so at most all of it."""
    spread = float(np.average((x - np.average(x, weights=spread_w)) ** 2, weights=spread_w))
    record_var = min(record_var, spread)
    n_eff = 1.0 / np.sum(np.asarray(w) ** 2)
    return {"fit": error_var, "unresolved": spread - record_var, "record": record_var * record_ratio,
            "median": 0.5 * np.pi * spread / n_eff}


def _band(median: float, parts: dict) -> dict:
    sd = float(np.sqrt(sum(parts.values())))
    return {"q05": float(np.exp(median - Z90 * sd)), "median": float(np.exp(median)),
            "q95": float(np.exp(median + Z90 * sd)), "sd": {k: float(np.sqrt(v)) for k, v in parts.items()}}


def ensemble_figures(members: list, weights, differences=None, record_ratio: float = 1.0,
                     section: dict | None = None) -> dict:
    """Per figure of :data:`FIGURES`, the weighted median and 5-95 % interval over ``members``
    (``{"median", "q05", "q95", "adjusted", "sd"}``, on the figure's logarithm).

    Load amplitudes: with the members' scaled ``differences`` from the measurement's statistics
    (:func:`scaled_differences`), each is moved to the measurement by :func:`regression_adjustment`
    where its guard finds that this helps (``"adjusted"``, with ``"shift"`` and ``"shift_se"``). The
    median is the weighted median of the chosen reading; the interval is that median -+
    :data:`Z90` sds of the normal whose variance sums what the few effective members leave out
    (``"sd"``, each part's sd in log):

    - ``fit``: the chosen reading's squared error at the measurement (:attr:`Adjustment.error_var`);
    - ``unresolved``: the spread of the members the statistics do not tell apart (the variance of
      the chosen reading under the regression's kernel, :func:`regression_kernel`, or the weights
      without differences), less their records' share: attractors and the posterior's parameters;
    - ``record``: the chaos of the rig's finite record: the members' record variance
      (:func:`_record_var`, from their halves under the same kernel, at most their spread) times
      ``record_ratio`` (the twin's run over the measurement's length; the variance of a std's log
      falls as the record's length);
    - ``median``: the weighted median's own sampling variance, ``pi / 2`` spread over the weights'
      effective members.

    Stress and life: over the members with a fatigue prognosis (of their loads scaled by their
    adjustments, :func:`load_scales`), the others' weights renormalised. With ``section`` (the
    nominal stress per unit of each amplitude, :func:`section_stresses`), their interval's parts are
    the amplitudes' propagated: the stress's log moves with each amplitude's by its share of the
    squared nominal stresses (a root-sum-square of the channels), the life's with the stress's by
    the slope of log life on log stress over those members (weighted least squares: the life curve
    as the members' load spectra meet it); their ``unresolved`` part is at least the members' own
    weighted scatter less the record's part, as the stress hangs on more than the three stds (the
    channels' phases, their peaks: SS-M's stresses scatter by 5 % where its amplitudes' propagated
    by 1 %). Without ``section``, or with fewer than three such members, the weighted 5 % and 95 %
    quantiles of their own values.
    """
    w = np.asarray(weights, float)
    z = None if differences is None else np.asarray(differences, float)
    adjustments = channel_adjustments(members, w, z)
    spread_w = w if z is None else regression_kernel(z)
    out, channel_parts = {}, {}
    for c in CHANNELS:
        v = np.log([m[c] for m in members])
        a = adjustments[c]
        x = a.values if a is not None and a.applied else v
        median = weighted_quantiles(x, w, [0.5])[0]
        channel_parts[c] = _parts(x, w, spread_w, _record_var(members, spread_w, c), record_ratio,
                                  0.0 if a is None else a.error_var)
        out[c] = {**_band(median, channel_parts[c]), "adjusted": bool(a is not None and a.applied),
                  "shift": None if a is None else a.shift, "shift_se": None if a is None else a.shift_se}
    have = np.array([m.get("min_life_s") is not None for m in members])
    if not have.any():
        raise ValueError("no member of the ensemble has its stress and life")
    wf = w[have] / w[have].sum()
    scaled = bool(any(m.get("load_scale") for m, h in zip(members, have) if h))
    stress = np.log([m["equivalent_stress_Pa"] for m, h in zip(members, have) if h])
    life = np.log([m["min_life_s"] for m, h in zip(members, have) if h])
    slope = _slope(stress, life, wf) if section is not None else None
    if slope is None:
        for f, x in zip(FATIGUE_FIGURES, (stress, life)):
            q = np.exp(weighted_quantiles(x, wf, [0.05, 0.5, 0.95]))
            out[f] = {"q05": float(q[0]), "median": float(q[1]), "q95": float(q[2]), "adjusted": scaled, "sd": None}
        return out
    nominal = {c: section[c] * out[c]["median"] for c in CHANNELS}
    share = {c: nominal[c] ** 2 / sum(s**2 for s in nominal.values()) for c in CHANNELS}
    stress_parts = {p: sum(share[c] ** 2 * channel_parts[c][p] for c in CHANNELS) for p in channel_parts[CHANNELS[0]]}
    life_parts = {p: slope**2 * v for p, v in stress_parts.items()}
    for x, parts in ((stress, stress_parts), (life, life_parts)):
        own = float(np.average((x - np.average(x, weights=wf)) ** 2, weights=wf))
        parts["unresolved"] = max(parts["unresolved"], own - parts["record"])
    out["equivalent_stress_Pa"] = {**_band(weighted_quantiles(stress, wf, [0.5])[0], stress_parts), "adjusted": scaled}
    out["min_life_s"] = {**_band(weighted_quantiles(life, wf, [0.5])[0], life_parts), "adjusted": scaled, "slope": slope}
    return out


def _slope(x, y, w) -> float | None:
    """Weighted least-squares slope of ``y`` on ``x``; None for fewer than three points or no spread in ``x``."""
    if len(x) < 3 or np.ptp(x) == 0:
        return None
    xm, ym = np.average(x, weights=w), np.average(y, weights=w)
    return float(np.sum(w * (x - xm) * (y - ym)) / np.sum(w * (x - xm) ** 2))


def section_stresses(string_diameter: float) -> dict:
    """Nominal stress per unit of each load amplitude in the string's solid section of diameter
    ``string_diameter`` [m]: axial ``4 / (pi d^2)`` [Pa/N], torsional ``16 / (pi d^3)`` and bending
    ``32 / (pi d^3)`` [Pa/(N.m)] (the beam formulas at the outer fibre)."""
    d = float(string_diameter)
    return {"Fz": 4.0 / (np.pi * d**2), "Mz": 16.0 / (np.pi * d**3), "bending": 32.0 / (np.pi * d**3)}


def ensemble_prognosis(members: list, observed: dict | None, scale: dict | None = None, **figures) -> dict:
    """The ensemble's prognosis: :func:`ensemble_weights` and, under them, :func:`ensemble_figures`
    (each member needs its :data:`FIGURES` and its ``"surface_statistics"``; ``figures`` are
    :func:`ensemble_figures`' options)."""
    weights = ensemble_weights(members, observed, scale)
    return {**weights, **ensemble_figures(members, weights["weights"], weights["differences"], **figures)}
