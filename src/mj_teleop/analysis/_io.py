"""The analysis results' figures and output folders (their ``save``).

Stdlib at import; matplotlib only inside ``new_figure``.  Files are written by
``mj_teleop.files`` (atomic writes, PNGs at ``DPI``, npz bytes).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: The resolution of the analysis's PNGs.
DPI = 120


def new_figure(figsize: tuple[float, float]) -> Any:
    """A ``matplotlib.figure.Figure`` of its own (no pyplot state)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def output_folder(path: str | Path) -> Path:
    """The folder ``save`` writes into, created if missing."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    return path
