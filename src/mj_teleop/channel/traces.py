"""Delay traces: a recorded network, as a CSV of (send time, one-way delay) rows.

The channel's only I/O: reading a trace the scene names (``trace_path``; a bare
name is one the package ships, ``scenes/traces/<name>.csv``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mj_teleop._text import MAX_TRACE_BYTES, csv_rows, is_number, read_pinned_file, row_excerpt
from mj_teleop.errors import SceneError

__all__ = ["is_shipped_trace", "load_delay_trace", "trace_path"]


def trace_path(value: str, scene_path: Path | None) -> Path:
    """A trace file: a bare name (no folder, no suffix) is a shipped trace,
    ``scenes/traces/<name>.csv``; anything else is relative to the scene file."""
    p = Path(value)
    if is_shipped_trace(value):
        from mj_teleop._resources import scenes_dir

        return scenes_dir() / "traces" / f"{value}.csv"
    if not p.is_absolute() and scene_path is not None:
        p = scene_path.parent / p
    return p


def is_shipped_trace(value: str) -> bool:
    """Whether ``channel.trace`` = ``value`` names a shipped trace: a bare name, non-empty,
    with no folder and no suffix (``scenes/traces/<name>.csv``)."""
    return bool(value) and "/" not in value and "\\" not in value and not Path(value).suffix


def load_delay_trace(path: Path, where: str = "channel.trace", sha256: str = ""
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Read a delay trace: CSV rows of (send time s, one-way delay s); a header is allowed.

    An empty or ``nan`` delay is a lost packet (NaN in the result).  Send times
    must be finite and strictly increasing, delays finite and >= 0.  ``sha256``,
    if given, must be the file's (a run folder's scene.toml records it).

    Raises:
      SceneError: naming ``where``, the file, the row and a short excerpt of it.
    """
    loc = f"{where} = {str(path)!r}"
    raw = read_pinned_file(path, loc, MAX_TRACE_BYTES, "the trace", sha256,
                           "channel.trace_sha256")
    ts: list[float] = []
    ds: list[float] = []
    for i, row in csv_rows(path, loc, raw):
        if len(row) != 2:
            raise SceneError(f"{loc}: row {i}: expected two columns send_time, delay (s); "
                             f"got {row_excerpt(row)}")
        t_txt, d_txt = row[0].strip(), row[1].strip()
        try:
            t = float(t_txt)
            d = float("nan") if d_txt == "" else float(d_txt)
        except ValueError:
            if not ts and i == 1 and not is_number(t_txt) and not is_number(d_txt):
                continue  # a header such as "send_time,delay"
            raise SceneError(f"{loc}: row {i}: not numbers (send time s, delay s or empty "
                             f"for lost): {row_excerpt(row)}") from None
        if not math.isfinite(t):
            raise SceneError(f"{loc}: row {i}: the send time must be finite: {row_excerpt(row)}")
        if math.isinf(d) or d < 0:
            raise SceneError(f"{loc}: row {i}: a delay must be >= 0 s, or empty or nan for a "
                             f"lost packet: {row_excerpt(row)}")
        if ts and t <= ts[-1]:
            raise SceneError(f"{loc}: row {i}: send times must increase strictly "
                             f"({t!r} after {ts[-1]!r})")
        ts.append(t)
        ds.append(d)
    if not ts:
        raise SceneError(f"{loc}: the delay trace has no rows of send time, delay")
    return np.asarray(ts), np.asarray(ds)
