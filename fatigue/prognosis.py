"""Remaining fatigue life of the joint surface from a bit-joint load history.

For every evaluated surface node the stress history sigma(x, t) = sum_k S_k(x) L_k(t) goes through
the Code_Aster non-periodic critical-plane search (:class:`fatigue.critical_plane.PlaneSearch`).
The history is one load block: damage per block D, life 1/D blocks, block duration / D seconds.

Screening (optional, on by default) is conservative: every node gets an upper bound U >= D of its
damage, nodes are searched in decreasing order of U, and the search stops when the next bound is
below 1 % of the largest damage found, so that no skipped node can hold more than 1 % of the
maximum damage. The bound holds for any plane and any cycle of the R7.04.04 criteria:

* all deviators of the history lie in a ball of radius R (Frobenius) around the centre of their
  bounding box, so a shear change on any plane is at most Tresca <= |d dev|_F / sqrt(2) <= sqrt(2) R;
  the difference of two stresses of the history also lies in the box +-(hi - lo) of the stress
  components' ranges, so the shear change is at most the largest Tresca over that box's vertices
  (Tresca is convex); the smaller of the two bounds is used;
* normal stress <= largest principal stress <= p + sqrt(2/3) |dev|_F, and <= the largest principal
  stress over the vertices of the components' box (convex again); Dang Van's p exactly;
* cycles <= T/2 + 1;
* for UN_AXE, the total variation TV of the projected shear is at most sum_t Tresca(d sigma_t),
  and the rainflow cycles of a closed block share it (sum of ranges = TV / 2): with an endurance
  limit at most TV / (2 h_min) cycles can be damaging; with a life curve whose damage exponent
  m (1/N ~ s**m) is >= 1 everywhere, the damage is at most that of TV / (2 h_max) cycles of the
  largest possible amplitude (convexity), plus the normal-stress offset term.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from numba import get_num_threads, njit, prange
from tqdm import tqdm

from fatigue._minmax import fmax, fmin
from fatigue.critical_plane import PlaneSearch
from fatigue.criterion import Criterion, damage_law, equivalent_amplitude, half_range_reaching
from fatigue.curves import LifeCurve
from fatigue.fe import InfluenceModel
from fatigue.loads import DEFAULT_ROTARY_SPEED, validate_history
from fatigue.options import CriterionKind
from fmus.errors import InputError

#: Skipped nodes hold at most this fraction of the maximum damage.
SCREENING_FRACTION = 0.01


@dataclass(frozen=True)
class Prognosis:
    """Fatigue result over the evaluated nodes.

    Attributes
    ----------
    nodes : ndarray of int, shape (M,)
        Mesh node indices evaluated (or screened).
    damage : ndarray, shape (M,)
        Miner damage per load block; for screened nodes their upper bound.
    searched : ndarray of bool, shape (M,)
        True where the full critical-plane search ran.
    normal : ndarray, shape (M, 3)
        Critical-plane normal (NaN for screened nodes).
    equivalent_stress : ndarray, shape (M,)
        Largest equivalent amplitude on the critical plane (Pa; NaN for screened nodes).
    block_duration : float
        Duration of the load history (s).
    rotary_speed : float
        Rotary speed (rad/s) used for life in revolutions and hours.
    criterion : Criterion
    """

    nodes: np.ndarray
    damage: np.ndarray
    searched: np.ndarray
    normal: np.ndarray
    equivalent_stress: np.ndarray
    block_duration: float
    rotary_speed: float
    criterion: Criterion = field(repr=False)

    @property
    def life_blocks(self) -> np.ndarray:
        """Remaining life in load blocks, 1/D (inf where D = 0); a lower bound where screened."""
        with np.errstate(divide="ignore"):
            return np.where(self.damage > 0, 1.0 / self.damage, np.inf)

    @property
    def life_seconds(self) -> np.ndarray:
        return self.life_blocks * self.block_duration

    @property
    def life_hours(self) -> np.ndarray:
        return self.life_seconds / 3600.0

    @property
    def life_revolutions(self) -> np.ndarray:
        return self.life_seconds * self.rotary_speed / (2 * np.pi)

    @property
    def critical_index(self) -> int:
        """Position (in ``nodes``) of the shortest life; the most loaded node if all are infinite."""
        searched = np.flatnonzero(self.searched)
        d = self.damage[searched]
        if d.max() > 0:
            return int(searched[np.argmax(d)])
        return int(searched[np.nanargmax(self.equivalent_stress[searched])])


@njit(cache=True, nogil=True)
def _node_statistics(s, loads_t, dev, steps):
    """:func:`_history_statistics` of one node; ``dev`` (6, T) and ``steps`` (T,) are work space.

    Loops over time hold no reduction but vectorisable minima and maxima, except the running sum
    of the total variation, kept in sample order on its own.
    """
    t_len = loads_t.shape[1]
    l0, l1, l2, l3, l4, l5 = loads_t[0], loads_t[1], loads_t[2], loads_t[3], loads_t[4], loads_t[5]
    lo = np.empty(6)
    hi = np.empty(6)
    dlo = np.empty(6)
    dhi = np.empty(6)
    root2 = np.sqrt(2.0)
    top = -np.inf
    p_max = -np.inf
    for c in range(6):
        sc0, sc1, sc2, sc3, sc4, sc5 = s[c, 0], s[c, 1], s[c, 2], s[c, 3], s[c, 4], s[c, 5]
        lo_c = np.inf
        hi_c = -np.inf
        row = dev[c]
        for t in range(t_len):
            sig = 0.0 + sc0 * l0[t] + sc1 * l1[t] + sc2 * l2[t] + sc3 * l3[t] + sc4 * l4[t] + sc5 * l5[t]
            row[t] = sig
            lo_c = fmin(lo_c, sig)
            hi_c = fmax(hi_c, sig)
        lo[c] = lo_c
        hi[c] = hi_c
    # deviators in place, Voigt shear components weighted by sqrt 2 (Frobenius norm)
    d0, d1, d2, d3, d4, d5 = dev[0], dev[1], dev[2], dev[3], dev[4], dev[5]
    for t in range(t_len):
        p = (d0[t] + d1[t] + d2[t]) / 3.0
        a = d0[t] - p
        b = d1[t] - p
        c = d2[t] - p
        e = d3[t] * root2
        f = d4[t] * root2
        g = d5[t] * root2
        d0[t] = a
        d1[t] = b
        d2[t] = c
        d3[t] = e
        d4[t] = f
        d5[t] = g
        norm2 = 0.0 + a * a + b * b + c * c + e * e + f * f + g * g
        top = fmax(top, p + np.sqrt(2.0 / 3.0) * np.sqrt(norm2))
        p_max = fmax(p_max, p)
    for c in range(6):
        lo_c = np.inf
        hi_c = -np.inf
        row = dev[c]
        for t in range(t_len):
            lo_c = fmin(lo_c, row[t])
            hi_c = fmax(hi_c, row[t])
        dlo[c] = lo_c
        dhi[c] = hi_c
    centre = 0.5 * (dlo + dhi)
    c0, c1, c2, c3, c4, c5 = centre[0], centre[1], centre[2], centre[3], centre[4], centre[5]
    r2 = 0.0
    for t in range(t_len):
        dist2 = (0.0 + (d0[t] - c0) ** 2 + (d1[t] - c1) ** 2 + (d2[t] - c2) ** 2
                 + (d3[t] - c3) ** 2 + (d4[t] - c4) ** 2 + (d5[t] - c5) ** 2)
        r2 = fmax(r2, dist2)
    for t in range(1, t_len):
        step2 = (0.0 + (d0[t] - d0[t - 1]) ** 2 + (d1[t] - d1[t - 1]) ** 2 + (d2[t] - d2[t - 1]) ** 2
                 + (d3[t] - d3[t - 1]) ** 2 + (d4[t] - d4[t - 1]) ** 2 + (d5[t] - d5[t - 1]) ** 2)
        steps[t] = np.sqrt(step2)
    tv = 0.0
    for t in range(1, t_len):
        tv += steps[t]
    return lo, hi, np.sqrt(r2), top, p_max, tv / np.sqrt(2.0)


@njit(cache=True, nogil=True, parallel=True)
def _history_statistics(influence, loads_t):
    """Per node, from its stress history: what the damage bounds need (module docstring).

    Parameters
    ----------
    influence : ndarray, shape (M, 6, 6)
        Influence tensors of the nodes.
    loads_t : ndarray, shape (6, T)
        Load history, one load per row.

    Returns
    -------
    box : ndarray, shape (M, 2, 6)
        Smallest and largest value of each Voigt stress component over the history.
    radius, principal, pressure, variation : ndarray, shape (M,)
        Radius R of the ball around the centre of the deviators' bounding box (Frobenius, Voigt
        shear components weighted by sqrt 2) that holds every deviator; max_t p + sqrt(2/3)
        |dev|_F; max_t p; sum_t |dev(d sigma_t)|_F / sqrt(2).
    """
    m = influence.shape[0]
    t_len = loads_t.shape[1]
    box = np.empty((m, 2, 6))
    radius = np.empty(m)
    principal = np.empty(m)
    pressure = np.empty(m)
    variation = np.empty(m)
    # one work array per chunk of nodes, not per node
    n_chunks = min(m, 64)
    for chunk in prange(n_chunks):
        dev = np.empty((6, t_len))
        steps = np.empty(t_len)
        for i in range(chunk * m // n_chunks, (chunk + 1) * m // n_chunks):
            lo, hi, radius[i], principal[i], pressure[i], variation[i] = _node_statistics(
                influence[i], loads_t, dev, steps)
            box[i, 0] = lo
            box[i, 1] = hi
    return box, radius, principal, pressure, variation


_SIGNS = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T  # (64, 6)
_I, _J = [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]


def _box_vertex_eigenvalues(centre, half):
    """Eigenvalues (ascending) of the 64 tensors centre +- half (Voigt), shape (M, 64, 3)."""
    voigt = centre[:, None, :] + _SIGNS[None] * half[:, None, :]
    full = np.zeros(voigt.shape[:2] + (3, 3))
    full[..., _I, _J] = voigt
    full[..., _J, _I] = voigt
    return np.linalg.eigvalsh(full)


def damage_bounds(model: InfluenceModel, nodes, loads: np.ndarray, criterion: Criterion,
                  curve: LifeCurve) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds of the damage and of the equivalent amplitude at nodes (module docstring).

    Returns
    -------
    damage_bound, amplitude_bound : ndarray, shape (len(nodes),)
    """
    nodes = np.asarray(nodes)
    box, radius, principal, pressure, variation = _history_statistics(
        np.ascontiguousarray(model.influence[nodes]), np.ascontiguousarray(loads.T))
    lo, hi = box[:, 0], box[:, 1]
    # Tresca and the largest principal stress are convex: over a box their maximum sits at one of
    # its vertices. sigma(t1) - sigma(t2) lies in the box +-(hi - lo), sigma(t) in [lo, hi].
    diff = _box_vertex_eigenvalues(np.zeros_like(lo), hi - lo)
    # (1 + 1e-9): eigenvalue round-off must not undercut a bound that is attained (uniaxial paths)
    tresca = 0.5 * (diff[..., 2] - diff[..., 0]).max(axis=1) * (1 + 1e-9)
    largest = _box_vertex_eigenvalues(0.5 * (lo + hi), 0.5 * (hi - lo))[..., 2].max(axis=1)
    largest += 1e-9 * np.abs(largest)
    if criterion.kind == CriterionKind.DANG_VAN_MODI_AV:
        normal = np.maximum(pressure, 0.0)
    else:
        # sigma_n <= largest principal stress <= p + sqrt(2/3) |dev|_F, and <= its box maximum
        normal = np.maximum(np.minimum(principal, largest), 0.0)
    scale = criterion.coef_preecrou * criterion.shear_scale
    # |tau(t1) - tau(t2)| <= Tresca(sigma1 - sigma2) <= min(sqrt(2) R, box-vertex Tresca);
    # half range <= half of that (UN_AXE, projection on a line) or 1/sqrt(2) of it (DEUX_AXES,
    # distance to the centre of the shear path's box, whose sides are at most that Tresca)
    shear_change = np.minimum(np.sqrt(2) * radius, tresca)
    h_max = scale * shear_change * (0.5 if criterion.projection == "UN_AXE" else 1 / np.sqrt(2))
    law = damage_law(criterion, curve)
    amplitude = equivalent_amplitude(law, h_max, normal)
    offset = equivalent_amplitude(law, np.zeros(len(nodes)), normal)
    n_max = loads.shape[0] / 2 + 1
    bound = n_max / curve.cycles_to_failure(amplitude)
    if criterion.projection != "UN_AXE":
        return bound, amplitude
    # UN_AXE: the projected shear is a linear image of the stress, so its total variation is at
    # most sum_t Tresca(d sigma_t), and the half ranges of the cycles sum to at most half of it
    half_range_sum = scale * variation / 2
    exponent = law.exponent
    with np.errstate(divide="ignore", invalid="ignore"):
        if exponent >= 1:
            # 1/N(s) <= g(s) = (1/N(s_b)) (s/s_b)**p, convex with p >= 1, so that small cycles
            # cost no more per unit of range than the largest possible one
            top = 1.0 / curve.cycles_to_failure(amplitude)
            g_offset = np.where(offset > 0, top * (offset / amplitude) ** exponent, 0.0)
            by_variation = n_max * g_offset + (top - g_offset) * np.where(h_max > 0, half_range_sum / h_max, 0.0)
            bound = np.minimum(bound, np.nan_to_num(by_variation, nan=np.inf))
        if curve.infinite_below:
            # a damaging cycle reaches the endurance limit, hence a half range of at least h_min
            h_min = half_range_reaching(law, curve.amplitudes[0], normal)
            cycles = np.where(h_min > 0, np.floor(half_range_sum / h_min) + 1, n_max)
            bound = np.minimum(bound, np.minimum(cycles, n_max) / curve.cycles_to_failure(amplitude))
    return bound, amplitude


def prognose(time, loads, model: InfluenceModel, criterion: Criterion, curve: LifeCurve,
             rotary_speed: float = DEFAULT_ROTARY_SPEED, nodes=None, screening: bool = True,
             report_nodes: int = 8, progress: bool = False) -> Prognosis:
    """Fatigue damage and life over the joint surface.

    Parameters
    ----------
    time : array_like, shape (T,)
        Instants (s).
    loads : array_like, shape (T, 6)
        Bit-joint loads (N, N.m), order :data:`fatigue.fe.LOAD_NAMES`.
    model : InfluenceModel
    criterion, curve : Criterion, LifeCurve
        See :meth:`fatigue.materials.Material.criterion`.
    rotary_speed : float
        Rad/s, for the life in revolutions and hours (default 100 rpm).
    nodes : array_like of int, optional
        Nodes to evaluate; default the model's evaluation nodes (surface away from the ends).
    screening : bool
        Skip nodes whose damage bound is below 1 % of the largest damage found.
    report_nodes : int
        When no node can be damaged (all bounds 0), the nodes with the largest amplitude bound
        still searched, to report the most loaded plane.
    progress : bool
        Show a progress bar.
    """
    t, x = validate_history(time, loads)
    if not (np.isfinite(rotary_speed) and rotary_speed > 0):
        raise InputError(f"rotary speed must be positive (rad/s), got {rotary_speed}")
    nodes = model.evaluation_nodes if nodes is None else np.asarray(nodes, dtype=np.int64)
    bound, amplitude_bound = damage_bounds(model, nodes, x, criterion, curve)
    if screening:
        # bound 0: every cycle is below the endurance limit, damage exactly 0
        order = [k for k in np.argsort(-bound, kind="stable") if bound[k] > 0]
    else:
        order = list(range(len(nodes)))
    search = PlaneSearch(criterion, curve)
    damage = bound.copy()
    searched = np.zeros(len(nodes), dtype=bool)
    normal = np.full((len(nodes), 3), np.nan)
    seq = np.full(len(nodes), np.nan)
    influence = model.influence
    loads_t = np.ascontiguousarray(x.T)

    def search_node(k):
        # the kernels release the GIL: nodes run in parallel threads
        return search.search_components(np.ascontiguousarray(influence[nodes[k]] @ loads_t))

    def store(k, result):
        damage[k], normal[k], seq[k], searched[k] = result.damage, result.normal, result.equivalent_stress, True

    workers = max(1, get_num_threads())
    # batches in decreasing order of the bound; the stop test before each batch keeps the
    # screening guarantee (searching a few nodes more than needed is harmless)
    batch = 4 * workers
    batches = [order[start:start + batch] for start in range(0, len(order), batch)]
    d_max = 0.0
    with ThreadPoolExecutor(max_workers=workers) as pool, \
            tqdm(total=len(order), desc="critical-plane search", unit="node", disable=not progress) as bar:
        # the next batch is already submitted while one is awaited, so that no thread idles at
        # the end of a batch; it is discarded if the stop test (which needs every earlier
        # result) says so
        in_flight = deque()
        for b, part in enumerate(batches):
            for ahead in batches[b + len(in_flight):b + 2]:
                in_flight.append([pool.submit(search_node, k) for k in ahead])
            futures = in_flight.popleft()
            if screening and bound[part[0]] < SCREENING_FRACTION * d_max:
                for f in futures + [f for later in in_flight for f in later]:
                    f.cancel()
                # the bar ends full: the nodes left are done, proved below 1 % of the maximum damage
                bar.set_postfix_str(f"{len(order) - bar.n} screened out", refresh=False)
                bar.update(len(order) - bar.n)
                break
            for k, f in zip(part, futures):
                store(k, f.result())
                d_max = max(d_max, damage[k])
            bar.update(len(part))
        if d_max == 0.0:
            # no damage anywhere: still search the most loaded nodes to report their critical plane
            rest = [k for k in np.argsort(-amplitude_bound, kind="stable")[:report_nodes] if not searched[k]]
            for k, result in zip(rest, pool.map(search_node, rest)):
                store(k, result)
    return Prognosis(nodes, damage, searched, normal, seq, float(t[-1] - t[0]), float(rotary_speed), criterion)
