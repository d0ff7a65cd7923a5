"""Writing and reading the tables drilltwin exchanges: CSV or Parquet, written atomically."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from fmus.errors import InputError


#: What a table is written as, by the file's ending.
TABLE_SUFFIXES = (".csv", ".parquet")


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.part{os.getpid()}")


def check_writable(path) -> Path:
    """Refuse, before any work, a table ``path`` that cannot be written (:func:`fmus.files.check_output_file`)."""
    from fmus.files import check_output_file

    return check_output_file(path, TABLE_SUFFIXES)


def _write_tmp(df: pd.DataFrame, path: Path, metadata: dict | None) -> Path:
    if path.suffix not in TABLE_SUFFIXES:
        raise InputError(f"{path}: output must end in .csv or .parquet")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp(path)
    try:
        if path.suffix == ".csv":
            df.to_csv(tmp, index=False, float_format="%.9g")
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df, preserve_index=False)
            if metadata:
                table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                       b"drilltwin": json.dumps(metadata).encode()})
            pq.write_table(table, tmp)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def write_table(df: pd.DataFrame, path, metadata: dict | None = None) -> Path:
    """Write ``df`` as CSV or Parquet (by extension), via a temporary file and a rename, so a
    reader never sees a partial file and an existing file is only replaced by a complete one."""
    return write_tables([(df, path)], metadata)[0]


def write_tables(items, metadata: dict | None = None, documents=()) -> list[Path]:
    """Write several ``(df, path)`` tables, and ``(dict, path)`` JSON ``documents`` beside them, all or
    none: each to its temporary file first, and only when all are complete are they renamed, so a
    failure leaves every existing file as it was."""
    done = []
    try:
        for df, path in items:
            done.append((_write_tmp(df, Path(path), metadata), Path(path)))
        for data, path in documents:
            path = Path(path)
            tmp = _tmp(path)
            done.append((tmp, path))
            tmp.write_text(json.dumps(data, indent=1, default=float))
        for tmp, path in done:
            tmp.replace(path)
    finally:
        for tmp, _ in done:
            tmp.unlink(missing_ok=True)
    return [path for _, path in done]


def write_json(data: dict, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp(path)
    tmp.write_text(json.dumps(data, indent=1, default=float))
    tmp.replace(path)
    return path


def read_table(path) -> pd.DataFrame:
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    try:
        return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as exc:
        raise InputError(f"{path}: cannot read table: {exc}") from None
