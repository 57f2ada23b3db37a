"""Writing the package's files: whole or not at all, and the same bytes on every build.

``atomic_output`` / ``atomic_write_bytes`` / ``atomic_write_text``: every file
the package writes goes through a temporary file beside it that is renamed
into place, so a reader never sees half a file and an error or an interrupt
leaves none behind.

``png_bytes``: a figure as a PNG whose bytes depend on its pixels only.  Agg
draws the figure; the PNG is written here (IHDR, pHYs for the dpi, one IDAT,
IEND; no text chunk, so no matplotlib or Pillow version string, no date) with
the "Up" row filter and the standard library's zlib at a fixed level.
matplotlib's own ``savefig`` writes through Pillow, whose "Software" text and
whose bundled zlib change between releases.

Stdlib and numpy at import; matplotlib's Agg canvas only inside ``png_bytes``
(attached to the given figure, never through pyplot or ``matplotlib.use``).
"""

from __future__ import annotations

import contextlib
import io
import os
import secrets
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_output", "atomic_write_bytes", "atomic_write_text", "encode_png",
           "file_part", "npz_bytes", "png_bytes"]

#: zlib's level for the image data: the "Up"-filtered rows of a plot are mostly zeros.
PNG_LEVEL = 6


def png_bytes(fig: Any, dpi: float | None = None) -> bytes:
    """``fig`` (a ``matplotlib.figure.Figure``) drawn by Agg at ``dpi`` (default: its own)
    as PNG bytes; the figure's dpi is as it was afterwards."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    own = fig.dpi
    if dpi is not None:
        fig.dpi = dpi
    try:
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        used = fig.dpi
    finally:
        fig.dpi = own
    return encode_png(rgba, dpi=used)


def encode_png(pixels: np.ndarray, dpi: float | None = None) -> bytes:
    """An (H, W, 3) or (H, W, 4) uint8 image, top row first, as PNG bytes (8 bits a
    channel; RGBA written as RGB when every pixel is opaque)."""
    a = np.asarray(pixels)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"encode_png: need an (H, W, 3|4) uint8 image, got {a.dtype} "
                         f"{a.shape}")
    if a.shape[2] == 4 and np.all(a[:, :, 3] == 255):
        a = a[:, :, :3]
    h, w, channels = a.shape
    rows = a.reshape(h, w * channels)
    up = np.empty((h, w * channels + 1), dtype=np.uint8)
    up[:, 0] = 2  # filter type "Up": each byte less the byte above it (mod 256)
    up[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=up[1:, 1:])
    header = struct.pack(">IIBBBBB", w, h, 8, 6 if channels == 4 else 2, 0, 0, 0)
    chunks = [_chunk(b"IHDR", header)]
    if dpi is not None:
        per_metre = int(round(dpi / 0.0254))
        chunks.append(_chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)))
    chunks.append(_chunk(b"IDAT", zlib.compress(up.tobytes(), PNG_LEVEL)))
    chunks.append(_chunk(b"IEND", b""))
    return b"\x89PNG\r\n\x1a\n" + b"".join(chunks)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))


@contextlib.contextmanager
def atomic_output(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it to ``path``.

    On any error (an interrupt included) the temporary file is removed, so a
    reader never sees a half-written output.  The file is created with mode
    0666 and the kernel applies the umask (no process-wide ``os.umask`` call).
    """
    path = Path(path)
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}{suffix}"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            break
        except FileExistsError:
            continue
    else:  # pragma: no cover - 100 collisions of 32 random bits
        raise FileExistsError(f"cannot make a temporary file beside {path}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def file_part(name: str) -> str:
    """``name`` (a joint's, a scene's) as part of one file's name: each path separator and
    NUL made ``_`` (a two-file pair's joints are ``slave/shoulder``, which would name a
    folder that is not there), and "" / "." / ".." as "_" too."""
    part = "".join("_" if c in "/\\\0" else c for c in name)
    return "_" if part in ("", ".", "..") else part


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder, then rename."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: Path, text: str) -> None:
    """``atomic_write_bytes`` of ``text`` in UTF-8."""
    atomic_write_bytes(path, text.encode("utf-8"))


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """``np.savez`` of ``arrays`` as bytes (uncompressed, no pickles)."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()
