"""A sweep's table: its CSV text (written and read back), its DataFrame, its Dataset and its files.

A row (``point.point_row``) is a mapping ``column -> value``; the table is the
rows in grid order.  ``sweep.csv`` needs nothing beyond the standard library;
pandas, pyarrow and xarray are optional (``pip install 'mj-teleop[sweep]'``)
and imported only when a DataFrame, a ``sweep.parquet`` or a Dataset is made.

``write_tables`` writes a sweep folder's tables: ``sweep.csv``,
``sweep.toml`` (``folder.sweep_toml``: the base scene and the axes, re-runnable
alone) and, with pandas and pyarrow, ``sweep.parquet``.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.errors import DependencyNotInstalled, SceneError
from mj_teleop.metrics import TEXT_KEYS
from mj_teleop.scene import Scene
from mj_teleop.sweep.folder import sweep_toml
from mj_teleop.sweep.grid import Axis
from mj_teleop.sweep.point import INFO_COLUMNS

__all__ = [
    "EXTRA",
    "csv_text",
    "dataframe",
    "dataset",
    "has_parquet",
    "read_finished",
    "write_tables",
]

#: The install command of a sweep's optional parts (pandas, pyarrow, xarray, distributed).
EXTRA = "pip install 'mj-teleop[sweep]'"
#: The columns that hold text whatever their values (the metrics' own among them).
_TEXT_COLUMNS = ("status", "error", "hash", *TEXT_KEYS)


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def csv_text(columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> str:
    """``sweep.csv``: a header of ``columns``, then one line a row (a missing value empty,
    a float as ``repr`` writes it, so it reads back exactly)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def _read_cell(text: str, name: str) -> Any:
    if text == "":
        return None
    if name in _TEXT_COLUMNS:
        return text
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def read_finished(path: Path, names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``hash -> result`` for the rows of an earlier ``sweep.csv`` with status ``ok``.

    A row is reused only if it has every metric column of this version.
    """
    from mj_teleop._text import MAX_TABLE_BYTES, read_user_file

    if not path.exists():
        return {}
    try:
        text = read_user_file(path, f"--resume: {path}", MAX_TABLE_BYTES).decode("utf-8")
    except UnicodeDecodeError:
        raise SceneError(f"--resume: {path}: not a sweep table (not UTF-8 text)") from None
    reader = csv.DictReader(io.StringIO(text))
    header = reader.fieldnames or []
    if not set(names) | set(INFO_COLUMNS) <= set(header):
        return {}
    done: dict[str, dict[str, Any]] = {}
    for r in reader:
        if r.get("status") != "ok" or not r.get("hash"):
            continue
        done[r["hash"]] = {
            "status": "ok", "error": None, "diverged_at": None,
            "wall_time": _read_cell(r["wall_time"], "wall_time"),
            "metrics": {k: _read_cell(r[k], k) for k in names}, "trajectory": None}
    return done


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise DependencyNotInstalled(f"a sweep's DataFrame needs pandas: {EXTRA}") from None
    return pandas


def has_parquet() -> bool:
    """Whether pandas and pyarrow can be imported (``sweep.parquet`` is written), without
    importing them."""
    import importlib.util

    try:
        return all(importlib.util.find_spec(m) is not None for m in ("pandas", "pyarrow"))
    except ValueError:  # a module set to None in sys.modules (how tests hide one)
        return False


def dataframe(columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> Any:
    """The rows as a pandas DataFrame with one dtype a column: numbers float64 (a
    missing value NaN; whole numbers without gaps int64), booleans ``boolean``, text object."""
    pd = _pandas()
    data = {}
    for c in columns:
        col = [r.get(c) for r in rows]
        present = [v for v in col if v is not None]
        if present and all(isinstance(v, bool) for v in present):
            data[c] = pd.array(col, dtype="boolean")
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present) \
                and len(present) == len(col):
            data[c] = np.asarray(col, dtype=np.int64)
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present) \
                and (present or c not in _TEXT_COLUMNS):
            data[c] = np.asarray([np.nan if v is None else v for v in col], dtype=float)
        else:
            data[c] = pd.Series(col, dtype=object)
    return pd.DataFrame(data, columns=list(columns))


def dataset(axes: Sequence[Axis], columns: Sequence[str], rows: Sequence[Mapping[str, Any]],
            name: str, complete: bool = True) -> Any:
    """The rows of a whole grid as an ``xarray.Dataset``: one dimension per axis (named by
    its first key; the other keys of a zipped axis are coordinates along it), one variable
    per other column, ``attrs={"scene": name}``.

    Raises:
      DependencyNotInstalled: without xarray.
      ValueError: for an incomplete grid (``complete`` false).
    """
    try:
        import xarray as xr
    except ImportError:
        raise DependencyNotInstalled(f"SweepResult.to_xarray needs xarray: {EXTRA}") from None
    if not complete:
        raise ValueError("to_xarray needs every point of the grid (the sweep is incomplete)")
    shape = tuple(len(a) for a in axes)
    dims = [a.keys[0] for a in axes]
    coords: dict[str, Any] = {}
    for a in axes:
        for j, k in enumerate(a.keys):
            coords[k] = (a.keys[0], [v[j] for v in a.values])
    keys = {k for a in axes for k in a.keys}
    data = {}
    for c in columns:
        if c in keys:
            continue
        col = [r.get(c) for r in rows]
        if c not in _TEXT_COLUMNS:
            col = [np.nan if v is None else v for v in col]
        data[c] = (dims, np.asarray(col, dtype=object if c in _TEXT_COLUMNS
                                    else float).reshape(shape))
    return xr.Dataset(data, coords=coords, attrs={"scene": name})


def write_tables(out: Path, scene: Scene, axes: Sequence[Axis], columns: Sequence[str],
                 rows: Sequence[Mapping[str, Any]], parquet: bool = True) -> list[Path]:
    """``out/sweep.csv``, ``out/sweep.toml`` (with the base scene's files copied beside it)
    and, with ``parquet`` and pandas and pyarrow, ``out/sweep.parquet``; each written
    atomically.  Returns the paths written."""
    from mj_teleop.files import atomic_output, atomic_write_text
    from mj_teleop.runfolder import capture_files

    atomic_write_text(out / "sweep.csv", csv_text(columns, rows))
    captured, _ = capture_files(out, scene)  # the folder re-runs the sweep on its own
    atomic_write_text(out / "sweep.toml", sweep_toml(scene, axes, captured))
    written = [out / "sweep.csv", out / "sweep.toml"]
    if parquet and has_parquet():
        df = dataframe(columns, rows)
        with atomic_output(out / "sweep.parquet", suffix=".parquet") as tmp:
            df.to_parquet(tmp, index=False)
        written.append(out / "sweep.parquet")
    return written
