"""Reading and checking surface-measurement tables and training-set manifests.

A measurement table has exactly the columns :data:`fmus.signals.MEASUREMENT_COLUMNS`, SI units, and
a uniform time step; it may lack the channels of :data:`OPTIONAL_CHANNELS` (the lateral
accelerometer), which come back as NaN columns for the classifier to marginalise.  Every check here raises :class:`fmus.errors.InputError` with a one-line
message naming the file, the column and the row, so the CLI can print it and exit with code 2.

Sampling tolerance: let ``h`` be the median time step.  Steps within ``UNIFORM_RTOL * h`` of ``h``
are rounding noise and accepted as they are; steps within ``RESAMPLE_RTOL * h`` are jitter, and the
table is resampled onto the grid ``t0 + k h`` by linear interpolation with a warning; a larger
deviation (a dropped sample, a pause) is an error.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from fmus.errors import InputError
from fmus.signals import MEASUREMENT_COLUMNS, MEASUREMENTS, TIME

from classifiers.labels import check_label

log = logging.getLogger(__name__)

#: Relative step deviation below which sampling counts as uniform (float rounding of time stamps).
UNIFORM_RTOL = 1e-6
#: Relative step deviation up to which jittered sampling is resampled (with a warning).
RESAMPLE_RTOL = 0.10

#: Channel names in feature order (after ``time``), taken from the one signal table.
CHANNELS: tuple[str, ...] = tuple(s.name for s in MEASUREMENTS)
#: Unit of every channel.
UNITS: dict[str, str] = {s.name: s.unit for s in MEASUREMENTS}
#: Channels a measurement may lack: the paper's rig had no lateral accelerometer.  A missing one
#: comes back as a column of NaN, which the classifier marginalises.
OPTIONAL_CHANNELS: tuple[str, ...] = ("lateral_acceleration",)

#: Manifest columns the classifier needs; any other column is tolerated and ignored.
MANIFEST_COLUMNS = ("run_id", "scenario", "seed", "status", "label", "label_ok", "file")


def _row_name(source: str, index: int) -> str:
    # CSV users open the file in an editor: give the line number (header is line 1).
    if source.lower().endswith(".csv"):
        return f"line {index + 2}"
    return f"row {index}"


def _not_a_number(value: object) -> str:
    """What is wrong with a cell, shown as the user wrote it (a text cell is never passed to float)."""
    if isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
        return f"value {float(value)!r} is not a finite number"
    return f"value {str(value)!r} is not a number"


def read_table(path: Path) -> pd.DataFrame:
    """Read a CSV or Parquet file into a DataFrame, raising InputError if it cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        if path.suffix.lower() == ".parquet":
            return pd.read_parquet(path)
        if path.suffix.lower() == ".csv":
            return pd.read_csv(path)
    except (ValueError, OSError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: cannot be read as {path.suffix[1:]}: {exc}".splitlines()[0]) from exc
    raise InputError(f"{path}: unsupported file type {path.suffix!r} (expected .csv or .parquet)")


def check_measurements(df: pd.DataFrame, source: str = "input") -> pd.DataFrame:
    """Check a measurement table and return it with a uniform time step.

    Parameters
    ----------
    df : pandas.DataFrame, shape (n_samples, 5)
        Columns :data:`fmus.signals.MEASUREMENT_COLUMNS` (time in s, motor current in A,
        accelerations in m/s2, rotary speed in rad/s).
    source : str
        Name used in error messages (usually the file path).

    Returns
    -------
    pandas.DataFrame, shape (n_samples', 5)
        Float64 columns in :data:`MEASUREMENT_COLUMNS` order, time strictly increasing with a
        uniform step (resampled if the input was slightly jittered, see the module docstring); a
        channel of :data:`OPTIONAL_CHANNELS` the input lacks is all NaN.

    Raises
    ------
    InputError
        Missing, misnamed or non-numeric columns; NaN or infinite values; time not strictly
        increasing; sampling irregular beyond ``RESAMPLE_RTOL``; fewer than two samples.
    """
    columns = [str(c) for c in df.columns]
    # An optional channel is absent when the table lacks it or holds it as all NaN (a checked table).
    absent = [c for c in OPTIONAL_CHANNELS if c not in columns or df[c].isna().all()]
    missing = [c for c in MEASUREMENT_COLUMNS if c not in columns and c not in absent]
    extra = [c for c in columns if c not in MEASUREMENT_COLUMNS]
    if missing:
        hint = f" (found unexpected column {extra[0]!r})" if extra else ""
        raise InputError(f"{source}: missing column {missing[0]!r}{hint}; expected columns {','.join(MEASUREMENT_COLUMNS)}")
    if extra:
        raise InputError(f"{source}: unexpected column {extra[0]!r}; expected columns {','.join(MEASUREMENT_COLUMNS)}")
    if len(df) < 2:
        raise InputError(f"{source}: {len(df)} sample(s); a measurement needs at least two")
    values = {}
    for name in MEASUREMENT_COLUMNS:
        if name in absent:
            values[name] = np.full(len(df), np.nan)
            continue
        col = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(col)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"{source}: column {name!r} {_row_name(source, i)}: {_not_a_number(df[name].iloc[i])}")
        values[name] = col
    time = values[TIME.name]
    step = np.diff(time)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        raise InputError(
            f"{source}: column 'time' {_row_name(source, i)}: time {float(time[i])!r} does not increase "
            f"(previous {float(time[i - 1])!r})"
        )
    h = float(np.median(step))
    deviation = np.abs(step - h) / h
    worst = int(np.argmax(deviation))
    out = pd.DataFrame(values, columns=list(MEASUREMENT_COLUMNS))
    if deviation[worst] <= UNIFORM_RTOL:
        return out
    if deviation[worst] > RESAMPLE_RTOL:
        raise InputError(
            f"{source}: column 'time' {_row_name(source, worst + 1)}: step {step[worst]:.6g} s differs by "
            f"{100 * deviation[worst]:.1f} % from the median step {h:.6g} s (tolerance {100 * RESAMPLE_RTOL:.0f} %)"
        )
    log.warning(
        "%s: sampling jitter up to %.2f %% of the %.6g s step; resampled onto a uniform grid",
        source, 100 * deviation[worst], h,
    )
    n = int(np.floor((time[-1] - time[0]) / h + 1e-9)) + 1
    grid = time[0] + h * np.arange(n)
    resampled = {TIME.name: grid}
    for name in CHANNELS:
        resampled[name] = np.interp(grid, time, values[name])
    return pd.DataFrame(resampled, columns=list(MEASUREMENT_COLUMNS))


def drop_settle(df: pd.DataFrame, settle: float) -> pd.DataFrame:
    """The part of a checked measurement table from ``settle`` seconds after its first sample on.

    Every generated run starts at motor start-up; its scenario's ``settle`` time (the start-up
    transient its downhole-truth label leaves out) is dropped the same way from training and
    evaluation windows, so both see the condition the label describes.
    """
    if not (np.isfinite(settle) and settle >= 0):
        raise InputError(f"settling time must be a non-negative number of seconds, got {settle!r}")
    if settle == 0:
        return df
    time = df[TIME.name].to_numpy()
    # Half a step of tolerance: settle 2.0 on a 1 ms grid keeps the sample at 2.000 s.
    step = (time[-1] - time[0]) / max(1, len(time) - 1)
    keep = time >= time[0] + settle - 0.5 * step
    return df.loc[keep].reset_index(drop=True)


def read_measurements(path: Path) -> pd.DataFrame:
    """Read and check a measurement CSV or Parquet file (see :func:`check_measurements`)."""
    return check_measurements(read_table(path), str(path))


def sample_rate(df: pd.DataFrame) -> float:
    """Sample rate in Hz of a checked measurement table (uniform step)."""
    time = df[TIME.name].to_numpy()
    return (len(time) - 1) / (time[-1] - time[0])


def _as_bool(value: object, where: str) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    text = str(value).strip().lower()
    if text in {"true", "1", "yes"}:
        return True
    if text in {"false", "0", "no"}:
        return False
    raise InputError(f"{where}: label_ok value {value!r} is not true/false")


def read_manifest(directory: Path, settle_of=None) -> pd.DataFrame:
    """Read a training-set manifest and return its usable runs.

    Parameters
    ----------
    directory : Path
        Training-set directory holding ``manifest.csv`` and the run files it names.
    settle_of : callable, optional
        Scenario name -> its settling time (s), for a manifest without a ``settle`` column (the
        drilltwin command passes the scenario library's); without it such runs settle at 0.

    Returns
    -------
    pandas.DataFrame
        One row per run with ``status == 'ok'``: the columns of :data:`MANIFEST_COLUMNS`, with
        ``label_ok`` as bool, ``path`` the absolute path of the run's data file and ``settle``
        the start-up time (s) its label leaves out: the manifest's ``settle`` column, or for a set
        written before it had one, ``settle_of(scenario)``.  Rows whose status is not ``ok`` are
        skipped (and counted in a log message).

    Raises
    ------
    InputError
        No manifest, a missing column, an unknown label, a missing run file, no usable run.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"{directory}: {'is a file, not' if directory.exists() else 'no such'} training-set folder "
                         "(a folder from `drilltwin dataset`)")
    manifest_path = directory / "manifest.csv"
    manifest = read_table(manifest_path)
    for name in MANIFEST_COLUMNS:
        if name not in manifest.columns:
            raise InputError(f"{manifest_path}: missing column {name!r}")
    ok = manifest["status"].astype(str).str.strip().str.lower() == "ok"
    if (~ok).any():
        log.info("%s: skipping %d run(s) whose status is not ok", manifest_path, int((~ok).sum()))
    runs = manifest.loc[ok, list(MANIFEST_COLUMNS)].copy()
    if runs.empty:
        raise InputError(f"{manifest_path}: no run with status 'ok'")
    paths, label_ok = [], []
    for i, row in runs.iterrows():
        where = f"{manifest_path} {_row_name(str(manifest_path), int(i))}"
        try:
            check_label(str(row["label"]), where)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        path = (directory / str(row["file"])).resolve()
        if not path.is_file():
            raise InputError(f"{where}: run file {row['file']!r} not found")
        paths.append(path)
        label_ok.append(_as_bool(row["label_ok"], where))
    runs["label"] = runs["label"].astype(str)
    runs["label_ok"] = label_ok
    runs["path"] = paths
    if "settle" in manifest.columns:
        runs["settle"] = pd.to_numeric(manifest.loc[ok, "settle"], errors="coerce").to_numpy(dtype=float)
        bad = ~(np.isfinite(runs["settle"].to_numpy()) & (runs["settle"].to_numpy() >= 0))
        if bad.any():
            i = int(runs.index[int(np.argmax(bad))])
            raise InputError(f"{manifest_path} {_row_name(str(manifest_path), i)}: settle {manifest.loc[i, 'settle']!r} "
                             "is not a non-negative number")
    else:
        runs["settle"] = [float(settle_of(str(name))) if settle_of else 0.0 for name in runs["scenario"]]
    return runs.reset_index(drop=True)

