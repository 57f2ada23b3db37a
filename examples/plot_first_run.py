"""
The first run: the default scene, its metrics and its force estimate
====================================================================

The default scene, ``contact_wall``, is the paper's single-link master and slave
through a 0.1 s delay each way: the operator pushes the master with a torque that
ramps up to 0.3 N·m, the slave meets a compliant wall, the push is held and then
released at 8 s. Neither side has a force sensor: the slave's disturbance observer
estimates the wall's torque, :math:`\\hat f_e`, and that estimate is what the master
feels. This example runs the scene in memory, prints its metrics, and draws the
positions and the estimate against the torque MuJoCo's contact really exerted,
:math:`f_e`.
"""

# %%
# Load and run the scene
# ----------------------
#
# ``load_scene`` takes a shipped scene's name (or a path to a TOML file) and
# ``section.key=value`` overrides, the same strings as the command line's
# ``--set``. Every value is validated here, before anything runs. This scene is
# cheap (12 s of simulated time at 1 kHz take well under a second), so it runs
# whole; ``sim.duration`` is the key that would shorten it.

import matplotlib.pyplot as plt
import numpy as np

import mj_teleop as mt

scene = mt.load_scene("contact_wall", ["sim.duration=12"])
print(f"{scene.name}: {scene.controller.kind}, T1 = {scene.channel.T1} s, "
      f"T2 = {scene.channel.T2} s, wall {scene.wall.stiffness} N/m")

# ``run`` simulates the closed loop and returns a Trajectory: equal-length
# columns, one entry per control tick (t, x_m, x_s, f_e, f_e_hat, contact, ...).
traj = mt.run(scene)
print(f"{len(traj)} ticks of {traj.dt} s")

# %%
# The metrics
# -----------
#
# ``compute_metrics`` summarises the run in numbers a user can recompute from the
# columns: tracking errors in free motion and in contact, the observers' errors,
# the force reflection error, the contact's verdict and the channel's statistics.
# A metric over an empty set of ticks (for example the contact's growth rate when
# the slave is not in contact for most of the last third) is ``None``.

metrics = mt.compute_metrics(traj)
for key in ("pos_err_rms_free", "pos_err_rms_contact", "f_e_est_err_rms",
            "force_reflection_err_rms", "contact_fraction", "f_e_peak"):
    print(f"{key:26s} {metrics[key]:.4f}")
print(f"{'contact_verdict':26s} {metrics['contact_verdict']}: "
      f"{metrics['contact_verdict_why']}")

# The metrics are recomputable: the rms force-estimation error is just
rms = np.sqrt(np.mean((traj.f_e - traj.f_e_hat) ** 2))
print(f"rms(f_e - f_e_hat) = {rms:.4f} N·m")

# %%
# Positions and the force estimate
# --------------------------------
#
# The top panel is the tracking: the slave follows the master 0.1 s late and
# meets the wall at 0.3 rad. The wall is compliant (1 N·m/rad at the joint), so
# the held 0.3 N·m push drives the slave about 0.3 rad into it, and the master
# stays about 0.14 rad ahead of the slave while it is held (that is most of
# ``pos_err_rms_contact``). After the release both come back out. The bottom
# panel is the slave observer's estimate against MuJoCo's contact torque: the
# observer is a first-order filter, :math:`\hat f_e =
# L/(s + L)\, f_e` with :math:`L` = 12 1/s, so the estimate lags the contact by
# about 1/L ≈ 0.08 s and agrees with it once the contact is steady. The shaded
# spans are the ticks in contact (the ``contact`` column).

t = traj.t
fig, (ax_x, ax_f) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5), layout="constrained")

ax_x.plot(t, traj.x_m, label="$x_m$ (master)")
ax_x.plot(t, traj.x_s, label="$x_s$ (slave)")
ax_x.plot(t, traj.x_m_T, ":", color="0.4", label="$x_m^T$ (master, as the slave receives it)")
ax_x.axhline(scene.wall.angle, color="tab:green", lw=0.8, label="the wall, at first contact")
ax_x.set_ylabel("angle (rad)")
ax_x.set_title("position tracking")
ax_x.legend(fontsize=8, loc="lower center")

ax_f.plot(t, traj.f_e, color="tab:orange", label="$f_e$ (MuJoCo's contact torque)")
ax_f.plot(t, traj.f_e_hat, "--", color="black", label=r"$\hat f_e$ (the slave's observer)")
ax_f.set_ylabel("torque (N·m)")
ax_f.set_xlabel("t (s)")
ax_f.set_title("environment force estimation")
ax_f.legend(fontsize=8, loc="upper right")

# Shade the contact: the spans where the boolean column is True (padded with False
# at both ends, so a contact still on at the last tick ends there).
edges = np.flatnonzero(np.diff(np.r_[False, traj.contact, False]))
for on, off in zip(edges[::2], edges[1::2], strict=True):  # (start, end) pairs
    for ax in (ax_x, ax_f):
        ax.axvspan(t[on], t[off - 1], color="tab:green", alpha=0.12, lw=0)

plt.show()

# %%
# Where next
# ----------
#
# The command line runs the same scene and writes a run folder with the
# trajectory, the metrics and a four-panel ``plot.png``:
# ``mj-teleop run contact_wall --out runs/first``. ``traj.save(path)`` writes the
# trajectory in the same format, and ``mt.Trajectory.load(path)`` reads it back.
# :doc:`/tutorials/first-run` goes through the run folder and the plot, and
# :doc:`/explanation/method` the observer and the sliding-mode laws.
