"""A live DAQ for the follow tests: a thread appending a table to a CSV file while it is followed."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pandas as pd


def append_live(table: pd.DataFrame, path: Path, rows_per_chunk: int, pause_s: float, split_lines: bool = False,
                after_chunk=None) -> threading.Thread:
    """Write ``table``'s header to ``path``, then start (and return) a thread appending its rows
    ``rows_per_chunk`` at a time, ``pause_s`` apart.

    ``split_lines``: each chunk is written in two halves, the first ending inside a line, as a
    logger flushing mid-line would.  ``after_chunk()`` is called after each chunk.
    """
    path = Path(path)
    path.write_text(",".join(table.columns) + "\n")

    def writer():
        for start in range(0, len(table), rows_per_chunk):
            text = table.iloc[start:start + rows_per_chunk].to_csv(header=False, index=False)
            with path.open("a") as f:
                if split_lines:
                    f.write(text[: len(text) // 2])
                    f.flush()
                    time.sleep(pause_s / 2)
                    f.write(text[len(text) // 2:])
                else:
                    f.write(text)
            time.sleep(pause_s / 2 if split_lines else pause_s)
            if after_chunk is not None:
                after_chunk()

    thread = threading.Thread(target=writer)
    thread.start()
    return thread
