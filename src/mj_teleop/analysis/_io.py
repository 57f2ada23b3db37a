"""Bytes of the analysis's npz files, its figures and output folders (the results' ``save``).

Stdlib and numpy at import; matplotlib only inside ``new_figure``.  PNGs are
``mj_teleop.files.png_bytes``'s, at ``DPI``.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

#: The resolution of the analysis's PNGs.
DPI = 120


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def new_figure(figsize: tuple[float, float]) -> Any:
    """A ``matplotlib.figure.Figure`` of its own (no pyplot state)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def output_folder(path: str | Path) -> Path:
    """The folder ``save`` writes into, created if missing."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    return path
