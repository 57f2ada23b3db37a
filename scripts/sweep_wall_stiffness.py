"""A contact-scenario script: sweep the wall's stiffness and print a table.

    python scripts/sweep_wall_stiffness.py [SCENE] [--stiffness 30 100 300 1000] [--kind smc pd]

For each stiffness (N/m) and controller, runs the scene with a held push
(``human.t_stop = -1``) and prints the metrics a teleoperation engineer looks
at in contact: how well the slave tracks, how well the environment torque is
estimated without a sensor, how well it is reflected to the operator, and
whether the contact settled (the last second's peak-to-peak f_e).  Uses the
public API only (``mj_teleop.load_scene``, ``run``, ``compute_metrics``).
"""

from __future__ import annotations

import argparse

import numpy as np

import mj_teleop as mt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default="contact_wall")
    ap.add_argument("--stiffness", type=float, nargs="+", default=[30.0, 100.0, 300.0, 1000.0])
    ap.add_argument("--kind", nargs="+", default=["smc", "pd"], choices=["smc", "pd"])
    ap.add_argument("--duration", type=float, default=15.0)
    args = ap.parse_args()

    header = (f"{'kind':<5} {'k (N/m)':>9} {'contact':>8} {'pos err':>9} {'f_e est':>9} "
              f"{'reflect':>9} {'f_e end':>9} {'f_e p-p 1s':>11}")
    print(header)
    print("-" * len(header))
    for kind in args.kind:
        for k in args.stiffness:
            scene = mt.load_scene(args.scene, [f"controller.kind={kind}", f"wall.stiffness={k}",
                                               "human.t_stop=-1.0",
                                               f"sim.duration={args.duration}"])
            try:
                traj = mt.run(scene)
            except mt.DivergenceError as exc:
                print(f"{kind:<5} {k:>9.0f}  diverged at t = {exc.time:.3f} s ({exc.signal})")
                continue
            m = mt.compute_metrics(traj)
            last = traj.t >= traj.t[-1] - 1.0
            ptp = float(np.ptp(traj.f_e[last]))

            def fmt(v):
                return f"{v:9.4f}" if v is not None else f"{'-':>9}"

            print(f"{kind:<5} {k:>9.0f} {m['contact_fraction']:>8.2f} "
                  f"{fmt(m['pos_err_rms_contact'])} {fmt(m['f_e_est_err_rms'])} "
                  f"{fmt(m['force_reflection_err_rms'])} {m['f_e_final']:9.4f} {ptp:11.5f}")
    print("\npos err: rms(x_m - x_s) in contact (rad); f_e est: rms(f_e - f_e_hat) (N*m);")
    print("reflect: rms(f_h - f_e) in contact (N*m); f_e p-p 1s: settled if small.")


if __name__ == "__main__":
    main()
