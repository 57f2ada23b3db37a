"""
A sweep on a process pool: delay against wall stiffness, smc against pd
=======================================================================

A study is many runs of one scene. ``mt.sweep`` runs the scene at every point of
a grid of ``--set`` keys and returns one row of metrics per point; any
``concurrent.futures.Executor`` runs the points, so a process pool uses every
core. This script sweeps ``contact_wall`` over the delay (both directions at
once), the wall's stiffness and the architecture (the paper's sliding-mode
``smc`` against plain ``pd``), 2 x 4 x 5 = 40 runs, and draws the growth rate of
the contact's oscillation (above 0 it grows; a hollow marker where the fit
cannot tell, ``contact_verdict = "undetermined"``):

    python examples/sweep_delay_stiffness.py                  # in memory, shows the plot
    python examples/sweep_delay_stiffness.py --out sweeps/ds  # also writes the tables
    python examples/sweep_delay_stiffness.py --workers 4 --plot ds.png

It is shown here, not run when the documentation is built: the 40 runs take
5 to 15 s on two cores, and a process pool needs the ``if __name__ ==
"__main__"`` guard of a script. ``mj-teleop sweep`` is the same on the command line:
``mj-teleop sweep contact_wall --grid controller.kind=smc,pd --grid
wall.stiffness=30:1000:4:log --grid channel.T1,channel.T2=0.05:0.25:5
--set human.t_stop=-1``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import os

import matplotlib.pyplot as plt

import mj_teleop as mt


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="contact_wall: delay x stiffness x architecture")
    p.add_argument("--out", help="a new folder for sweep.csv, .parquet, .toml (default: none)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes")
    p.add_argument("--plot", help="write the figure to this PNG instead of showing it")
    args = p.parse_args(argv)

    # The push is held to the end (human.t_stop = -1), so the last third of every run
    # is steady contact: that is where contact_growth_rate and the verdict are fitted.
    scene = mt.load_scene("contact_wall", ["human.t_stop=-1"])

    # The grid's axes are a cartesian product, in order; the keys of ``zip`` move in
    # step, as one more axis (the last, varying fastest): here both delays at once.
    # Values are a list or a SPEC string, start:stop:count[:log].
    grid = {"controller.kind": ["smc", "pd"], "wall.stiffness": "30:1000:4:log"}
    delays = {"channel.T1": "0.05:0.25:5", "channel.T2": "0.05:0.25:5"}
    with cf.ProcessPoolExecutor(max_workers=args.workers) as pool:
        result = mt.sweep(scene, grid, zip=delays, executor=pool, out=args.out,
                          progress=lambda done, total, failed=0: print(
                              f"\r{done}/{total} points, {failed} failed", end="", flush=True))
    print()
    print(f"{result.ran} runs in {result.elapsed:.1f} s, {result.counts()}")

    # Every row holds the swept keys and the run's metrics (the keys of metrics.json).
    for row in result.rows:
        print(f"{row['controller.kind']:4s} T = {row['channel.T1']:.2f} s  "
              f"k = {row['wall.stiffness']:7.1f} N/m  "
              f"growth {row['contact_growth_rate'] or float('nan'):+.3f} 1/s  "
              f"{row['contact_verdict']}")

    # One panel an architecture: the contact's growth rate against the delay, a line
    # a stiffness; hollow where the rate is within its error of 0 or the envelope is
    # not exponential (the verdict "undetermined"). Above 0 the contact oscillation
    # grows; a point out of contact (the softest wall, mostly) has no rate: a gap.
    fig, axes = plt.subplots(1, 2, sharey=True, figsize=(10, 4), layout="constrained")
    for ax, kind in zip(axes, ("smc", "pd"), strict=True):
        rows = [r for r in result.rows if r["controller.kind"] == kind]
        for k in sorted({r["wall.stiffness"] for r in rows}):
            pts = [r for r in rows if r["wall.stiffness"] == k and r["status"] == "ok"]
            t = [r["channel.T1"] for r in pts]
            rate = [float("nan") if r["contact_growth_rate"] is None
                    else r["contact_growth_rate"] for r in pts]
            (line,) = ax.plot(t, rate, marker="o", label=f"{k:.0f} N/m")
            unsure = [i for i, r in enumerate(pts) if r["contact_verdict"] == "undetermined"]
            ax.plot([t[i] for i in unsure], [rate[i] for i in unsure], "o",
                    color=line.get_color(), markerfacecolor="white")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_title(kind)
        ax.set_xlabel("T1 = T2 (s)")
    axes[0].set_ylabel("contact_growth_rate (1/s)")
    axes[1].legend(title="wall stiffness", fontsize=8)
    if args.plot:
        fig.savefig(args.plot, dpi=120)
    else:
        plt.show()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
