"""Checking a scene: every bound, every whole tick, every key's type, at load (STYLE.md §3, §5).

Time is converted to integer ticks once (``ticks``): a delay that is not a whole
number of the control tick is refused, never rounded.  ``BOUNDS`` is the one
table of what a 1-DOF arm scene can physically mean; ``LIMITS`` the run's own
divergence bounds; a run, its channel and its trajectory must fit the machine's
memory (``budget``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mj_teleop import controllers
from mj_teleop._text import excerpt
from mj_teleop.budget import memory_budget
from mj_teleop.channel import (
    DIRECTION_LABELS,
    DISTRIBUTIONS,
    MAX_DELAY,
    MODELS,
    PACKET_BYTES,
    TO_MASTER,
    TO_SLAVE,
    link_value,
    load_delay_trace,
    trace_path,
)
from mj_teleop.controllers.smc import theta_problem
from mj_teleop.errors import SceneError
from mj_teleop.plant.params import MIN_DIRECTION_LENGTH, MIN_FRICTION, MJCF_WALL_HALF_SIZE
from mj_teleop.scene.files import load_trace
from mj_teleop.scene.schema import (
    ARM_KINDS,
    HUMAN_KINDS,
    MJCF_KEYS,
    PROFILES,
    ArmsConfig,
    HumanConfig,
    NominalConfig,
    Scene,
    SimConfig,
)
from mj_teleop.scene.values import coerce, coerce_pair
from mj_teleop.ticks import MAX_TICKS, TICK_TOL, is_whole, to_ticks

__all__ = ["BOUNDS", "LIMITS", "SceneWarning", "trajectory_bytes", "typed_section",
           "unknown_kind", "validate", "validate_channel"]


#: Bounds on what a 1-DOF arm scene can physically mean, one home for each
#: (STYLE.md §15).  ``LIMITS`` are the run's divergence bounds (simulate.py
#: stops a run whose signal leaves them): angles rad, velocities rad/s,
#: torques N·m, sliding variables N·m·s.  Far past anything physical for a
#: 1-DOF arm, well short of floating-point overflow and of the 1e10 above
#: which MuJoCo silently zeroes a control.
LIMITS: dict[str, float] = {"x": 1e3, "v": 1e5, "torque": 1e7, "s": 1e7}

#: (lowest, highest) accepted value of each numeric key, with its unit.
#: Outside them a value cannot describe this testbed's arms, wall or operator.
BOUNDS: dict[str, tuple[float, float, str]] = {
    "sim.dt": (1e-6, 0.1, "s"),
    "plant.m_m": (1e-9, 1e3, "kg*m^2"), "plant.m_s": (1e-9, 1e3, "kg*m^2"),
    "plant.c_m": (0.0, 1e6, "N*m*s/rad"), "plant.c_s": (0.0, 1e6, "N*m*s/rad"),
    "plant.link_length": (1e-3, 10.0, "m"),
    "channel.T1": (0.0, MAX_DELAY, "s"), "channel.T2": (0.0, MAX_DELAY, "s"),
    "controller.K_m": (0.0, 1e9, "N*m/rad"), "controller.K_s": (0.0, 1e9, "N*m/rad"),
    "controller.B_m": (0.0, 1e9, "N*m*s/rad"), "controller.B_s": (0.0, 1e9, "N*m*s/rad"),
    "controller.K1": (0.0, 1e6, "N*m"), "controller.K2": (0.0, 1e6, "N*m"),
    "controller.L_h": (1e-9, 1e6, "1/s"), "controller.L_e": (1e-9, 1e6, "1/s"),
    "controller.phi": (1e-12, 1e6, "N*m*s"),
    "controller.nominal.m_m": (1e-9, 1e3, "kg*m^2"),
    "controller.nominal.m_s": (1e-9, 1e3, "kg*m^2"),
    "controller.nominal.c_m": (0.0, 1e6, "N*m*s/rad"),
    "controller.nominal.c_s": (0.0, 1e6, "N*m*s/rad"),
    "human.K_h": (0.0, 1e9, "N*m/rad"), "human.B_h": (0.0, 1e9, "N*m*s/rad"),
    "wall.stiffness": (1e-9, 1e9, "N/m"), "wall.damping": (0.0, 1e9, "N*s/m"),
    "wall.mass": (1e-6, 1e3, "kg"),
}

def trajectory_bytes(sim: SimConfig) -> int:
    """The memory a run's trajectory takes (bytes): ``n_logged`` x its columns x 8 bytes.

    The loop's other state is a fixed size (it converts its rows to the
    trajectory's arrays a chunk at a time), so this is how memory grows.
    """
    from mj_teleop.trajectory import COLUMNS

    return sim.n_logged * len(COLUMNS) * 8

class SceneWarning(UserWarning):
    """A scene that runs, but perhaps not as meant (a trace that does not cover the run)."""

def typed_section(obj: Any, cls: type, sec: str, src: str) -> Any:
    """``obj`` checked to be a ``cls`` whose every field has the type a scene file gives
    it (``_build``'s rules): whole numbers where a number goes become floats; anything
    else wrong (a seed of 1.5, a string gain, a bool as a number) is a ``SceneError``."""
    if not isinstance(obj, cls):
        raise SceneError(f"{src}: [{sec}] must be a {cls.__name__}, got {excerpt(obj)}")
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name == "options":  # the architecture's own config validates itself
            continue
        value = getattr(obj, f.name)
        where = f"{sec}.{f.name}"
        if f.name == "nominal":
            if value is not None:
                value = typed_section(value, NominalConfig, where, src)
        elif sec == "channel" and f.name not in ("T1", "T2"):
            value = coerce_pair(value, f.default, src, where)
        elif "coerce" in f.metadata:  # a key of its own kind (arms.master_joints)
            value = f.metadata["coerce"](value, src, where)
        else:
            kind = (float if f.default is None or f.default is dataclasses.MISSING
                    else type(f.default))
            value = coerce(list(value) if isinstance(value, tuple) else value, kind, src,
                            where)
        old = getattr(obj, f.name)
        if type(value) is not type(old) or value != old:
            changes[f.name] = value
    return dataclasses.replace(obj, **changes) if changes else obj

def validate(scene: Scene, src: str) -> None:
    """Check a typed scene against ``BOUNDS``, whole ticks, the memory budget, the channel,
    the controller kind, θ, the operator and the wall (``Scene.__post_init__`` calls it).

    Raises:
      SceneError: naming ``src``, the field, the value and what is accepted.
    """
    # Long: a list of independent checks, each naming its field, read top to bottom.
    def bad(where: str, value: Any, accepted: str) -> SceneError:
        return SceneError(f"{src}: {where} = {excerpt(value)}: {accepted}")

    s, ch, c, w = scene.sim, scene.channel, scene.controller, scene.wall
    for where, (lo, hi, unit) in BOUNDS.items():
        sec, _, key = where.partition(".")
        obj = getattr(scene, sec)
        if key.startswith("nominal."):
            obj, key = obj.nominal, key.removeprefix("nominal.")
            if obj is None:
                continue
        value = getattr(obj, key)
        if not lo <= value <= hi:
            what = "a delay " if sec == "channel" else ""
            lower = "must be >= 0" if lo == 0 else f"must be > 0 (at least {lo:g})"
            raise bad(where, value, f"{what}{lower} and at most {hi:g} {unit}")
    if s.control_dt != 0 and not (s.control_dt >= s.dt and is_whole(s.control_dt, s.dt)
                                  and s.control_dt <= BOUNDS["sim.dt"][1]):
        raise bad("sim.control_dt", s.control_dt,
                  f"must be 0 (the control tick is sim.dt) or a whole multiple of sim.dt = "
                  f"{s.dt} s, at most {BOUNDS['sim.dt'][1]:g} s (it is "
                  f"{s.control_dt / s.dt:.6g} dt)")
    tick, tname = s.tick, s.tick_key  # validated just above
    unit = "dt" if s.control_dt == 0 else "control ticks"
    if s.duration <= 0:
        raise bad("sim.duration", s.duration, "must be > 0 (seconds)")
    if not s.duration / tick <= MAX_TICKS:
        raise bad("sim.duration", s.duration,
                  f"must be at most {MAX_TICKS * tick:.6g} s ({MAX_TICKS} {tname} = {tick} s "
                  "ticks, the most a run counts exactly)")
    if not is_whole(s.duration, tick):
        raise bad("sim.duration", s.duration,
                  f"must be a whole number of {tname} = {tick} "
                  f"(it is {s.duration / tick:.6g} {unit})")
    if s.seed < 0:
        raise bad("sim.seed", s.seed, "must be >= 0")
    if not 1 <= s.log_every <= s.n_steps:
        raise bad("sim.log_every", s.log_every,
                  f"must be a whole number from 1 to the run's {s.n_steps} ticks")
    need, budget = trajectory_bytes(s), memory_budget()
    if need > budget:
        fit = -(-need * s.log_every // budget)
        raise bad("sim.duration", s.duration,
                  f"the trajectory would take {need / 2**30:.3g} GiB ({s.n_logged} kept ticks x "
                  f"{need // s.n_logged} bytes), more than half this machine's memory "
                  f"({budget / 2**30:.3g} GiB); set sim.log_every >= {fit} or shorten the run")
    in_flight = sum(to_ticks(getattr(ch, k), tick) for k in ("T1", "T2"))  # the FIFOs' slots
    if need + in_flight * PACKET_BYTES > budget:
        key = "T1" if ch.T1 >= ch.T2 else "T2"
        raise bad(f"channel.{key}", getattr(ch, key),
                  f"the channel would hold {in_flight} packets in flight (the delays in "
                  f"{tname} = {tick:g} s ticks), about {in_flight * PACKET_BYTES / 2**30:.3g} "
                  f"GiB, more than half this machine's memory ({budget / 2**30:.3g} GiB) with "
                  f"the trajectory; use a longer {tname} or a shorter delay")
    for key in ("T1", "T2"):
        value = getattr(ch, key)
        if not is_whole(value, tick):
            raise bad(f"channel.{key}", value,
                      f"must be a whole number of {tname} = {tick} "
                      f"(it is {value / tick:.6g} {unit}; delays are never rounded)")
    validate_channel(scene, src)  # the network keys of [channel] (issue 10)
    kinds = controllers.specs()
    if c.kind not in kinds:
        raise unknown_kind(c.kind, kinds, src)
    config = kinds[c.kind].config
    if (config is None) != (c.options is None) or (
            config is not None and not isinstance(c.options, config)):
        raise bad("controller.options", c.options,
                  f"must be {'None' if config is None else config.__name__ + '(...)'} "
                  f"for controller.kind = {c.kind!r}")
    for key in ("theta_m", "theta_s"):
        problem = theta_problem(getattr(c, key))
        if problem:
            raise bad(f"controller.{key}", getattr(c, key), problem)
    _validate_human(scene, src, bad)
    if scene.arms.jointed or scene.arms != ArmsConfig():
        _validate_arms(scene, bad)
        return
    if w.angle <= 0 and w.enabled:
        raise bad("wall.angle", w.angle, "must be > 0 rad (the arms start at 0, clear of the wall)")
    if w.angle >= math.pi / 2:
        raise bad("wall.angle", w.angle, "must be < pi/2 rad")

def _validate_arms(scene: Scene, bad: Callable[..., SceneError]) -> None:
    """``[arms]``: a known model; a user's MJCF pair resolved (``_validate_mjcf``); the
    per-joint lists one value a joint (or empty), finite and in bounds; the directions
    non-zero."""
    from mj_teleop.scene.blocks import arm_model

    a = scene.arms
    if a.model not in ARM_KINDS:
        raise bad("arms.model", a.model, f"must be one of {', '.join(ARM_KINDS[:-1])}"
                  + _hint(a.model, ARM_KINDS) + f" (or {ARM_KINDS[-1]!r}, a user's own pair "
                  "from MJCF: arms.file, or arms.master_file and arms.slave_file)")
    changed = [f.name for f in dataclasses.fields(a)
               if getattr(a, f.name) != getattr(ArmsConfig(), f.name)]
    if not a.jointed:
        value = getattr(a, changed[0])
        raise bad(f"arms.{changed[0]}", list(value) if isinstance(value, tuple) else value,
                  "applies to arms with many joints only; set arms.model to "
                  f"{' or '.join(repr(k) for k in ARM_KINDS[1:])} (arms.model = 'single' is "
                  "the single-link pair of [plant])")
    mjcf_only = [k for k in changed if k in MJCF_KEYS]
    if a.model != "mjcf" and mjcf_only:
        value = getattr(a, mjcf_only[0])
        raise bad(f"arms.{mjcf_only[0]}", list(value) if isinstance(value, tuple) else value,
                  f"applies to a user's MJCF only (arms.model = 'mjcf'); arms.model = "
                  f"{a.model!r} is a shipped pair")
    _check_vectors(a, bad)
    _check_coupling(scene, changed, bad)
    if a.model == "mjcf":
        _validate_mjcf(scene, bad)
    model = arm_model(scene)
    _validate_task(a, model, bad)
    n = model.n
    joints = ", ".join(model.slave_joints)
    for key, (lo, hi, unit) in (("q0", (-math.pi, math.pi, "rad")),
                                ("K_m", BOUNDS["controller.K_m"]),
                                ("B_m", BOUNDS["controller.B_m"]),
                                ("K_s", BOUNDS["controller.K_s"]),
                                ("B_s", BOUNDS["controller.B_s"]),
                                ("m_nom", BOUNDS["plant.m_m"])):
        value = getattr(a, key)
        if value and len(value) != n:
            raise bad(f"arms.{key}", list(value),
                      f"must be {n} values, one for each joint of {a.model} ({joints}), "
                      "or empty")
        for v in value:
            if not (math.isfinite(v) and lo <= v <= hi):
                raise bad(f"arms.{key}", list(value),
                          f"each value must be from {lo:g} to {hi:g} {unit}")
    if a.q0:
        _check_q0_in_range(a, model, bad)
    if a.push_joints:
        _check_push_joints(a, model, bad)
    if not (0.0 <= a.wall_friction <= 10.0 and (a.wall_friction == 0.0
                                                 or a.wall_friction >= MIN_FRICTION)):
        raise bad("arms.wall_friction", a.wall_friction,
                  f"must be 0 (frictionless) or from {MIN_FRICTION:g} to 10 (MuJoCo raises a "
                  f"friction below {MIN_FRICTION:g}, its mjMINMU, to that)")
    if a.computed_torque and not a.compensate:
        raise bad("arms.computed_torque", a.computed_torque,
                  "needs arms.compensate = true (the computed torque adds h(q, q̇) to the "
                  "motors as the compensation does); set arms.compensate = true, or "
                  "arms.computed_torque = false")
    _refuse_single_link_keys(scene, bad)

#: ``arms.coupling``'s values: the joints paired one to one, or the tool points.
COUPLINGS = ("joint", "task")
#: ``[arms]`` keys of the task-space coupling alone (``coupling = "task"``).
TASK_KEYS = ("master_q0", "task_axes", "scale", "force_scale", "task_offset", "clutch",
             "posture_K", "posture_B", "task_damping", "task_m_nom", "orientation_K",
             "orientation_B")
#: What the task-space coupling does not take yet (joint-space only), and why.
_JOINT_ONLY = {
    "K_m": "per-joint gains; in task space [controller]'s K_m is every axis's (N/m)",
    "B_m": "per-joint gains; in task space [controller]'s B_m is every axis's (N·s/m)",
    "K_s": "per-joint gains; in task space [controller]'s K_s is every axis's (N/m)",
    "B_s": "per-joint gains; in task space [controller]'s B_s is every axis's (N·s/m)",
    "m_nom": "per-joint nominal inertia; in task space it is arms.task_m_nom, one an axis",
    "computed_torque": "the joint-space computed torque",
    "push_joints": "the operator in joint space; in task space it pushes at the tip "
                   "(arms.push)",
}


def _check_coupling(scene: Scene, changed: list[str], bad: Callable[..., SceneError]
                    ) -> None:
    """``arms.coupling`` known; the task-space keys only with it, and what it does not take
    refused (``_JOINT_ONLY``, ``[controller.nominal]``)."""
    a = scene.arms
    if a.coupling not in COUPLINGS:
        raise bad("arms.coupling", a.coupling, "must be 'joint' (the joints paired one to "
                  "one) or 'task' (the arms coupled at their tool points; their joint "
                  "counts may differ)" + _hint(a.coupling, COUPLINGS))
    task_only = [k for k in changed if k in TASK_KEYS]
    if not a.task and task_only:
        value = getattr(a, task_only[0])
        raise bad(f"arms.{task_only[0]}", list(value) if isinstance(value, tuple) else value,
                  "applies to arms coupled in task space only; set arms.coupling = 'task'")
    if not a.task:
        return
    for key in changed:
        if key in _JOINT_ONLY:
            value = getattr(scene.arms, key)
            raise bad(f"arms.{key}", list(value) if isinstance(value, tuple) else value,
                      f"is joint-space only ({_JOINT_ONLY[key]}); with arms.coupling = "
                      "'task' leave it unset")
    if scene.controller.nominal is not None:
        raise bad("controller.nominal", "a table", "is joint-space only; with arms.coupling "
                  "= 'task' each axis's nominal mass is arms.task_m_nom (empty: the "
                  "diagonal of the task-space inertia at the start)")


def _validate_task(a: ArmsConfig, model: Any, bad: Callable[..., SceneError]) -> None:
    """The task-space coupling's keys (``ArmsConfig``): the axes, the scales, the offset,
    the clutch's times, the posture's gains, the damping, the nominal masses, the
    master's start; under joint coupling, a shipped pair of unlike arms refused (a
    user's: ``mjcf_arms`` refuses it)."""
    if not a.task:
        if model.n_m != model.n:
            raise bad("arms.coupling", a.coupling,
                      f"{a.model}'s master has {model.n_m} joints "
                      f"({', '.join(model.master_joints)}) and its slave {model.n} "
                      f"({', '.join(model.slave_joints)}): joint coupling pairs them one "
                      "to one; couple them at the tool points with arms.coupling = \"task\"")
        return
    axes = a.task_axes
    if not (axes and len(set(axes)) == len(axes) and set(axes) <= set("xyz")
            and "".join(sorted(axes)) == axes):
        raise bad("arms.task_axes", axes, "must be world axes in order, each once: 'xyz', "
                  "or two or one of them for a planar pair (e.g. 'xz')")
    for key, lo, hi in (("scale", 0.01, 100.0), ("force_scale", 0.01, 100.0),
                        ("task_damping", 0.0, 1.0), ("posture_K", 0.0, 1e4),
                        ("posture_B", 0.0, 1e3), ("orientation_K", 0.0, 1e4),
                        ("orientation_B", 0.0, 1e3)):
        v = getattr(a, key)
        if not (math.isfinite(v) and lo <= v <= hi) or (key.endswith("scale") and v == 0):
            raise bad(f"arms.{key}", v, f"must be from {lo:g} to {hi:g}")
    if a.task_offset and len(a.task_offset) != 3:
        raise bad("arms.task_offset", list(a.task_offset),
                  "must be [x, y, z] (m), or empty (the arms' tools as they start)")
    if not all(math.isfinite(v) and abs(v) <= 10.0 for v in a.task_offset):
        raise bad("arms.task_offset", list(a.task_offset),
                  "must be three finite numbers of at most 10 (m)")
    times = a.clutch
    if not all(math.isfinite(t) and t >= 0.0 for t in times) or any(
            t1 <= t0 for t0, t1 in zip(times, times[1:], strict=False)):
        raise bad("arms.clutch", list(times), "must be times (s, >= 0, increasing): "
                  "release, engage, release, ...")
    if a.task_m_nom and (len(a.task_m_nom) != len(axes)
                         or not all(math.isfinite(v) and 1e-6 <= v <= 1e4
                                    for v in a.task_m_nom)):
        raise bad("arms.task_m_nom", list(a.task_m_nom),
                  f"must be {len(axes)} masses (kg, from 1e-6 to 1e4), one for each of "
                  f"arms.task_axes = {axes!r}, or empty (the diagonal of the task-space "
                  "inertia at the start)")
    if a.master_q0 and (len(a.master_q0) != model.n_m or not all(
            math.isfinite(v) and abs(v) <= math.pi for v in a.master_q0)):
        raise bad("arms.master_q0", list(a.master_q0),
                  f"must be {model.n_m} angles (rad, at most pi), one for each master joint "
                  f"({', '.join(model.master_joints)}), or empty (the model's)")
    if (a.orientation_K or a.orientation_B) and model.n < len(axes) + 3:
        raise bad("arms.orientation_K" if a.orientation_K else "arms.orientation_B",
                  a.orientation_K or a.orientation_B,
                  f"holding the slave's orientation needs a joint for each of its "
                  f"{len(axes)} axes and 3 turns, {len(axes) + 3}; the slave has {model.n} "
                  f"({', '.join(model.slave_joints)}): set it to 0 (the orientation free)")
    if len(axes) > model.n or len(axes) > model.n_m:
        raise bad("arms.task_axes", axes,
                  f"{len(axes)} axes, but the master has {model.n_m} joints and the slave "
                  f"{model.n}: each arm needs at least as many joints as axes")


#: ``[arms]``'s points (m, world) and its directions (divided by their length).
_POINTS = ("wall_position", "master_pos", "slave_pos")
_DIRECTIONS = ("wall_normal", "push")


def _check_vectors(a: ArmsConfig, bad: Callable[..., SceneError]) -> None:
    """``[arms]``'s points and directions: [x, y, z] or empty, finite, at most 10; a
    direction at least ``MIN_DIRECTION_LENGTH`` long (shorter, its division by its length
    gave MuJoCo a NaN pose: a crash)."""
    for key in (*_POINTS, *_DIRECTIONS):
        value = getattr(a, key)
        if value and (len(value) != 3 or not all(math.isfinite(v) and abs(v) <= 10.0
                                                  for v in value)):
            raise bad(f"arms.{key}", list(value),
                      "must be [x, y, z], three finite numbers of at most 10 (m), or empty")
        # hypot: the length without squaring (a squared 1e-200 underflows to 0)
        if value and key in _DIRECTIONS and not math.hypot(*value) >= MIN_DIRECTION_LENGTH:
            raise bad(f"arms.{key}", list(value),
                      f"must be a non-zero direction, of length at least "
                      f"{MIN_DIRECTION_LENGTH:g} (it is divided by its length; e.g. "
                      "[1.0, 0.0, 0.0] for +x)")


def _check_push_joints(a: ArmsConfig, model: Any, bad: Callable[..., SceneError]) -> None:
    """``arms.push_joints``: a direction in the master's joint space, one finite number of
    at most 10 a paired master joint, at least ``MIN_DIRECTION_LENGTH`` long (it is
    divided by its length, as ``push``), and not with ``push`` (one operator)."""
    value, n = list(a.push_joints), model.n
    joints = ", ".join(model.master_joints)
    if a.push:
        raise bad("arms.push_joints", value,
                  f"the operator acts at the master's tip along arms.push = {list(a.push)} "
                  "or in the master's joint space along arms.push_joints, not both: give "
                  "one of them")
    if len(value) != n or not all(math.isfinite(v) and abs(v) <= 10.0 for v in value):
        raise bad("arms.push_joints", value,
                  f"must be {n} finite numbers of at most 10, one for each joint of the "
                  f"master ({joints}): a direction in its joint space, or empty")
    if not math.hypot(*value) >= MIN_DIRECTION_LENGTH:
        raise bad("arms.push_joints", value,
                  f"must be a non-zero direction, of length at least "
                  f"{MIN_DIRECTION_LENGTH:g} (it is divided by its length; e.g. "
                  f"{[1.0] + [0.0] * (n - 1)} for the first joint)")


def _check_q0_in_range(a: ArmsConfig, model: Any, bad: Callable[..., SceneError]) -> None:
    """``arms.q0`` within each limited joint's range, the master's (at sign x q0) and the
    slave's: MuJoCo would start the arm inside its limit, the limit's constraint pushing it
    out at the first step (not the start the scene asked for)."""
    from mj_teleop.errors import DependencyNotInstalled
    from mj_teleop.plant.arms import joint_ranges

    try:
        ranges = joint_ranges(model)
    except DependencyNotInstalled:  # the run says so, naming the extra
        return
    for i, q in enumerate(a.q0):
        for joint, sign in ((model.slave_joints[i], 1.0),
                            *(() if a.task else ((model.master_joints[i],
                                                  model.master_signs[i]),))):
            if joint not in ranges:
                continue
            lo, hi, unit = ranges[joint]
            if not lo <= sign * q <= hi:
                raise bad("arms.q0", list(a.q0),
                          f"value {i}, {q:g}, puts joint {joint!r} at {sign * q:g} {unit}, "
                          f"outside its range [{lo:g}, {hi:g}] {unit} (the model's limit); "
                          "each value must be within its joint's range, or leave arms.q0 "
                          "empty for the model's start")


#: The keys of the single-link pair that arms with many joints do not read, and what does
#: (``_refuse_single_link_keys``).
_SINGLE_LINK_KEYS = {
    "plant.m_m": "each arm's inertia is its MJCF's (the laws' nominal inertia: arms.m_nom, "
                 "empty: the diagonal of M(q0))",
    "plant.m_s": "each arm's inertia is its MJCF's (the laws' nominal inertia: arms.m_nom, "
                 "empty: the diagonal of M(q0))",
    "plant.c_m": "each joint's damping is its MJCF's (and the laws' nominal damping)",
    "plant.c_s": "each joint's damping is its MJCF's (and the laws' nominal damping)",
    "plant.link_length": "the links are the MJCF's",
    "wall.angle": "the wall is arms.wall_position and arms.wall_normal (empty: the model's)",
}


def _refuse_single_link_keys(scene: Scene, bad: Callable[..., SceneError]) -> None:
    """A single-link key set (unlike its default) on arms with many joints, which do not
    read it: refused, naming what applies instead, as an ``[arms]`` key on the single-link
    pair is.  A key at its default passes (a run folder's scene.toml writes them all).
    ``[controller.nominal]`` (every joint of a side believes its m̂, ĉ) and ``arms.m_nom``
    (the laws' nominal inertia, one a joint) are exclusive."""
    from mj_teleop.scene.schema import PlantConfig, WallConfig

    model = f"arms.model = {scene.arms.model!r}"
    for where, instead in _SINGLE_LINK_KEYS.items():
        sec, _, key = where.partition(".")
        default = PlantConfig() if sec == "plant" else WallConfig()
        value = getattr(getattr(scene, sec), key)
        if value != getattr(default, key):
            raise bad(where, value, f"has no effect on arms with many joints ({model}): "
                      f"{instead}; remove it (or set it to its default, {getattr(default, key)})")
    if scene.controller.nominal is not None and scene.arms.m_nom:
        raise bad("arms.m_nom", list(scene.arms.m_nom),
                  "and [controller.nominal] both set the laws' nominal inertia; set one "
                  "(arms.m_nom: the laws' alone, one a joint; [controller.nominal]: what "
                  "the observers and the laws believe, one value a side for every joint)")


#: What each key a user's MJCF pair must give is (``_validate_mjcf``).
_MJCF_REQUIRED = {
    "wall_position": "[x, y, z] (m, world), the centre of the wall plate's face",
    "wall_normal": "[x, y, z], the plate's normal, pointing away from the slave",
    "push": "[x, y, z], the direction of the operator's force at the master's tip (or "
            "arms.push_joints, a direction in the master's joint space)",
    "master_tip": "a site or body of the master (where the operator pushes)",
    "slave_tip": "a site or body of the slave (its tool point, logged)",
}


def _validate_mjcf(scene: Scene, bad: Callable[..., SceneError]) -> None:
    """A user's pair (``arms.model = "mjcf"``): its file or files, readable, and every key
    it has no default for; what the files hold is resolved by ``blocks.arm_model``."""
    from mj_teleop.scene.files import file_sha256, resolve_file

    a = scene.arms
    two = a.master_file or a.slave_file
    if a.file and two:
        key = "master_file" if a.master_file else "slave_file"
        raise bad(f"arms.{key}", getattr(a, key),
                  "give either arms.file (one MJCF holding both arms) or arms.master_file "
                  f"and arms.slave_file (one each), not both (arms.file = {a.file!r})")
    if not a.file and not two:
        raise bad("arms.file", a.file,
                  "arms.model = 'mjcf' needs arms.file (one MJCF holding both arms, a path "
                  "relative to the scene file), or arms.master_file and arms.slave_file")
    for key in ("master_file", "slave_file"):
        if two and not getattr(a, key):
            other = "slave_file" if key == "master_file" else "master_file"
            raise bad(f"arms.{key}", "", f"required with arms.{other}: the MJCF of the "
                      f"{key.split('_')[0]} arm (the same file as arms.{other} for two alike)")
    src = str(scene.path) if scene.path else "<scene>"
    for key in a.file_keys:  # a missing file is said before what else is missing
        file_sha256(resolve_file(getattr(a, key), scene.path), f"{src}: arms.{key}")
    for key in ("master_pos", "slave_pos"):
        if getattr(a, key) and not two:
            raise bad(f"arms.{key}", list(getattr(a, key)),
                      "applies to two files (arms.master_file, arms.slave_file): place "
                      "arms.file's arms in the file itself")
    for key, what in _MJCF_REQUIRED.items():
        if key == "push" and a.push_joints:  # the operator in joint space instead
            continue
        if not getattr(a, key):
            value = getattr(a, key)
            raise bad(f"arms.{key}", list(value) if isinstance(value, tuple) else value,
                      f"required with arms.model = 'mjcf' (a user's pair has no default): "
                      f"{what}")
    if not 0.0 <= a.wall_half_size <= 10.0:
        raise bad("arms.wall_half_size", a.wall_half_size,
                  "must be from 0 to 10 m (the plate's half width; 0: "
                  f"{MJCF_WALL_HALF_SIZE} m)")
    for key in ("file_sha256", "master_file_sha256", "slave_file_sha256"):
        value = getattr(a, key)
        if value and not getattr(a, key.removesuffix("_sha256")):
            raise bad(f"arms.{key}", value, f"pins arms.{key.removesuffix('_sha256')}, "
                      "which is not given")


_PROBABILITIES = ("loss", "ge_p", "ge_r", "ge_loss_good", "ge_loss_bad")

def validate_channel(scene: Any, src: str) -> None:
    """Check every [channel] key but T1, T2 (which ``scene._validate`` checks).

    Raises:
      SceneError: naming the file, the field, the value and what is accepted.
    """
    ch, sim = scene.channel, scene.sim
    for d in (TO_SLAVE, TO_MASTER):
        def bad(key: str, accepted: str, d: int = d) -> SceneError:
            v = getattr(ch, key)
            side = f"the {DIRECTION_LABELS[d]} value: " if isinstance(v, tuple) else ""
            return SceneError(f"{src}: channel.{key} = {_show(v)}: {side}{accepted}")

        def get(key: str, d: int = d) -> Any:
            return link_value(ch, key, d)

        model = get("model")
        if model not in MODELS:
            raise bad("model", f"must be one of {', '.join(MODELS)}{_hint(model, MODELS)}")
        dist = get("distribution")
        if dist not in DISTRIBUTIONS:
            raise bad("distribution",
                      f"must be one of {', '.join(DISTRIBUTIONS)}{_hint(dist, DISTRIBUTIONS)}")
        if not 0 <= get("jitter") <= MAX_DELAY:
            raise bad("jitter", "must be >= 0 and at most "
                      f"{MAX_DELAY:g} s (the scale of the jitter distribution)")
        if get("shape") <= 0:
            raise bad("shape", "must be > 0 (the gamma or pareto shape)")
        for key in _PROBABILITIES:
            if not 0.0 <= get(key) <= 1.0:
                raise bad(key, "a probability must be in [0, 1]")
        if get("packet_period") < 1:
            raise bad("packet_period", "must be >= 1 (control ticks between packets)")
        if model == "trace":
            if not get("trace"):
                raise bad("trace", 'model = "trace" needs trace = a CSV of send time, delay '
                          "(a path relative to the scene file, or a shipped trace's name)")
            path = trace_path(get("trace"), scene.path)
            t, _ = load_delay_trace(path, f"{src}: channel.trace", get("trace_sha256"))
            span, need = float(t[-1] - t[0]), (sim.n_steps - 1) * sim.tick
            if span < need - TICK_TOL * max(1.0, need):
                raise SceneError(
                    f"{src}: channel.trace = {str(path)!r}: the trace covers {span:g} s of send "
                    f"times, the run sends until {need:g} s (sim.duration = {sim.duration:g}); "
                    "a trace is not looped: give a longer trace or a shorter run")

def _show(v: Any) -> str:
    return repr(list(v)) if isinstance(v, tuple) else repr(v)

def _hint(value: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(value), choices, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""

def _validate_human(scene: Scene, src: str, bad: Callable[..., SceneError]) -> None:
    # Long: a list of independent checks, each naming its field, read top to bottom.
    s, h = scene.sim, scene.human
    tick, tname = s.tick, s.tick_key
    nyquist = 0.5 / tick  # the profile is sampled at the control tick
    if h.kind not in HUMAN_KINDS:
        raise bad("human.kind", h.kind, f"must be one of {', '.join(HUMAN_KINDS)}")
    if h.profile not in PROFILES:
        close = difflib.get_close_matches(h.profile, PROFILES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise bad("human.profile", h.profile, f"must be one of {', '.join(PROFILES)}{hint}")
    if h.kind == "impedance" and h.K_h == 0:
        raise bad("human.K_h", h.K_h, "an impedance operator needs K_h > 0 (N·m/rad; N/m "
                  "at the master's tip with arms with many joints, N·m/rad with "
                  "arms.push_joints)")

    def below_nyquist(key: str, f: float) -> None:
        if f >= nyquist:
            raise bad(f"human.{key}", f, f"is at or above the Nyquist rate of {tname} = {tick} s "
                      f"(must be < {nyquist:g} Hz, 1/(2 x {tname}))")

    if h.profile in ("step", "ramp") and h.t_start >= s.duration:
        raise bad("human.t_start", h.t_start,
                  f"the push would start after the run ends (sim.duration = {s.duration} s); "
                  "must be < sim.duration")
    if h.profile == "ramp":
        if h.rise < 0:
            raise bad("human.rise", h.rise, "must be >= 0 (seconds)")
        if 0 <= h.t_stop <= h.t_start:
            raise bad("human.t_stop", h.t_stop,
                      f"the push would end before it starts (human.t_start = {h.t_start} s); "
                      "must be > human.t_start, or < 0 for never")
    if h.profile == "sine":
        if h.frequency < 0:
            raise bad("human.frequency", h.frequency, "must be >= 0 (Hz)")
        below_nyquist("frequency", h.frequency)
    if h.profile == "multisine":
        if not h.frequencies or any(f <= 0 for f in h.frequencies):
            raise bad("human.frequencies", list(h.frequencies),
                      "a multisine needs a non-empty list of positive frequencies (Hz)")
        below_nyquist("frequencies", max(h.frequencies))
    if h.profile == "chirp":
        for key in ("f0", "f1", "t1"):
            if getattr(h, key) <= 0:
                raise bad(f"human.{key}", getattr(h, key), "must be > 0")
        below_nyquist("f0", h.f0)
        below_nyquist("f1", h.f1)
    trace = None
    if h.profile == "trace":
        if not h.file:
            raise bad("human.file", h.file, "a trace profile needs file = a CSV of t, value")
        # Read it now so that a bad trace fails at load, before anything is written.
        trace = load_trace(scene.trace_path(), src, h.file_sha256)
        t_end = (s.n_steps - 1) * s.tick
        if trace[0][0] > 0 or trace[0][-1] < t_end:
            warnings.warn(f"{src}: human.file = {excerpt(h.file)}: the trace covers "
                          f"{trace[0][0]:g}-{trace[0][-1]:g} s, not the whole run (0-{t_end:g} s); "
                          "it is held at its ends", SceneWarning, stacklevel=2)
    # The operator's peak command, against the torque bound the run enforces.
    peak = _profile_peak(h, trace)
    command_peak = h.K_h * peak if h.kind == "impedance" else peak
    if not command_peak <= LIMITS["torque"]:
        key = {"trace": "file", "sine": "amplitude", "multisine": "amplitude",
               "chirp": "amplitude"}.get(h.profile, "value")
        what = "K_h times the intended angle" if h.kind == "impedance" else "the human torque"
        raise bad(f"human.{key}", getattr(h, key),
                  f"{what} would peak at {command_peak:.3g} N*m, beyond the bound "
                  f"{LIMITS['torque']:g} N*m of any signal of a run (scene.LIMITS)")

def _profile_peak(h: HumanConfig, trace: tuple[np.ndarray, np.ndarray] | None) -> float:
    """An upper bound of |profile(t)| (N·m, or rad for an impedance operator's intent)."""
    if h.profile in ("constant", "step", "ramp"):
        return abs(h.value)
    if h.profile in ("sine", "chirp"):
        return abs(h.offset) + abs(h.amplitude)
    if h.profile == "multisine":
        return abs(h.offset) + len(h.frequencies) * abs(h.amplitude)
    return float(np.max(np.abs(trace[1]))) if trace is not None else 0.0


def unknown_kind(kind: str, kinds: Mapping[str, Any], src: str) -> SceneError:
    """The SceneError (returned, not raised) for a ``controller.kind`` not in ``kinds``:
    the valid kinds, the closest one and where more come from."""
    close = difflib.get_close_matches(kind, list(kinds), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return SceneError(f"{src}: controller.kind = {excerpt(kind)}: must be one of "
                      f"{', '.join(kinds)}{hint} (others come from installed packages' "
                      f"{controllers.ENTRY_POINT_GROUP!r} entry points)")
