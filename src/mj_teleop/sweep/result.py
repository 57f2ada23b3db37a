"""What a sweep returns: ``SweepResult``, its rows with their exports and their plot.

The rows in grid order, with the base scene and the axes (STYLE.md §14):
``table`` / ``to_pandas()`` a DataFrame, ``to_xarray()`` one dimension per
axis (``table.py`` makes both), ``plot()`` a metric (``plot.py`` draws it),
``write_tables()`` the folder's files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mj_teleop.scene import Scene
from mj_teleop.sweep.grid import Axis
from mj_teleop.sweep.plot import sweep_plot
from mj_teleop.sweep.point import STATUSES
from mj_teleop.sweep.table import dataframe, dataset, write_tables

__all__ = ["SweepResult"]


@dataclass(frozen=True)
class SweepResult:
    """The rows of a sweep in grid order, with its base scene and axes.

    ``table`` is a pandas DataFrame (one row per point); ``to_xarray()`` has one
    dimension per axis; ``plot(x=..., y=..., hue=...)`` draws a metric.
    """

    scene: Scene
    axes: tuple[Axis, ...]
    rows: tuple[dict[str, Any], ...]
    columns: tuple[str, ...]
    ran: int = 0
    resumed: int = 0
    elapsed: float = 0.0
    executor: str = ""
    complete: bool = True
    out: Path | None = field(default=None, compare=False)

    @property
    def table(self) -> Any:
        """The rows as a pandas DataFrame (needs pandas)."""
        return self.to_pandas()

    def to_pandas(self) -> Any:
        """The rows as a pandas DataFrame, one dtype a column (``table.dataframe``); raises
        DependencyNotInstalled without pandas."""
        return dataframe(self.columns, self.rows)

    def counts(self) -> dict[str, int]:
        """How many rows have each status: ``{"ok": n, "diverged": n, "error": n}``."""
        return {s: sum(r["status"] == s for r in self.rows) for s in STATUSES}

    def to_xarray(self) -> Any:
        """An ``xarray.Dataset``: one dimension per axis (named by its first key; the
        other keys of a zipped axis are coordinates along it), one variable per column."""
        return dataset(self.axes, self.columns, self.rows, self.scene.name, self.complete)

    def plot(self, y: str, x: str | None = None, hue: str | None = None, ax: Any = None,
             path: str | Path | None = None) -> Any:
        """``y`` (a metric) against the key ``x``, one line per value of ``hue``
        (``plot.sweep_plot``).

        Draws on ``ax`` or on a new ``matplotlib.figure.Figure`` (never pyplot),
        saves a PNG to ``path`` if given, and returns the figure.  Points that
        did not finish ``ok`` are gaps.  Keys not named must have one value.
        """
        return sweep_plot(self, y, x, hue, ax, path)

    def write_tables(self, out: Path, parquet: bool = True) -> list[Path]:
        """``sweep.csv``, ``sweep.parquet`` (with pandas and pyarrow) and ``sweep.toml``."""
        return write_tables(out, self.scene, self.axes, self.columns, self.rows, parquet)
