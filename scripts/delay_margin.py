"""The delay-margin study: which (T, θ) points of contact_wall settle, simulated against analysed.

    python scripts/delay_margin.py [--out runs/delay_margin] [--jobs 2] [--duration 30]
                                   [--png docs/delay_margin.png]

1. A sweep (``mj_teleop.sweep``) of ``channel.T1 = channel.T2`` against
   ``controller.theta_m = controller.theta_s`` on ``contact_wall`` with the push
   held (``human.t_stop = -1``), so the slave stays on the wall: each point's
   ``contact_growth_rate`` (metrics.py) says whether the contact oscillation
   decays, and ``contact_settles`` whether the fit can tell (null: undetermined,
   left out of the agreement counts).
2. The analysis on the same axes: Llewellyn's absolutely-stable region
   (``stability_map``, what ``mj-teleop analyze --map`` draws) over
   10^-3..10^3 rad/s and over the paper's band 10^-3..0.5 rad/s; and the
   rightmost root of the scene's own loop in contact (``scene_terminated_loops``,
   model ``smc_boundary``, the loop the simulator runs), its growth rate.
3. One figure: the measured growth rate as colour, the predicted zero-growth
   line, the absolutely-stable cells hatched; and a count of where they agree.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
from pathlib import Path

import numpy as np

import mj_teleop as mt
from mj_teleop import analysis as stab
from mj_teleop.cli.sweep import parse_axes
from mj_teleop.scene import analysis as scene_analysis


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/delay_margin"))
    ap.add_argument("--png", type=Path, default=Path("docs/delay_margin.png"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--T", default="0.05:0.5:10", help="SPEC of T1 = T2 (s)")
    ap.add_argument("--theta", default="0:0.9:10", help="SPEC of theta_m = theta_s")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    help="override the base scene, e.g. --set wall.damping=1.0")
    args = ap.parse_args()

    scene = mt.load_scene("contact_wall", ["human.t_stop=-1.0",
                                           f"sim.duration={args.duration}", *args.overrides])
    axes = parse_axes([f"channel.T1,channel.T2={args.T}",
                       f"controller.theta_m,controller.theta_s={args.theta}"])
    T = np.array([v[0] for v in axes[0].values])
    th = np.array([v[0] for v in axes[1].values])
    with cf.ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("forkserver")) as ex:
        res = mt.sweep(scene, axes, executor=ex, out=args.out, resume=True)  # reuse ok rows
    ds = res.to_xarray()
    rate = ds["contact_growth_rate"].values  # (nT, ntheta)
    settles = ds["contact_settles"].values
    status = ds["status"].values

    full = scene_analysis.stability_map(scene, "controller.theta", th, "channel.T", T,
                                        stab.frequency_grid(1e-3, 1e3, 2000), "smc")
    paper = scene_analysis.stability_map(scene, "controller.theta", th, "channel.T", T,
                                         stab.frequency_grid(1e-3, 0.5, 2000), "smc")
    pred = np.full(rate.shape, np.nan)
    for i, t in enumerate(T):
        for j, x in enumerate(th):
            s = scene.with_overrides([f"channel.T1={t}", f"channel.T2={t}",
                                      f"controller.theta_m={x}", f"controller.theta_s={x}"])
            loop = scene_analysis.scene_terminated_loops(s, "smc_boundary")["contact"]
            pred[i, j] = loop.growth_rate if loop.stable is not None else np.nan

    ok = status == "ok"
    meas_stable = np.where(ok, settles == 1.0, False)
    meas_grows = np.where(ok, settles == 0.0, False)
    unsure = ok & ~meas_stable & ~meas_grows  # the verdict undetermined (metrics.py)
    pred_stable = pred < 0
    both = ok & np.isfinite(pred) & ~unsure
    agree = both & (meas_stable == pred_stable)
    print(f"{res.counts()}; simulated settles at {int(meas_stable.sum())} of {ok.sum()} points, "
          f"grows at {int(meas_grows.sum())}, undetermined at {int(unsure.sum())}"
          + "".join(f"; T={T[i]:g} theta={th[j]:g} ({rate[i, j]:+.3f}/s)"
                    for i, j in zip(*np.nonzero(unsure), strict=True)))
    print(f"own-loop roots (smc_boundary) agree on settle / grow at {int(agree.sum())} of "
          f"{int(both.sum())} points; disagree at "
          + (", ".join(f"T={T[i]:g} theta={th[j]:g} (sim {rate[i, j]:+.3f}/s, "
                       f"pred {pred[i, j]:+.3f}/s)"
                       for i, j in zip(*np.nonzero(both & ~agree), strict=True)) or "none"))
    fin = both & np.isfinite(rate)
    if fin.any():
        d = np.abs(rate[fin] - pred[fin])
        print(f"|simulated - predicted| growth rate: median {np.median(d):.4f}/s, "
              f"max {d.max():.4f}/s")
    for name, m in (("10^-3..10^3 rad/s", full), ("the paper's band 10^-3..0.5 rad/s", paper)):
        st = m.stable  # (nT, ntheta): y = T, x = theta
        print(f"absolutely stable over {name}: {int(st.sum())} of {st.size} points; "
              f"of those the simulation settles at {int((st & meas_stable).sum())}; "
              f"of the {int((~st).sum())} not absolutely stable it settles at "
              f"{int((~st & meas_stable).sum())}")
    for j, x in enumerate(th):
        grow = [T[i] for i in range(len(T)) if meas_grows[i, j]]
        pg = [T[i] for i in range(len(T)) if pred[i, j] >= 0]
        print(f"  theta = {x:g}: simulated first growth at T = "
              f"{min(grow) if grow else 'none'}, predicted at T = {min(pg) if pg else 'none'}")

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 6.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    fig.subplots_adjust(bottom=0.27)
    lim = 0.2  # 1/s; beyond it the colour saturates
    dth, dT = th[1] - th[0], T[1] - T[0]
    im = ax.pcolormesh(np.r_[th - dth / 2, th[-1] + dth / 2], np.r_[T - dT / 2, T[-1] + dT / 2],
                       np.where(ok, rate, np.nan), cmap="coolwarm", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax, label="simulated contact growth rate (1/s)", extend="both")
    for i, j in zip(*np.nonzero(~ok), strict=True):
        ax.plot(th[j], T[i], "kx")
    quiet = ok & ~np.isfinite(rate) & meas_stable
    ax.plot(th[np.nonzero(quiet)[1]], T[np.nonzero(quiet)[0]], "o", mfc="none", mec="0.4",
            label="settled: no swing left above 1e-10 rad")
    if unsure.any():
        ax.plot(th[np.nonzero(unsure)[1]], T[np.nonzero(unsure)[0]], "s", mfc="none",
                mec="k", label="undetermined: the fit cannot tell (metrics.py)")
    if np.isfinite(pred).sum() > 3:
        ax.contour(th, T, pred, levels=[0.0], colors="k", linewidths=1.5)
    ax.plot([], [], "k-", label="own-loop roots: predicted zero growth")
    def where(st: np.ndarray) -> str:
        return "every point" if st.all() else "no point" if not st.any() else \
            f"{int(st.sum())} points (hatched)"

    for m, band, hatch in ((full, "1e-3..1e3 rad/s", "//"), (paper, "1e-3..0.5 rad/s", "..")):
        if m.stable.any() and not m.stable.all():
            ax.contourf(th, T, m.stable.astype(float), levels=[0.5, 1.5], colors="none",
                        hatches=[hatch])
        ax.fill_between([], [], hatch=hatch, facecolor="none",
                        label=f"Llewellyn absolutely stable over {band}: {where(m.stable)}")
    ax.set_xlabel(r"$\theta_m = \theta_s$")
    ax.set_ylabel("T1 = T2 (s)")
    extra = ", ".join(args.overrides)
    ax.set_title("contact_wall, push held" + (f", {extra}" if extra else "")
                 + ": does the contact settle?", fontsize="medium")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1, fontsize="small")
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"wrote {args.png}, {args.out}/sweep.csv")


if __name__ == "__main__":
    main()
