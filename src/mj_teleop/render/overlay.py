"""The text over the 3D view, drawn on the CPU with Pillow: the arms' labels and the caption.

The labels ("master", "slave") hang under the arms' bases; they are drawn
once as alpha masks where the camera projects them (``make_labels``) and
blended into every frame (``draw_labels``).  The caption is a dark band
across the top (``Caption``): time, controller, theta, the nominal delays T1,
T2, f_e, each direction's current delay (the age of the sample in use, held
from the last tick: ``playback.sample_held``) and the channel energy E_ch of
``metrics.channel_energy``, all signed so that zero reads +0.000 (``signed``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mj_teleop.scene import Scene

__all__ = [
    "LABEL_OFFSET",
    "LABEL_RGB",
    "Caption",
    "draw_labels",
    "label_anchor",
    "make_labels",
    "signed",
]

#: Labels under each arm's base: this far (m) from the hinge toward the viewer.
LABEL_OFFSET = 0.03
LABEL_RGB = {"master": (25, 60, 120), "slave": (130, 55, 15)}

#: A label drawn once: (row, col, alpha mask (h, w, 1), colour), uint16 for the blend.
Label = tuple[int, int, np.ndarray, np.ndarray]


def signed(value: float, digits: int = 3) -> str:
    """``value`` with an explicit sign and ``digits`` decimals; a value that rounds to zero
    is ``+0.000``, never ``-0.000``."""
    return f"{round(float(value), digits) + 0.0:+.{digits}f}"


def label_anchor(base: np.ndarray) -> np.ndarray:
    """Where an arm's label hangs: under its base, toward the viewer (world -y)."""
    return base + np.array([0.0, -LABEL_OFFSET, 0.0])


def make_labels(bases: dict[str, np.ndarray],
                project: Callable[[np.ndarray], tuple[float, float]], size: int,
                band_h: int, width: int, height: int) -> list[Label]:
    """The arms' names (``bases``: name -> base position) as alpha masks centred under
    ``project(label_anchor(base))``; a label that would leave the ``width`` x ``height``
    view or touch the caption's ``band_h`` rows is left out."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=size)
    labels = []
    for text, base in bases.items():
        x0, y0, x1, y1 = font.getbbox(text)
        img = Image.new("L", (x1 - x0 + 2, y1 - y0 + 2), 0)
        ImageDraw.Draw(img).text((1 - x0, 1 - y0), text, fill=255, font=font)
        mask = np.asarray(img, dtype=np.uint16)[:, :, None]
        col, row = project(label_anchor(base))
        r0, c0 = int(round(row)), int(round(col - 0.5 * mask.shape[1]))
        h, w = mask.shape[:2]
        if r0 < band_h or c0 < 0 or r0 + h > height or c0 + w > width:
            continue  # off the picture (a camera that does not show this base)
        labels.append((r0, c0, mask, np.array(LABEL_RGB[text], dtype=np.uint16)))
    return labels


def draw_labels(view: np.ndarray, labels: list[Label]) -> None:
    """Blend ``labels`` into ``view`` in place."""
    for r0, c0, mask, rgb in labels:
        h, w = mask.shape[:2]
        region = view[r0:r0 + h, c0:c0 + w]
        region[...] = (region * (255 - mask) + rgb * mask + 127) // 255


class Caption:
    """The caption band of a ``width`` x ``height`` frame of ``scene``'s run.

    (``mjr_overlay`` costs more than the whole scene under software GL.)
    """

    def __init__(self, scene: Scene, width: int, height: int):
        from PIL import ImageFont

        size = max(10, height // 40)
        self.font = ImageFont.load_default(size=size)
        #: Rows of the band.
        self.band_h = int(size * 1.6)
        self.width = width
        from mj_teleop.plot import channel_models, uses_theta

        c, ch = scene.controller, scene.channel
        theta = f"  theta = ({c.theta_m:g}, {c.theta_s:g})" if uses_theta(scene) else ""
        models = channel_models(scene)
        channel = "" if models == ["constant"] * 2 else "  " + "/".join(dict.fromkeys(models))
        # the scene's name, as the plot's title: a run folder records it, so `run --video`
        # and `render` of its folder caption alike
        self.head = (f"{scene.name}: {c.kind}{theta}  T1 = {ch.T1:g} s  T2 = {ch.T2:g} s"
                     f"{channel}")
        #: The wall force's label and unit: the joint's torque on the single-link pair,
        #: the force at the slave's tool (its magnitude) on arms with many joints.
        self.force = ("|f_e| = ", " N") if scene.arms.jointed else ("f_e = ", " N m")

    def text(self, t: float, f_e: float, delay_m2s: float | None = None,
             delay_s2m: float | None = None, energy: float | None = None) -> str:
        """The caption at sim time ``t``; the delays and the energy only when given."""
        delays = ("" if delay_m2s is None or delay_s2m is None else
                  f"   delay m->s {signed(delay_m2s)} s  s->m {signed(delay_s2m)} s")
        label, unit = self.force
        return (f"t = {t:6.3f} s   {self.head}   {label}{signed(f_e)}{unit}{delays}"
                + ("" if energy is None else f"   E_ch = {signed(energy)} J"))

    def draw(self, frame: np.ndarray, text: str) -> None:
        """``text`` on a dark band across the top of ``frame``, drawn into that band only."""
        from PIL import Image, ImageDraw

        band = frame[: self.band_h]
        img = Image.fromarray(np.ascontiguousarray(band))
        draw = ImageDraw.Draw(img)
        draw.rectangle((0, 0, self.width, self.band_h), fill=(30, 30, 34))
        draw.text((self.band_h // 4, self.band_h // 6), text, fill=(235, 235, 235),
                  font=self.font)
        band[...] = np.asarray(img)
