"""A smoothed condition timeline across windows: Viterbi decoding over conditions.

Each window gives a posterior over the trained classes (or is rejected as ``UNKNOWN``).  Conditions
change rarely compared with the hop between windows, so the timeline is the most likely sequence
of conditions under a Markov chain that stays in its condition with probability
``exp(-hop / mean_dwell)`` per hop and otherwise moves to any other condition with equal chance.
A transition is dated half-way between the centres of the last window of one condition and the
first of the next.

Two kinds of rejected window are told apart.  A sensor fault makes the condition unknown whatever
the neighbours say, so those windows are decoded towards ``UNKNOWN``.  A window the models find
unlikely is either an untrained condition or a window straddling a change of condition (half one
condition, half the next); a change produces at most about ``window / hop`` such windows in a row.
A longer stretch is ``UNKNOWN``, and so is one with no valid window beside it; a shorter one next
to a valid window carries no evidence of its own (mixed windows score badly under every model) and
is split at its middle between the conditions on either side, the middle window being the one
centred on the change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from classifiers.labels import UNKNOWN

#: Emission probability of a condition a window rules out (an UNKNOWN window for a class, a valid
#: window for UNKNOWN): small but not zero, so one odd window can be smoothed over.
RULED_OUT = 1e-3


@dataclass(frozen=True)
class Segment:
    """A stretch of the recording in one condition, times in s."""

    start_s: float
    end_s: float
    label: str


def viterbi(log_emission: np.ndarray, log_transition: np.ndarray) -> np.ndarray:
    """Most likely state sequence of a Markov chain with a uniform initial distribution.

    Parameters
    ----------
    log_emission : numpy.ndarray, shape (n_steps, n_states)
    log_transition : numpy.ndarray, shape (n_states, n_states)
        ``log P(state j at k+1 | state i at k)`` in row i, column j.

    Returns
    -------
    numpy.ndarray of int, shape (n_steps,)
    """
    n_steps, n_states = log_emission.shape
    score = log_emission[0] - np.log(n_states)
    back = np.zeros((n_steps, n_states), dtype=int)
    for k in range(1, n_steps):
        candidates = score[:, None] + log_transition
        back[k] = candidates.argmax(axis=0)
        score = candidates.max(axis=0) + log_emission[k]
    path = np.empty(n_steps, dtype=int)
    path[-1] = int(score.argmax())
    for k in range(n_steps - 1, 0, -1):
        path[k - 1] = back[k, path[k]]
    return path


def _stretches(flags: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[a, b)`` of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], flags.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def condition_timeline(
    log_posterior: np.ndarray,
    faulty: np.ndarray,
    unlikely: np.ndarray,
    classes: tuple[str, ...],
    start_s: np.ndarray,
    window_s: float,
    mean_dwell_s: float = 30.0,
) -> list[Segment]:
    """Smoothed sequence of conditions over consecutive windows.

    Parameters
    ----------
    log_posterior : numpy.ndarray, shape (n_windows, n_classes)
        Calibrated log posteriors of each window.
    faulty : numpy.ndarray of bool, shape (n_windows,)
        Windows rejected by the sensor-sanity checks.
    unlikely : numpy.ndarray of bool, shape (n_windows,)
        Windows rejected for a low likelihood.
    classes : tuple of str
        Class names, column order of ``log_posterior``.
    start_s : numpy.ndarray, shape (n_windows,)
        Start time of each window (s), increasing by a constant hop.
    window_s : float
        Window length (s).
    mean_dwell_s : float
        Expected time spent in one condition (s).

    Returns
    -------
    list of Segment
        Consecutive segments covering ``start_s[0]`` to ``start_s[-1] + window_s``.
    """
    log_posterior = np.asarray(log_posterior, dtype=float)
    start_s = np.asarray(start_s, dtype=float)
    n_windows, n_classes = log_posterior.shape
    if n_windows == 0:
        return []
    if mean_dwell_s <= 0:
        raise ValueError(f"mean_dwell_s must be positive, got {mean_dwell_s!r}")
    states = tuple(classes) + (UNKNOWN,)
    n_states = len(states)
    hop = float(np.median(np.diff(start_s))) if n_windows > 1 else window_s
    stay = np.exp(-hop / mean_dwell_s)
    log_transition = np.full((n_states, n_states), np.log((1 - stay) / (n_states - 1)))
    np.fill_diagonal(log_transition, np.log(stay))
    emission = np.empty((n_windows, n_states))
    emission[:, :n_classes] = log_posterior
    emission[:, n_classes] = np.log(RULED_OUT)
    faulty = np.asarray(faulty, dtype=bool)
    unlikely = np.asarray(unlikely, dtype=bool)
    longest_change = int(np.ceil(window_s / hop)) + 1
    valid = ~(faulty | unlikely)
    stretches = _stretches(unlikely)
    # A change lies between conditions: a short stretch with no valid window beside it (a recording
    # every window of which is rejected) has no condition to take and is UNKNOWN like a long one.
    changes = [(a, b) for a, b in stretches
               if b - a <= longest_change and ((a > 0 and valid[a - 1]) or (b < n_windows and valid[b]))]
    faulty = faulty.copy()
    for a, b in stretches:
        if (a, b) not in changes:
            faulty[a:b] = True
    emission[faulty, :n_classes] = np.log(RULED_OUT) + log_posterior[faulty]
    emission[faulty, n_classes] = 0.0
    for a, b in changes:
        # Straddling windows score badly under every model: their posteriors say nothing.
        emission[a:b] = 0.0
    path = viterbi(emission, log_transition)
    for a, b in changes:
        # The window half-way through the stretch is the one centred on the change.
        before = path[a - 1] if a > 0 else path[min(b, n_windows - 1)]
        after = path[b] if b < n_windows else before
        middle = (a + b) // 2
        path[a:middle] = before
        path[middle:b] = after
    centres = start_s + window_s / 2
    segments = []
    begin = float(start_s[0])
    for k in range(1, n_windows + 1):
        if k == n_windows or path[k] != path[k - 1]:
            end = float(start_s[-1] + window_s) if k == n_windows else float((centres[k - 1] + centres[k]) / 2)
            segments.append(Segment(begin, end, states[path[k - 1]]))
            begin = end
    return segments
