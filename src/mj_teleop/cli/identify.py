"""``mj-teleop identify``: measure the hybrid matrix from MuJoCo runs (``mj_teleop.identify``)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from mj_teleop.analysis import LINEAR_MODELS
from mj_teleop.errors import SceneError, renamed_parameters
from mj_teleop.identify import (
    check_size,
    default_w_min,
    experiment_plan,
    identify,
    multisine_lines,
)
from mj_teleop.scene import load_scene

__all__ = ["add_identify_parser", "FLAGS", "identify_main"]

#: The library's parameter names as this command's flags.
FLAGS = {"w_min": "--w-min", "w_max": "--w-max", "n_lines": "--lines", "periods": "--periods"}


def add_identify_parser(sub: Any) -> None:
    """Add ``identify`` (the scene flags, the multisine's band, lines, periods and amplitude,
    ``--model``) to the CLI's subparsers; it runs ``identify_main``."""
    from mj_teleop.cli._common import add_scene_arguments

    p = sub.add_parser("identify", help="measure the hybrid matrix from MuJoCo runs and "
                                        "compare it with the analysis")
    add_scene_arguments(p, "-identify")
    p.add_argument("--w-min", type=float, default=None,
                   help="rad/s (default 0.05; 0.5 on arms with many joints, which run two "
                        "experiments a joint)")
    p.add_argument("--w-max", type=float, default=5.0,
                   help="rad/s (default 5; below the Nyquist rate pi/sim.dt, or "
                        "pi/sim.control_dt when set)")
    p.add_argument("--lines", type=int, default=20, help="about how many multisine lines")
    p.add_argument("--periods", type=int, default=3, help="analysed periods after one settling")
    p.add_argument("--amplitude", type=float, default=0.005, help="N*m per line")
    p.add_argument("--model", default=None, choices=list(LINEAR_MODELS),
                   help="analytic model (default: the architecture's exact one: smc_boundary "
                        "for smc, pd for pd; none for an architecture without a linear model)")
    p.set_defaults(func=identify_main)


def identify_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop identify``; every input is checked before anything runs."""
    from mj_teleop.cli._common import output_dir, progress
    from mj_teleop.runfolder import OutputFolder, write_status

    if args.periods < 2:
        raise SceneError(f"--periods = {args.periods}: need >= 2 (coherence needs segments)")
    if not (math.isfinite(args.amplitude) and args.amplitude > 0):
        raise SceneError(f"--amplitude = {args.amplitude}: must be finite and > 0 N*m")
    scene = load_scene(args.scene, args.overrides)
    if args.w_min is None:
        args.w_min = default_w_min(scene)
    with renamed_parameters(FLAGS):  # validate first
        period, k = multisine_lines(args.w_min, args.w_max, args.lines, scene.sim.tick)
        check_size(scene, period, args.periods, len(k))
    folder = OutputFolder(output_dir(args, scene.name), "identify")
    if not getattr(args, "quiet", False):  # what it will simulate, before it does (the bar
        # adds its ETA)
        count, seconds = experiment_plan(scene, period, args.periods)
        ticks = count * round(seconds / scene.sim.tick)
        print(f"mj-teleop identify {scene.name}: {count} experiments of {seconds:g} s "
              f"simulated ({ticks:,} control ticks), the band from --w-min {args.w_min:g} "
              "rad/s", file=sys.stderr)
    with progress(args, f"identify {scene.name}") as bar:
        result = identify(scene, args.model, args.w_min, args.w_max, args.lines,
                          args.periods, args.amplitude, progress=bar)
    summary = result.summary()
    with folder as tmp:
        paths = result.save(tmp)
        write_status(tmp, "identify", "ok")
    out = folder.out
    if scene.arms.jointed:
        _print_joints(scene, result, summary, [p.name for p in paths], out)
        return 0
    sliding = (f"; max |s|/phi = {result.max_sliding:.3g}"
               if math.isfinite(result.max_sliding) else "")  # smc's sliding variable only
    print(f"mj-teleop identify {scene.name}: {scene.controller.kind} vs the '{result.model}' "
          f"model, {len(result.w)} lines over {result.w[0]:.3g}-{result.w[-1]:.3g} rad/s"
          f"{sliding}")
    _print_entries(summary, "  ")
    print(f"wrote {out}/identify.npz, identify.json, identify.png")
    return 0


def _print_entries(summary: dict, indent: str, sampled: dict | None = None) -> None:
    """Each h_ij's lines and max errors (and, given ``sampled``, the max relative error
    against the sampled n-joint loop)."""
    for key in ("h11", "h21", "h12", "h22"):
        e = summary[key]
        if e["lines_used"]:
            extra = ("" if sampled is None or sampled[key] is None
                     else f"; {sampled[key]:.2g} of the n-joint loop's")
            print(f"{indent}{key}: {e['lines_used']:2d} lines with coherence > 0.99, "
                  f"max error {e['max_abs_db_error']:.3f} dB, {e['max_abs_deg_error']:.2f} deg"
                  f"{extra}")
        else:
            print(f"{indent}{key}: no line with coherence > 0.99")


def _print_joints(scene: Any, result: Any, summary: dict, names: list[str], out: Any) -> None:
    """``identify_main``'s report of a scene of arms with many joints, joint by joint (task
    axis by task axis in task space)."""
    what = "axis" if scene.arms.task else "joint"
    many = "axes" if scene.arms.task else "joints"
    growth = summary["free_loop_growth"]
    print(f"mj-teleop identify {scene.name}: {scene.controller.kind} vs the '{result.model}' "
          f"model on each of {len(result.joints)} {many}, {len(result.w)} lines over "
          f"{result.w[0]:.3g}-{result.w[-1]:.3g} rad/s"
          + ("" if growth is None else f"; the sampled free loop's rightmost root "
             f"{growth:+.3g} 1/s"))
    for joint in summary["joints"]:
        sliding = (f", max |s|/phi = {joint['max_sliding_over_phi']:.3g}"
                   if joint["max_sliding_over_phi"] is not None else "")
        cross = max(joint["cross_coupling"].values())
        print(f"  {what} {joint['joint']} ({joint['name']}){sliding}; the other {many}' "
              f"velocity up to {cross:.3g} of its own")
        _print_entries(joint, "    ", joint["max_rel_error_sampled"]
                       if np.isfinite(result.h_sampled).all() else None)
    print(f"wrote {out}/{', '.join(names)}")
