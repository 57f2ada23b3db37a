"""The network study: contact error, estimate error and settling against jitter and loss.

    python scripts/network_study.py [--out runs/network_study] [--jobs 2] [--duration 20]
                                    [--png docs/network_study.png]

A sweep (``mj_teleop.sweep``) of ``contact_wall_jitter`` with the push held
(``human.t_stop = -1``, so the slave stays on the wall) over

- ``controller.kind``: smc, pd;
- ``channel.jitter``: the Pareto jitter's scale (s; tail index 1.5, so the
  median jitter is 0.59 x the scale);
- ``channel.ge_p``: P(good -> bad) of the Gilbert-Elliott loss with the scene's
  P(bad -> good) = 0.02, so the loss rate is ge_p/(ge_p + 0.02) in bursts of 50
  packets (0.5 s at 100 Hz) on average;
- ``sim.seed``: three seeds, the channel's random streams (the figure shows
  their mean; the table prints the spread).

The same sweep from the command line:

    mj-teleop sweep contact_wall_jitter --set human.t_stop=-1 --set sim.duration=20 \\
        --grid controller.kind=smc,pd --grid channel.jitter=0,0.005,0.01,0.02,0.04 \\
        --grid channel.ge_p=0,0.0025,0.005,0.01,0.02 --grid sim.seed=0,1,2

The figure: per architecture, the contact errors rms(x_m - x_s) and
rms(f_h - f_e) in contact, the estimate error rms(f_e - f_e_hat), and the
fraction of seeds whose contact settles (``contact_settles``), each a heat map
over (jitter scale, loss rate), its colour scale its own (the numbers are
printed in the cells).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
from pathlib import Path

import numpy as np

import mj_teleop as mt

JITTER = [0.0, 0.005, 0.01, 0.02, 0.04]
GE_P = [0.0, 0.0025, 0.005, 0.01, 0.02]
GE_R = 0.02  # contact_wall_jitter's ge_r
SEEDS = [0, 1, 2]
PANELS = (("pos_err_rms_contact", "rms(x_m - x_s) in contact (mrad)", 1e3),
          ("force_reflection_err_rms", "rms(f_h - f_e) in contact (mN·m)", 1e3),
          ("f_e_est_err_rms", "rms(f_e - f̂_e) (mN·m)", 1e3),
          ("contact_settles", "fraction of seeds that settle", 1.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/network_study"))
    ap.add_argument("--png", type=Path, default=Path("docs/network_study.png"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args()

    scene = mt.load_scene("contact_wall_jitter",
                          ["human.t_stop=-1.0", f"sim.duration={args.duration}"])
    grid = {"controller.kind": ["smc", "pd"], "channel.jitter": JITTER,
            "channel.ge_p": GE_P, "sim.seed": SEEDS}
    with cf.ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("forkserver")) as ex:
        res = mt.sweep(scene, grid, executor=ex, out=args.out, resume=True)
    ds = res.to_xarray()  # dims controller.kind, channel.jitter, channel.ge_p, sim.seed
    print(res.counts())
    loss = np.array(GE_P) / (np.array(GE_P) + GE_R)

    import matplotlib
    from matplotlib.figure import Figure

    matplotlib.use("Agg")
    fig = Figure(figsize=(16, 7), layout="constrained")
    axs = fig.subplots(2, len(PANELS))
    for i, kind in enumerate(["smc", "pd"]):
        for j, (metric, label, scale) in enumerate(PANELS):
            v = ds[metric].sel({"controller.kind": kind}).values.astype(float) * scale
            if metric == "contact_settles":  # the verdict settles (undetermined: NaN) counts
                v = (v == 1.0).astype(float)
            mean = np.nanmean(v, axis=-1)  # over seeds
            ax = axs[i, j]
            lo, hi = (0.0, 1.0) if metric == "contact_settles" else (np.min(mean), np.max(mean))
            im = ax.imshow(mean.T, origin="lower", aspect="auto", vmin=lo, vmax=hi,
                           cmap="viridis_r" if metric == "contact_settles" else "viridis")
            for a in range(len(JITTER)):
                for b in range(len(GE_P)):
                    dark = (mean[a, b] - lo) / max(hi - lo, 1e-300) < 0.5
                    ax.text(a, b, f"{mean[a, b]:.2f}", ha="center", va="center", fontsize=7,
                            color="w" if dark != (metric == "contact_settles") else "k")
            ax.set_xticks(range(len(JITTER)), [f"{1e3 * x:g}" for x in JITTER])
            ax.set_yticks(range(len(GE_P)), [f"{x:.2f}" for x in loss])
            ax.set_xlabel("Pareto jitter scale (ms)")
            ax.set_ylabel("loss rate (GE bursts, mean 50 packets)")
            ax.set_title(f"{kind}: {label}", fontsize=9)
            fig.colorbar(im, ax=ax)
    fig.suptitle(f"contact_wall_jitter, push held, {args.duration:g} s, mean of seeds "
                 f"{SEEDS}; T = 0.1 s, 100 Hz packets", fontsize=10)
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"wrote {args.png}")

    for kind in ("smc", "pd"):
        print(f"\n{kind}: per (jitter ms, loss) mean [min, max] over seeds; settles n/3")
        for jit in JITTER:
            for b, p in enumerate(GE_P):
                sel = {"controller.kind": kind, "channel.jitter": jit, "channel.ge_p": p}
                pe = ds["pos_err_rms_contact"].sel(sel).values.astype(float) * 1e3
                fe = ds["f_e_est_err_rms"].sel(sel).values.astype(float) * 1e3
                fr = ds["force_reflection_err_rms"].sel(sel).values.astype(float) * 1e3
                st = ds["contact_settles"].sel(sel).values.astype(float)
                print(f"  jitter {1e3 * jit:4g} loss {loss[b]:.2f}: pos_err {np.mean(pe):7.3f} "
                      f"[{np.min(pe):.3f}, {np.max(pe):.3f}] mrad  f_h-f_e {np.mean(fr):6.2f} "
                      f"[{np.min(fr):.2f}, {np.max(fr):.2f}]  f_e_err {np.mean(fe):7.3f} "
                      f"[{np.min(fe):.3f}, {np.max(fe):.3f}] mN*m  settles "
                      f"{int(np.nansum(st))}/{len(SEEDS)}")


if __name__ == "__main__":
    main()
