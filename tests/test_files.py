"""``mj_teleop.files``: PNGs whose bytes depend on their pixels only."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest
from PIL import Image

from mj_teleop.files import encode_png, png_bytes


def chunks(data: bytes) -> list[bytes]:
    """The chunk types of a PNG, in order."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    out, i = [], 8
    while i < len(data):
        (n,) = struct.unpack(">I", data[i:i + 4])
        out.append(data[i + 4:i + 8])
        i += 12 + n
    return out


def _figure():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2), dpi=100)
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [0, 1, 0.5])
    ax.set_title("a title with text")
    return fig


@pytest.mark.parametrize("channels", [3, 4])
def test_an_image_round_trips_through_pillow(channels):
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, size=(17, 23, channels), dtype=np.uint8)
    back = np.asarray(Image.open(io.BytesIO(encode_png(img, dpi=72))))
    assert back.shape == img.shape and np.array_equal(back, img)


def test_an_opaque_rgba_image_is_written_as_rgb():
    img = np.zeros((4, 5, 4), dtype=np.uint8)
    img[..., 3] = 255
    img[1, 2, :3] = (10, 200, 30)
    back = Image.open(io.BytesIO(encode_png(img)))
    assert back.mode == "RGB" and np.array_equal(np.asarray(back), img[..., :3])


def test_a_figure_is_its_agg_pixels_with_no_text_chunk_and_keeps_its_dpi():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = _figure()
    data = png_bytes(fig, dpi=150)
    assert fig.dpi == 100
    assert chunks(data) == [b"IHDR", b"pHYs", b"IDAT", b"IEND"]
    assert b"atplotlib" not in data and b"Software" not in data
    fig.dpi = 150
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    want = np.asarray(canvas.buffer_rgba())
    got = np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))
    assert got.shape == (300, 450, 4) and np.array_equal(got, want)
    # pHYs holds whole pixels a metre: 5906 for 150 dpi
    assert Image.open(io.BytesIO(data)).info["dpi"] == pytest.approx((150, 150), abs=0.02)
    assert png_bytes(_figure(), dpi=150) == data


def test_a_bad_image_is_refused():
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match=r"\(H, W, 3\|4\)"):
        encode_png(np.zeros((2, 2), dtype=np.uint8))


@pytest.mark.slow
def test_every_png_of_run_and_analyze_has_no_text_chunk(tmp_path):
    from mj_teleop.cli import main

    assert main(["run", "contact_wall", "--set", "sim.duration=2", "-q",
                 "--out", str(tmp_path / "run")]) == 0
    assert main(["analyze", "contact_wall", "--points", "50",
                 "--out", str(tmp_path / "an")]) == 0
    pngs = sorted(tmp_path.rglob("*.png"))
    assert {p.name for p in pngs} >= {"plot.png", "llewellyn.png", "transparency.png"}
    for p in pngs:
        assert chunks(p.read_bytes()) == [b"IHDR", b"pHYs", b"IDAT", b"IEND"], p
