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


#: Share of the ensemble the weights keep as effective members, at least (Kish's ``1 / sum w^2``).
KEPT_SHARE = 0.25


def member_weights(simulated, observed, scale, kept_share: float = KEPT_SHARE) -> np.ndarray:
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
        Least effective share of the members the weights keep.

    The kernel is Gaussian in the chi-square ``D2 = sum(((y - observed) / scale) ** 2)``, tempered:
    ``w ~ exp(-D2 / (2 tau))`` with the smallest ``tau >= 1`` that keeps ``kept_share`` of the members
    effective (the tolerance chosen by the effective sample size, as in Del Moral, Doucet and Jasra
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
        return 1.0 / np.sum(weights(log_tau) ** 2) / len(d2)

    if effective(0.0) >= kept_share:
        return weights(0.0)
    lo, hi = 0.0, np.log(max(d2.max(), 1.0)) + 10.0  # at hi every weight is within 1e-4 of uniform
    for _ in range(60):  # bisection: the effective share grows with tau
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if effective(mid) >= kept_share else (mid, hi)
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


def member_figures(loads, life: dict) -> dict:
    """A member's :data:`FIGURES`: std of Fz, Mz and the bending moment |(Mx, My)| of ``loads`` (after
    the start-up), and the stress and life of its fatigue prognosis ``life``."""
    bending = np.hypot(loads["Mx"].to_numpy(float), loads["My"].to_numpy(float))
    return {"Fz": float(np.std(loads["Fz"], ddof=1)), "Mz": float(np.std(loads["Mz"], ddof=1)),
            "bending": float(np.std(bending, ddof=1)), "equivalent_stress_Pa": float(life["equivalent_stress_Pa"]),
            "min_life_s": float(life["min_life_s"])}


def ensemble_prognosis(members: list, observed: dict | None, scale: dict | None = None) -> dict:
    """The ensemble's prognosis: per figure the weighted median and 5-95 % interval over ``members``.

    Parameters
    ----------
    members : list of dict
        Each member's :data:`FIGURES` and its ``"surface_statistics"`` (``{name: value}``, or None
        when its run was too short for them).
    observed : dict or None
        The measurement's surface statistics; None weighs every member alike.
    scale : dict or None
        Scale of each statistic's distance, ``{name: scale}`` (the calibration's); None takes the
        members' own spread over the statistics' floors
        (:func:`orchestrator.calibration.statistics.scales`).

    Returns
    -------
    dict
        ``{figure: {"median", "q05", "q95"}}`` for each of :data:`FIGURES` (the life's quantiles on its
        logarithm, as it spans decades), ``"weights"``, ``"effective_members"`` (Kish's
        ``1 / sum w^2``), ``"distances"`` (each member's rms scaled distance, None unweighted) and
        ``"weighted"``.
    """
    from orchestrator.calibration.statistics import STATISTICS, scales

    n = len(members)
    if n == 0:
        raise ValueError("an ensemble prognosis needs members")
    stats = [m.get("surface_statistics") for m in members]
    weighted = observed is not None and all(s is not None for s in stats)
    distances = None
    if weighted:
        table = tuple(s for s in STATISTICS if s.name in observed)
        names = [s.name for s in table]
        y = np.array([[s[k] for k in names] for s in stats])
        obs = np.array([observed[k] for k in names])
        if scale is None:
            spread = y.std(axis=0, ddof=1) if n > 1 else np.zeros(len(names))
            sigma = scales(table, spread, np.median(y, axis=0))
        else:
            sigma = np.array([scale[k] for k in names])
        w = member_weights(y, obs, sigma)
        distances = np.sqrt(np.mean(((y - obs) / sigma) ** 2, axis=1)).tolist()
    else:
        w = np.full(n, 1.0 / n)
    out = {"weighted": weighted, "weights": w.tolist(), "effective_members": float(1.0 / np.sum(w**2)),
           "distances": distances}
    for f in FIGURES:
        v = np.array([m[f] for m in members], float)
        log = f == "min_life_s"
        q = weighted_quantiles(np.log(v) if log else v, w, [0.05, 0.5, 0.95])
        q = np.exp(q) if log else q
        out[f] = {"q05": float(q[0]), "median": float(q[1]), "q95": float(q[2])}
    return out
