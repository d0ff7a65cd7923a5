"""Bit-joint load histories: the loads CSV of ``drilltwin simulate --loads`` or arrays in memory."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fmus.errors import InputError
from fmus.signals import LOAD_COLUMNS

#: Default rotary speed when neither --rotary-speed nor a measurement file gives one: 100 rpm.
DEFAULT_ROTARY_SPEED = 100.0 * 2.0 * np.pi / 60.0


def validate_history(time, loads) -> tuple[np.ndarray, np.ndarray]:
    """Check a load history and return it as float arrays.

    Parameters
    ----------
    time : array_like, shape (T,)
        Instants (s), strictly increasing.
    loads : array_like, shape (T, 6)
        ``Fx, Fy, Fz`` (N) and ``Mx, My, Mz`` (N.m), see :data:`fmus.signals.BIT_JOINT_LOADS`.

    Raises
    ------
    InputError
        Naming the problem: shape, NaN/inf (column and row), unsorted or duplicate time.
    """
    names = LOAD_COLUMNS[1:]
    t = np.asarray(time, dtype=float)
    x = np.asarray(loads, dtype=float)
    if t.ndim != 1 or x.ndim != 2 or x.shape != (t.size, len(names)):
        raise InputError(f"load history must be time (T,) and loads (T, 6); got {t.shape} and {x.shape}")
    if t.size < 2:
        raise InputError("load history needs at least two instants")
    for column, values in zip(LOAD_COLUMNS, (t, *x.T)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(f"load history column {column} has NaN or infinite values (first at row {bad[0]})")
    step = np.diff(t)
    if np.any(step == 0):
        row = int(np.flatnonzero(step == 0)[0]) + 1
        raise InputError(f"load history has a duplicate time {float(t[row])!r} s at row {row}")
    if np.any(step < 0):
        row = int(np.flatnonzero(step < 0)[0]) + 1
        raise InputError(f"load history time is not sorted: {float(t[row])!r} s at row {row} follows {float(t[row - 1])!r} s")
    return t, np.ascontiguousarray(x)


def _read_csv(path: Path, required: tuple[str, ...], what: str):
    import pandas as pd  # ~0.5 s, for reading files only: the library on arrays (fatigue.api) does without it

    try:
        frame = pd.read_csv(path)
    except FileNotFoundError:
        raise InputError(f"{what} file not found: {path}") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{what} file {path} is not a readable CSV: {exc}".splitlines()[0]) from None
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise InputError(f"{what} file {path} is missing column(s): {', '.join(missing)}")
    try:
        return {c: pd.to_numeric(frame[c], errors="raise").to_numpy(dtype=float) for c in required}
    except (ValueError, TypeError):
        bad = next(c for c in required if pd.to_numeric(frame[c], errors="coerce").isna().any()
                   and not frame[c].isna().all())
        raise InputError(f"{what} file {path}: column {bad} is not numeric") from None


def read_loads(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read and validate a loads CSV with columns ``time,Fx,Fy,Fz,Mx,My,Mz`` (SI units).

    Returns
    -------
    time : ndarray, shape (T,)
    loads : ndarray, shape (T, 6)
    """
    path = Path(path)
    columns = _read_csv(path, LOAD_COLUMNS, "loads")
    try:
        return validate_history(columns["time"], np.column_stack([columns[c] for c in LOAD_COLUMNS[1:]]))
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def mean_rotary_speed(path: str | Path) -> float:
    """Mean of the ``rotary_speed`` column (rad/s) of a surface-measurement CSV."""
    path = Path(path)
    columns = _read_csv(path, ("time", "rotary_speed"), "measurement")
    speed = columns["rotary_speed"]
    if not np.all(np.isfinite(speed)):
        raise InputError(f"measurement file {path}: rotary_speed has NaN or infinite values")
    mean = float(np.mean(np.abs(speed)))
    if not mean > 0:
        raise InputError(f"measurement file {path}: mean rotary speed is zero")
    return mean

