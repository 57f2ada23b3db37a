"""The files beyond the scene file that a scene reads: resolved once, hashed, the human
trace read (the delay traces are the channel's, ``channel.traces``)."""

from __future__ import annotations

import functools
import hashlib
import math
import os
from pathlib import Path

import numpy as np

from mj_teleop._text import (
    MAX_TRACE_BYTES,
    check_regular_file,
    csv_rows,
    is_number,
    read_pinned_file,
    row_excerpt,
)
from mj_teleop.errors import SceneError

__all__ = ["file_sha256", "load_trace", "resolve_file"]


def file_sha256(path: Path, key: str) -> str:
    """The SHA-256 of a file a scene reads (``key`` names it in messages); computed once per
    version of the file (its size and modification time), so a sweep's points share it."""

    check_regular_file(path, f"{key} = {str(path)!r}")
    st = os.stat(path)
    return _sha256_of(str(path), st.st_size, st.st_mtime_ns, key)

@functools.lru_cache(maxsize=64)
def _sha256_of(path: str, size: int, mtime_ns: int, key: str) -> str:
    from mj_teleop._text import MAX_TRACE_BYTES, read_user_file

    return hashlib.sha256(read_user_file(path, f"{key} = {path!r}", MAX_TRACE_BYTES)).hexdigest()

def resolve_file(value: str, scene_path: Path | None) -> Path:
    """A file named in a scene: absolute as given, else relative to the scene file's folder
    (the working folder for a scene without a file), made absolute."""
    f = Path(value)
    if not f.is_absolute() and scene_path is not None:
        f = scene_path.parent / f
    return Path(os.path.abspath(f))

def load_trace(path: Path, source: str = "",
               sha256: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Read a trace CSV of (t, value) rows; a header row is allowed.

    Args:
      path: the file.
      source: the scene file it is named in (for messages).
      sha256: if given, the file's SHA-256 must be this (a run folder records it).

    Raises:
      SceneError: naming the scene, the field ``human.file``, the file and the row
        (quoting at most a short printable excerpt of it).
    """
    where = f"{source}: human.file = {str(path)!r}" if source else f"human.file = {str(path)!r}"
    raw = read_pinned_file(path, where, MAX_TRACE_BYTES, "the trace", sha256,
                           "human.file_sha256")
    ts, vs = [], []
    for i, row in csv_rows(path, where, raw):
        if len(row) < 2:
            raise SceneError(f"{where}: row {i}: expected two columns t, value; "
                             f"got {row_excerpt(row)}")
        try:
            t, v = float(row[0]), float(row[1])
        except ValueError:
            if not ts and i == 1 and not any(is_number(c) for c in row[:2]):
                continue  # a header row such as "t,value"
            raise SceneError(f"{where}: row {i}: not numbers: {row_excerpt(row)}") from None
        if not (math.isfinite(t) and math.isfinite(v)):
            raise SceneError(f"{where}: row {i}: non-finite value {row_excerpt(row)}")
        ts.append(t)
        vs.append(v)
    if len(ts) < 2:
        raise SceneError(f"{where}: a trace needs at least two rows of t, value")
    t_arr = np.asarray(ts)
    if np.any(np.diff(t_arr) <= 0):
        bad = int(np.argmax(np.diff(t_arr) <= 0)) + 2
        raise SceneError(f"{where}: times must increase strictly (row {bad} does not)")
    return t_arr, np.asarray(vs)
