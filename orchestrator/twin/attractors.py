"""Which of the twin's ensemble members move like the rig: weights from the surface statistics.

The drillstring's motion has coexisting attractors: one rig started from two initial states (cam
phase, lateral offset) can settle into motions whose bit-joint loads differ by a factor of two,
for as long as it runs. A calibration of statistics estimates the rig's parameters, not its initial
state, so the twin runs an ensemble (posterior draws, each from an initial state of its own) and
weights each member by how close its surface statistics come to the measurement's, as ABC does
(Beaumont, Zhang and Balding 2002, kernel-weighted rejection): on the distance the calibration
uses (each statistic's difference over its scale, :func:`orchestrator.calibration.statistics.scales`).
Its prognosis is the weighted median and 5-95 % interval over the members.
"""

from __future__ import annotations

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


def load_figures(loads) -> dict:
    """Std of Fz, Mz and the bending moment |(Mx, My)| of ``loads`` (after the start-up) [N, N.m, N.m]."""
    bending = np.hypot(loads["Mx"].to_numpy(float), loads["My"].to_numpy(float))
    return {"Fz": float(np.std(loads["Fz"], ddof=1)), "Mz": float(np.std(loads["Mz"], ddof=1)),
            "bending": float(np.std(bending, ddof=1))}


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


def regression_adjusted(log_values, differences) -> np.ndarray | None:
    """``log_values`` (one per member) moved to the measurement's statistics by the local-linear
    regression adjustment of Beaumont, Zhang and Balding (2002): the fit's value at the measurement
    plus each member's residual, ``log v - beta . z``, with ``beta`` the weighted ridge regression of
    ``log v`` on the scaled differences ``z`` (:func:`scaled_differences`) under a kernel keeping
    :data:`REGRESSION_SHARE` of the members, its penalty chosen by generalised cross-validation
    (scikit-learn's ``RidgeCV``). The residuals are the leave-one-out ones (``r / (1 - h)``, ``h``
    the fit's leverage): in-sample residuals of a fit with many statistics understate the scatter,
    and the interval with them. None for an ensemble with fewer than
    :data:`REGRESSION_MEMBERS_PER_STATISTIC` members per statistic.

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
    w = len(v) * member_weights(z, np.zeros(z.shape[1]), np.ones(z.shape[1]), kept_share=REGRESSION_SHARE,
                                kept_most=np.inf)
    fit = RidgeCV(alphas=np.logspace(-3, 3, 25)).fit(z, v, sample_weight=w)
    centred = z - np.average(z, axis=0, weights=w)
    gram = centred.T @ (w[:, None] * centred) + fit.alpha_ * np.eye(z.shape[1])
    leverage = w * (1.0 / w.sum() + np.einsum("ij,ij->i", centred, np.linalg.solve(gram, centred.T).T))
    residual = (v - fit.predict(z)) / np.maximum(1.0 - leverage, 1e-3)
    return fit.intercept_ + residual


def carrying(weights, share: float = CARRIED, most: int = MAX_PROGNOSED) -> list[int]:
    """Indices of the heaviest members that together hold ``share`` of ``weights`` (at most ``most``
    of them), heaviest first: the ones worth a fatigue prognosis."""
    w = np.asarray(weights, float)
    order = np.argsort(-w, kind="stable")
    n = int(np.searchsorted(np.cumsum(w[order]) / w.sum(), share - 1e-12)) + 1
    return order[: min(n, most, len(w))].tolist()


def ensemble_figures(members: list, weights, differences=None) -> dict:
    """Per figure of :data:`FIGURES`, the weighted median and 5-95 % interval over ``members``
    (``{"median", "q05", "q95"}``, taken on the figure's logarithm, and ``"adjusted"``).

    With the members' scaled ``differences`` from the measurement's statistics
    (:func:`scaled_differences`), each load amplitude is first moved to the measurement by
    :func:`regression_adjusted` (``"adjusted": True``). A member whose stress and life are None (no
    fatigue prognosis: it was not among the :func:`carrying` ones) counts in the load amplitudes
    only, the others' weights renormalised for the rest; those are taken as they are, as the few
    members with a fatigue prognosis are too few for a regression on the statistics.
    """
    w = np.asarray(weights, float)
    out = {}
    for f in FIGURES:
        have = np.array([m.get(f) is not None for m in members])
        if not have.any():
            raise ValueError(f"no member of the ensemble has its {f}")
        v = np.log(np.array([m[f] for m, h in zip(members, have) if h], float))
        adjusted = None
        if differences is not None and have.all() and f not in FATIGUE_FIGURES:
            adjusted = regression_adjusted(v, differences)
        q = weighted_quantiles(v if adjusted is None else adjusted, w[have], [0.05, 0.5, 0.95])
        q = np.exp(q)
        out[f] = {"q05": float(q[0]), "median": float(q[1]), "q95": float(q[2]), "adjusted": adjusted is not None}
    return out


def ensemble_prognosis(members: list, observed: dict | None, scale: dict | None = None) -> dict:
    """The ensemble's prognosis: :func:`ensemble_weights` and, under them, :func:`ensemble_figures`
    (each member needs its :data:`FIGURES` and its ``"surface_statistics"``)."""
    weights = ensemble_weights(members, observed, scale)
    return {**weights, **ensemble_figures(members, weights["weights"], weights["differences"])}
