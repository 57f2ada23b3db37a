"""``mj-teleop analyze``: Llewellyn's criteria and transparency of a scene (section 4).

The command's edge of ``mj_teleop.analysis`` (STYLE.md §2, §4, §12): parse
the flags, check them, call ``scene.analysis.analyze_scene`` (and
``scene.analysis.stability_map``), then ``save`` what they return:
``hybrid.npz``, ``stability.json``, ``llewellyn.png``, ``transparency.png``
(and ``map.npz``, ``map.png``), each through a temporary file and
``os.replace`` so that no partial file is ever left.

Usage::

    mj-teleop analyze [SCENE] [--out DIR] [--set section.key=value ...]
                      [--model MODEL] [--w-min W] [--w-max W]
                      [--points N] [--paper-band] [--delay nominal|mean|max]
                      [--map --map-x KEY --map-x-range A B
                             --map-y KEY --map-y-range A B --map-points N]

``--model`` is any model with rows (``analysis.LINEAR_MODELS``): the closed
form for smc, pd, smc_boundary, the rows otherwise (``analysis.generic``).

Map keys are any numeric ``plant.*``, ``channel.*``, ``controller.*`` or
``controller.nominal.*`` key, or an alias that sets both sides at once:
``controller.theta`` (θ_m and θ_s), ``channel.T`` (T1 and T2),
``controller.K``, ``controller.B``, ``controller.L``, ``controller.K_sw``.
The analysis is continuous-time, so map values bypass the scene's
whole-multiple-of-``dt`` rule for delays (a ``--set`` delay is still checked).

Arms with many joints (``arms.model`` other than ``single``): each paired joint's
two-port in free motion, as above, in ``joints/<i>-<name>/`` (``--model`` as above;
``--map`` each joint's map there, over [channel] and [controller] keys), and the 2n-joint
loop linearised where the run rests (``--at T``): ``stability.json`` holds its verdict
or why none, and each joint's summary (``jointed_analysis``).  On every arm, the paper's
pair included, the scene's own-loop verdict is that linearised loop's
(``jointed_analysis.own_loop``).  Arms coupled in task space (``arms.coupling =
"task"``) meet at their tools, not joint by joint: no joint's two-port (``--map``
refused), the own-loop verdict of the task-space loop alone.

Size: ``analysis.check_analysis_size`` refuses, with the estimate and before
anything is computed, a grid or map above ``budget.memory_budget()`` (half
this machine's memory, the budget a run has).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from typing import Any

import numpy as np

from mj_teleop.analysis import (
    LINEAR_MODELS,
    SceneAnalysis,
    check_analysis_size,
    frequency_grid,
)
from mj_teleop.analysis.delays import DELAY_CHOICES, MAX_QUANTILE
from mj_teleop.controllers import get_spec
from mj_teleop.errors import SceneError, renamed_parameters
from mj_teleop.scene import load_scene
from mj_teleop.scene.analysis import analyze_scene, check_map_axis, stability_map

__all__ = ["add_analyze_parser", "analyze_main", "FLAGS", "PAPER_BAND"]

DEFAULT_BAND = (1e-3, 1e3)
PAPER_BAND = (1e-3, 0.5)  # Fig. 6: 0 < ω ≤ 0.5 rad/s, from 1e-3 on a log grid
DEFAULT_POINTS = 2000
MAP_DEFAULTS = ("controller.theta", (0.0, 0.95), "channel.T", (0.0, 1.0), 20)

#: The library's parameter names as this command's flags.
FLAGS = {"w_min": "--w-min", "w_max": "--w-max", "points": "--points",
         "map_points": "--map-points", "x_key": "--map-x", "y_key": "--map-y"}


def add_analyze_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``analyze`` to the CLI's subparsers; it runs ``analyze_main``."""
    from mj_teleop.cli._common import add_scene_arguments

    p = subparsers.add_parser(
        "analyze", help="Llewellyn's absolute stability and transparency of a scene (section 4)",
        description="Hybrid matrix (29), Llewellyn's criteria (section 4.1) and transmitted "
                    "impedance (30)-(33) of the scene's linear closed loop.")
    add_scene_arguments(p, "-analyze")
    p.add_argument("--model", choices=list(LINEAR_MODELS), default=None,
                   help="closed-loop model (default: the scene's controller.kind)")
    p.add_argument("--w-min", type=float, default=None, metavar="W",
                   help=f"lowest ω, rad/s (default {DEFAULT_BAND[0]:g})")
    p.add_argument("--w-max", type=float, default=None, metavar="W",
                   help=f"highest ω, rad/s (default {DEFAULT_BAND[1]:g}; at most the "
                        "Nyquist rate pi/sim.dt, or pi/sim.control_dt when set)")
    p.add_argument("--points", type=int, default=DEFAULT_POINTS, metavar="N",
                   help=f"log-spaced frequencies (default {DEFAULT_POINTS})")
    p.add_argument("--delay", choices=list(DELAY_CHOICES), default="max",
                   help="over a varying channel (jitter, trace, loss, packet period), the "
                        "constant delay the analysis takes: the nominal T1, T2, the mean or "
                        f"the max (the {MAX_QUANTILE:g} quantile of an unbounded jitter) "
                        "delay of the sample each side holds (default max)")
    p.add_argument("--paper-band", action="store_true",
                   help=f"the paper's band of Fig. 6, {PAPER_BAND[0]:g}-{PAPER_BAND[1]:g} rad/s")
    p.add_argument("--map", action="store_true",
                   help="also map the absolutely-stable region over two scene keys")
    x_key, x_range, y_key, y_range, n = MAP_DEFAULTS
    p.add_argument("--map-x", default=x_key, metavar="KEY",
                   help=f"map x key (default {x_key}: theta_m and theta_s together)")
    p.add_argument("--map-x-range", type=float, nargs=2, default=list(x_range),
                   metavar=("A", "B"), help=f"default {x_range[0]:g} {x_range[1]:g}")
    p.add_argument("--map-y", default=y_key, metavar="KEY",
                   help=f"map y key (default {y_key}: T1 and T2 together)")
    p.add_argument("--map-y-range", type=float, nargs=2, default=list(y_range),
                   metavar=("A", "B"), help=f"default {y_range[0]:g} {y_range[1]:g}")
    p.add_argument("--map-points", type=int, default=n, metavar="N",
                   help=f"grid points per map axis (default {n})")
    p.add_argument("--at", type=float, default=None, metavar="T",
                   help="the time (s) of the run to linearise the scene's own loop at, "
                        "on MuJoCo's numbers (default: just before the operator's release, "
                        "or the run's end)")
    p.set_defaults(func=analyze_main)
    return p


def resolve_band(args: argparse.Namespace) -> tuple[float, float]:
    if args.paper_band:
        if args.w_min is not None or args.w_max is not None:
            raise SceneError(f"--paper-band sets the band to {PAPER_BAND[0]:g}-{PAPER_BAND[1]:g} "
                             "rad/s: give either --paper-band or --w-min/--w-max")
        return PAPER_BAND
    w_min = DEFAULT_BAND[0] if args.w_min is None else args.w_min
    w_max = DEFAULT_BAND[1] if args.w_max is None else args.w_max
    return w_min, w_max


def _map_axis(args: argparse.Namespace, axis: str) -> tuple[str, np.ndarray]:
    key = getattr(args, f"map_{axis}")
    a, b = getattr(args, f"map_{axis}_range")
    if not a < b:
        raise SceneError(f"--map-{axis}-range = {a:g} {b:g}: need A < B")
    values = np.linspace(a, b, args.map_points)
    check_map_axis(key, values, f"--map-{axis}")
    return key, values


def _analyze_jointed(args: argparse.Namespace, scene: Any) -> int:
    """``analyze`` of arms with many joints: each paired joint as section 4's two-port in
    free motion (``joints/<i>-<name>/``, as a single-link pair's folder), and the
    2n-joint loop linearised where the run rests (``--at``): ``stability.json`` holds the
    verdict or why none, and each joint's summary."""
    import json

    from mj_teleop.cli._common import output_dir, progress
    from mj_teleop.files import atomic_write_text
    from mj_teleop.jointed_analysis import joint_maps, joint_twoports, own_loop
    from mj_teleop.runfolder import OutputFolder, write_status

    _check_at(args, scene)
    model = _linear_model(args, scene)
    with renamed_parameters(FLAGS):  # before any allocation
        check_analysis_size(args.points, args.map_points if args.map else None)
        w = frequency_grid(*resolve_band(args), args.points, dt=scene.sim.tick,
                           dt_name=scene.sim.tick_key)
    if scene.arms.task and args.map:
        raise SceneError(f"{scene.path or scene.name}: arms.coupling = 'task': --map varies "
                         "a joint's two-port numbers, and in task space there is no joint "
                         "pairing to vary; analyze gives the task-space loop's own verdict "
                         "(drop --map), or arms.coupling = 'joint' pairs alike arms")
    map_axes = _map_axes(args, scene) if args.map else None
    folder = OutputFolder(output_dir(args, scene.name), "analyze")
    with renamed_parameters(FLAGS):
        joints = None if scene.arms.task else joint_twoports(scene, w, model, args.delay)
        maps = (joint_maps(scene, *map_axes[0], *map_axes[1], w, model)
                if map_axes is not None else ())
    with progress(args, f"analyze {scene.name}: the run") as bar:
        own = own_loop(scene, args.at, bar)
    verdict, at = own.verdict, own.at
    result = {"scene": scene.name, "arms": scene.arms.model, "kind": scene.controller.kind,
              **own.to_json_dict()}
    result["joints"] = _joints_summary(joints, model)
    with folder as tmp:
        for i, (name, report) in enumerate(zip(joints.names, joints.analyses, strict=True)
                                           if joints is not None else ()):
            report.save(tmp / _joint_folder(i, name))
            if maps:
                maps[i].save(tmp / _joint_folder(i, name))
        atomic_write_text(tmp / "stability.json", json.dumps(result, indent=2) + "\n")
        write_status(tmp, "analyze", "ok")
    _print_jointed(scene, result, verdict, joints, at)
    for i, m in enumerate(maps):
        print(f"joint {i} ({joints.names[i]}) map: {int(m.stable.sum())} of {m.stable.size} "
              f"points of {m.x_key} x {m.y_key} absolutely stable")
    print(f"wrote {folder.out}/stability.json" + ("" if joints is None else
                                                  f" and {folder.out}/joints/"))
    return 0


def _map_axes(args: argparse.Namespace, scene: Any) -> tuple:
    """``((x_key, x), (y_key, y))`` of ``--map``, every flag checked (on arms with many
    joints a key of the arm's own numbers is refused too)."""
    if not (isinstance(args.map_points, int) and args.map_points >= 2):
        raise SceneError(f"--map-points = {args.map_points!r}: need a whole number >= 2")
    if scene.arms.jointed:
        from mj_teleop.jointed_analysis import check_joint_map_key

        for axis in "xy":
            check_joint_map_key(scene, getattr(args, f"map_{axis}"), f"--map-{axis}")
    return (_map_axis(args, "x"), _map_axis(args, "y"))


def _check_at(args: argparse.Namespace, scene: Any) -> None:
    if args.at is not None and not 0.0 <= args.at < scene.sim.duration:
        raise SceneError(f"--at = {args.at!r}: must be a time of the run, from 0 to below "
                         f"sim.duration = {scene.sim.duration:g} s")


def _linear_model(args: argparse.Namespace, scene: Any) -> str:
    """``--model``, or the scene's kind's first linear model; a kind without one (tdpa)
    is refused before anything is computed, on every arm."""
    model = args.model or next(iter(get_spec(scene.controller.kind).linear_models),
                               scene.controller.kind)
    if model not in LINEAR_MODELS:  # an architecture without a linear model
        raise SceneError(f"controller.kind = {model!r}: this architecture has no linear model "
                         f"for the analysis; give --model one of {', '.join(LINEAR_MODELS)} "
                         "(mj-teleop identify still measures its hybrid matrix)")
    return model


#: ``stability.json``'s ``joints.reason`` of a scene coupled in task space.
_TASK_JOINTS = ("arms.coupling = 'task': the arms meet at their tools, not joint by joint, so "
               "there is no joint's two-port; the task-space loop's own verdict is above")


def _joints_summary(joints: Any, model: str) -> dict:
    """``stability.json``'s ``joints``: each joint's two-port verdicts (none in task
    space, ``joints`` None: ``_TASK_JOINTS`` says why)."""
    if joints is None:
        return {"model": model, "reason": _TASK_JOINTS, "n_joint_free_growth": None,
                "each": []}
    growth = joints.free_growth
    return {"model": model, "reason": "",
            "n_joint_free_growth": growth if np.isfinite(growth) else None,
            "each": [{"name": name, "folder": _joint_folder(i, name),
                      "absolutely_stable": a.result.absolutely_stable,
                      "free_loop_stable": a.stable}
                     for i, (name, a) in enumerate(zip(joints.names, joints.analyses,
                                                       strict=True))]}


def _joint_folder(i: int, name: str) -> str:
    """``joints/<i>-<name>``, the joint's name kept to letters, digits, ``.``, ``_`` and
    ``-`` (a model's names may hold any character, ``/`` included)."""
    return f"joints/{i}-" + re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _print_jointed(scene: Any, result: dict, verdict: Any, joints: Any,
                   at: float | None) -> None:
    """The command's lines: each joint's two-port, the coupled free loop, the verdict (in
    task space, ``joints`` None, the verdict alone)."""
    for report in joints.analyses if joints is not None else ():
        for line in report.summary_lines():
            print(line)
    g = joints.free_growth if joints is not None else math.nan
    if np.isfinite(g):
        print(f"the {len(joints.names)}-joint free loop (the full inertia, the tick): "
              f"rightmost root {g:+.3g} 1/s, {'grows' if g > 0 else 'decays'}")
    where = ("" if at is None else
             f" at t = {at:g} s ({'in' if result['contact'] else 'no'} contact)")
    word = {True: "grows", False: "settles", None: "no verdict"}[result["grows"]]
    print(f"{scene.name} ({scene.arms.model}, {scene.controller.kind}), the linearised "
          f"loop{where}: {word}" + (f" ({result['reason']})" if result["reason"] else ""))
    if verdict.oscillation is not None:
        r = verdict.oscillation
        print(f"  rightmost oscillation: {r.real:+.3g} 1/s at {r.imag:.4g} rad/s")


def analyze_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop analyze``; every input is checked before anything is computed."""
    from mj_teleop.cli._common import output_dir, progress
    from mj_teleop.runfolder import OutputFolder, write_status

    scene = load_scene(args.scene, args.overrides)
    if scene.arms.jointed:
        return _analyze_jointed(args, scene)
    _check_at(args, scene)
    folder = OutputFolder(output_dir(args, scene.name), "analyze")
    model = _linear_model(args, scene)
    with renamed_parameters(FLAGS):  # before any allocation
        check_analysis_size(args.points, args.map_points if args.map else None)
    with renamed_parameters(FLAGS):
        w = frequency_grid(*resolve_band(args), args.points, dt=scene.sim.tick,
                           dt_name=scene.sim.tick_key)
    if args.map:
        map_axes = _map_axes(args, scene)

    with renamed_parameters(FLAGS):
        report: SceneAnalysis = analyze_scene(scene, w, model, args.delay)
        smap = None
    from mj_teleop.jointed_analysis import own_loop

    # the scene's own loop where its run rests, on MuJoCo's numbers (the n = 1 pair)
    with progress(args, f"analyze {scene.name}: the run") as bar:
        own = own_loop(scene, args.at, bar)
    report = dataclasses.replace(report, own_loop=own.to_json_dict())
    with renamed_parameters(FLAGS):
        if args.map:
            (xk, xv), (yk, yv) = map_axes
            smap = stability_map(scene, xk, xv, yk, yv, w, model)

    with folder as tmp:
        written = report.save(tmp)
        if smap is not None:
            written += smap.save(tmp)
        write_status(tmp, "analyze", "ok")
    out = folder.out
    for line in report.summary_lines():
        print(line)
    if smap is not None:
        n_ok = int(smap.stable.sum())
        print(f"map: {n_ok} of {smap.stable.size} points of {smap.x_key} x {smap.y_key} "
              "absolutely stable")
    print(f"wrote {out}/" + ", ".join(p.name for p in written))
    return 0
