"""A scene's section-4 analysis: the scene's numbers for ``mj_teleop.analysis``.

The analysis runs on numbers (``TwoPortParams``, ``Loads``, the channel's
``LinkParams``); these functions take a scene, make them (``scene.blocks``)
and call it:

    analyze_scene(scene, w)              what ``mj-teleop analyze`` reports
    scene_terminated_loops(scene)        the loop closed by its operator and wall
    stability_map(scene, x_key, ...)     Llewellyn's verdict over two scene keys
    analysis_delays(scene, choice)       one constant delay per direction
    loads(scene)                         the operator and the wall, as numbers

A map varies scene keys (``map_keys``; aliases such as ``controller.theta`` set
both sides) on the scene's numbers, never on a copy of the scene: the analysis
is continuous-time, so a map over ``channel.T`` may take delays that are not a
whole number of ticks (a run would refuse them).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mj_teleop.analysis.delays import channel_varies, link_delay
from mj_teleop.analysis.maps import StabilityMap
from mj_teleop.analysis.maps import stability_map as _stability_map
from mj_teleop.analysis.report import SceneAnalysis, analyze
from mj_teleop.analysis.terminated import Loads, TerminatedLoop, terminated_loops
from mj_teleop.analysis.twoport import TwoPortParams
from mj_teleop.channel import TO_MASTER, TO_SLAVE
from mj_teleop.controllers.smc import theta_problem
from mj_teleop.errors import SceneError
from mj_teleop.scene.blocks import link_params, numbers, twoport_from_numbers
from mj_teleop.scene.schema import SECTIONS, Scene

__all__ = ["MAP_ALIASES", "analysis_delay", "analysis_delays", "analyze_scene",
           "channel_varies_in", "check_map_axis", "loads", "map_keys", "numbers_map",
           "scene_terminated_loops", "stability_map", "wall_operating_point"]


def loads(scene: Scene) -> Loads:
    """The scene's operator (its impedance, its held value) and wall, as numbers."""
    h, w = scene.human, scene.wall
    return Loads(hand=(h.K_h, h.B_h) if h.kind == "impedance" else None,
                 held=_held_profile_value(scene), wall_enabled=w.enabled, wall_angle=w.angle,
                 wall_mass=w.mass, wall_damping=w.damping, wall_stiffness=w.stiffness,
                 link_length=scene.plant.link_length)


def _held_profile_value(scene: Scene) -> float:
    """The operator's held value: what the profile settles to (its mean if periodic)."""
    h = scene.human
    if h.profile in ("constant", "step", "ramp"):
        return h.value  # a ramp's release comes after the held contact
    return h.offset  # sine, multisine, chirp: the mean; a trace: its offset is 0


def analysis_delay(scene: Scene, direction: int, choice: str) -> float:
    """One direction's constant delay (s) for the analysis (``analysis.delays``): the
    nominal T, the mean or the max delay of the sample the receiver holds."""
    link = link_params(scene)[0 if direction == TO_SLAVE else 1]
    T = scene.channel.T1 if direction == TO_SLAVE else scene.channel.T2
    return link_delay(link, T, choice, (scene.sim.n_steps - 1) * scene.sim.tick)


def analysis_delays(scene: Scene, choice: str) -> tuple[float, float]:
    """(T1, T2) for the analysis: ``analysis_delay`` of each direction."""
    return analysis_delay(scene, TO_SLAVE, choice), analysis_delay(scene, TO_MASTER, choice)


def channel_varies_in(scene: Scene) -> bool:
    """Whether the scene's channel is not two constant delays (jitter, a trace, loss or a
    packet period above 1)."""
    return channel_varies(link_params(scene))


def scene_terminated_loops(scene: Scene, model: str | None = None,
                           delays: tuple[float, float] | None = None
                           ) -> dict[str, TerminatedLoop]:
    """``terminated_loops`` with the scene's numbers, operator and wall (``delays``: (T1,
    T2) s instead of the scene's)."""
    from mj_teleop.scene.blocks import twoport_params

    return terminated_loops(twoport_params(scene, delays), loads(scene),
                            model or scene.controller.kind)


def wall_operating_point(scene: Scene, model: str | None = None, held: float | None = None
                         ) -> tuple[float, float, float, float, float]:
    """``analysis.wall_operating_point`` of the scene's loop."""
    from mj_teleop.analysis.terminated import wall_operating_point as operating_point
    from mj_teleop.scene.blocks import twoport_params

    return operating_point(twoport_params(scene), loads(scene),
                           model or scene.controller.kind, held)


def analyze_scene(scene: Scene, w: np.ndarray, model: str | None = None,
                  delay: str = "nominal") -> SceneAnalysis:
    """Everything ``analyze`` reports for a scene over the ω grid ``w`` (rad/s).

    ``delay``: the constant delay that stands for the channel, one of
    ``analysis.delays.DELAY_CHOICES`` (all three are T1, T2 over the paper's constant
    channel).
    """
    from mj_teleop.scene.blocks import twoport_params

    params = twoport_params(scene, analysis_delays(scene, delay))
    return analyze(params, loads(scene), w, model or scene.controller.kind, name=scene.name,
                   path=str(scene.path) if scene.path else None, delay=delay,
                   varying=channel_varies_in(scene))


# ---------------------------------------------------------------------------
# Stability maps over scene keys
# ---------------------------------------------------------------------------

#: Map-axis aliases: one name that sets both sides.
MAP_ALIASES: dict[str, tuple[str, ...]] = {
    "controller.theta": ("controller.theta_m", "controller.theta_s"),
    "channel.T": ("channel.T1", "channel.T2"),
    "controller.K": ("controller.K_m", "controller.K_s"),
    "controller.B": ("controller.B_m", "controller.B_s"),
    "controller.L": ("controller.L_h", "controller.L_e"),
    "controller.K_sw": ("controller.K1", "controller.K2"),
}

_MAP_SECTIONS = ("plant", "channel", "controller")
_MAP_POSITIVE = {"plant.m_m", "plant.m_s", "controller.L_h", "controller.L_e",
                 "controller.phi", "controller.nominal.m_m", "controller.nominal.m_s"}


def map_keys() -> list[str]:
    """Every scene key a stability map can vary: the numbers of [plant], [channel] and
    [controller] (the analysis ignores the rest); a word such as ``channel.model`` is not
    an axis."""
    keys = list(MAP_ALIASES)
    for sec in _MAP_SECTIONS:
        for f in dataclasses.fields(SECTIONS[sec]):
            if f.name in ("kind", "nominal", "options") or not isinstance(
                    f.default, (int, float)) or isinstance(f.default, bool):
                continue
            keys.append(f"{sec}.{f.name}")
    keys += [f"controller.nominal.{k}" for k in ("m_m", "c_m", "m_s", "c_s")]
    return keys


def check_map_axis(key: str, values: Any, flag: str) -> None:
    """Refuse an unknown key or values outside what the key accepts.

    Args:
      flag: the name the caller knows the axis by (``x_key`` in the library,
        ``--map-x`` at the command line); every message starts with it.
    """
    keys = map_keys()
    if key not in keys:
        raise SceneError(f"{flag} = {key!r}: not a scene key the stability map can vary "
                         f"(valid keys: {', '.join(keys)})")
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise SceneError(f"{flag} range for {key}: values must be finite")
    lo, hi = float(values.min()), float(values.max())
    for k in MAP_ALIASES.get(key, (key,)):
        problem = k.endswith(("theta_m", "theta_s")) and (theta_problem(lo) or theta_problem(hi))
        if problem:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: theta {problem}")
        if k in _MAP_POSITIVE and lo <= 0.0:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: {k} must be > 0")
        if k not in _MAP_POSITIVE and lo < 0.0:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: {k} must be >= 0")


def _with_key(values: dict[str, Any], key: str, value: float) -> dict[str, Any]:
    """The scene's numbers with one map key (or alias) set.  Setting a nominal value makes
    the whole nominal arm explicit first (the others at their values now, as the scene
    reads them), after which it no longer follows the plant."""
    out = dict(values)
    for k in MAP_ALIASES.get(key, (key,)):
        if k.startswith("controller.nominal.") and out["controller.nominal.m_m"] is None:
            for n in ("m_m", "c_m", "m_s", "c_s"):
                out[f"controller.nominal.{n}"] = out[f"plant.{n}"]
        out[k] = float(value)
    return out


def stability_map(scene: Scene, x_key: str, x: np.ndarray, y_key: str, y: np.ndarray,
                  w: np.ndarray, model: str | None = None) -> StabilityMap:
    """Llewellyn's verdict at every (x, y) of a grid of two scene keys (the y key set
    first, then the x key, on the scene's numbers)."""
    return numbers_map(numbers(scene), scene.controller.options, x_key, x, y_key, y, w,
                       model or scene.controller.kind)


def numbers_map(base: dict[str, Any], options: Any, x_key: str, x: np.ndarray, y_key: str,
                y: np.ndarray, w: np.ndarray, model: str) -> StabilityMap:
    """``stability_map`` on a two-port's numbers by scene key (``blocks.numbers``, or a
    joint's: ``jointed_analysis.joint_numbers``)."""
    check_map_axis(x_key, x, "x_key")
    check_map_axis(y_key, y, "y_key")

    def params_at(xv: float, yv: float) -> TwoPortParams:
        return twoport_from_numbers(_with_key(_with_key(base, y_key, yv), x_key, xv), options)

    return _stability_map(params_at, x_key, x, y_key, y, w, model)
