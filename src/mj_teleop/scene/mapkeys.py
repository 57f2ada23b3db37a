"""Scene keys a stability map varies (``mj_teleop.analysis.maps``)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mj_teleop.controllers.smc import theta_problem
from mj_teleop.errors import SceneError
from mj_teleop.scene.schema import SECTIONS, Scene

__all__ = ["MAP_ALIASES", "check_map_axis", "map_keys", "set_scene_value"]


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

def set_scene_value(scene: Scene, key: str, value: float) -> Scene:
    """A copy of the scene with one map key (or alias) set, *not* re-validated.

    The analysis is continuous-time, so a map over ``channel.T`` may use
    delays that are not whole multiples of ``sim.dt`` (a run would refuse
    them): the copy is made without ``Scene.__post_init__``'s checks, and is
    for the analysis only.  A nominal left to default follows the plant, as
    at load.
    """
    sections = {sec: getattr(scene, sec) for sec in SECTIONS}
    for k in MAP_ALIASES.get(key, (key,)):
        parts = k.split(".")
        if parts[:2] == ["controller", "nominal"]:
            nom = dataclasses.replace(scene.nominal, **{parts[2]: float(value)})
            sections["controller"] = dataclasses.replace(sections["controller"], nominal=nom)
        else:
            sec, name = parts
            sections[sec] = dataclasses.replace(sections[sec], **{name: float(value)})
    out = object.__new__(Scene)  # no __post_init__: see the docstring
    for f in dataclasses.fields(Scene):
        object.__setattr__(out, f.name, sections.get(f.name, getattr(scene, f.name)))
    return out
