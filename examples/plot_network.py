"""
A network study: constant delay, jitter, loss bursts and a recorded trace
=========================================================================

The paper's channel delays every packet by the same T. A real network does not:
each packet's delay varies (jitter), so packets overtake each other; packets are
lost, often in bursts; the sender may transmit less often than the control loop
runs; and a measured network is a trace of delays. The ``[channel]`` section of a
scene describes all of these, per direction. This example runs the default scene,
``contact_wall``, over four channels, prints what each channel did (the channel
metrics) and how the teleoperation fared, and draws the delay the slave
experienced, the tracking error and the force the master is sent.
"""

# %%
# Four channels, as scene overrides
# ---------------------------------
#
# Each channel is a list of ``--set`` strings on the same scene. Every one keeps
# ``T1 = T2 = 0.1 s`` as the fixed part of the delay:
#
# * ``constant``: the paper's channel, every packet takes 0.1 s.
# * ``jitter``: 0.1 s plus a heavy-tailed random part per packet (Pareto II with a
#   10 ms scale and tail index 1.5); a packet overtaken by a newer one is dropped
#   as stale.
# * ``loss bursts``: packets sent at 100 Hz (every 10th tick of the 1 kHz loop)
#   and lost in Gilbert-Elliott bursts: P(good→bad) = 0.01 and P(bad→good) = 0.02
#   per packet, so in expectation a third of the packets are lost, in bursts of
#   50 (0.5 s) on average; this seed's realisation is in the table below. Through
#   a burst the receiver holds the last packet it has.
# * ``trace``: the delays of ``wan_gamma_1``, a shipped synthetic wide-area trace
#   (a 90 ms floor plus gamma queueing, about 1 % of packets lost).

import matplotlib.pyplot as plt
import numpy as np

import mj_teleop as mt

CHANNELS = {
    "constant": [],
    "jitter": ["channel.model=jitter", "channel.distribution=pareto",
               "channel.jitter=0.01", "channel.shape=1.5"],
    "loss bursts": ["channel.ge_p=0.01", "channel.ge_r=0.02", "channel.packet_period=10"],
    "trace": ["channel.model=trace", "channel.trace=wan_gamma_1"],
}

# Each run is in memory and takes a fraction of a second (12 s simulated).
runs = {}
for name, overrides in CHANNELS.items():
    scene = mt.load_scene("contact_wall", overrides)
    traj = mt.run(scene)
    runs[name] = (traj, mt.compute_metrics(traj))

# %%
# What each channel did
# ---------------------
#
# The channel metrics come from the trajectory's per-packet record, per direction
# (``m2s``: master→slave, ``s2m``: slave→master). ``received_fraction`` counts
# the packets not lost; ``loss_burst_mean`` and ``loss_burst_max`` are the runs
# of consecutive lost packets; ``stale_drops`` the packets that arrived but had
# been overtaken; ``delay_*`` the age of the sample the receiver used, over the
# ticks of the run (so a loss burst shows as a long delay).

CHANNEL_KEYS = ("received_fraction", "loss_burst_mean", "loss_burst_max",
                "stale_drops", "delay_mean", "delay_p50", "delay_p99", "delay_max")
for direction in ("m2s", "s2m"):
    print(f"{direction:17s}" + "".join(f"{name:>13s}" for name in runs))
    for key in CHANNEL_KEYS:
        values = (metrics[f"{key}_{direction}"] for _, metrics in runs.values())
        print(f"  {key:15s}" + "".join(f"{v:13.4g}" for v in values))
    print()

# %%
# How the teleoperation fared
# ---------------------------
#
# The same metrics as any run: tracking in free motion and in contact, the force
# reflection error in contact (rms of :math:`f_h - f_e`: the operator's torque
# against the wall's), and the slave observer's error. The jitter and the trace
# change the delay by a few milliseconds and hardly change these. The loss bursts
# freeze each side's view of the other for up to a second and a half: the
# tracking error in free motion triples and the force reflection error nearly
# doubles.

RUN_KEYS = ("pos_err_rms_free", "pos_err_rms_contact", "force_reflection_err_rms",
            "f_e_est_err_rms")
print(f"{'':26s}" + "".join(f"{name:>13s}" for name in runs))
for key in RUN_KEYS:
    print(f"{key:26s}" + "".join(f"{metrics[key]:13.4f}" for _, metrics in runs.values()))

# %%
# The delay, the tracking error and the force the master is sent
# --------------------------------------------------------------
#
# Top: ``delay_m2s``, the age of the master's sample the slave is using at each
# tick; a loss burst is a ramp (the held sample grows older) that ends when a
# packet gets through. Middle: the tracking error :math:`x_m - x_s`. Bottom:
# :math:`\hat f_e^T`, the slave's force estimate as the master receives it (the
# ``f_e_hat_T`` column, what the operator feels), against the operator's own
# torque :math:`f_h`, the same on every run: through the loss bursts the master
# is sent a stale estimate, which climbs in steps as packets get through.

fig, (ax_d, ax_e, ax_f) = plt.subplots(3, 1, sharex=True, figsize=(7.5, 7.5),
                                       layout="constrained")
for name, (traj, _) in runs.items():
    ax_d.plot(traj.t, traj.delay_m2s, lw=1, label=name)
    ax_e.plot(traj.t, traj.x_m - traj.x_s, lw=1, label=name)
    ax_f.plot(traj.t, traj.f_e_hat_T, lw=1, label=name)
ax_f.plot(traj.t, traj.f_h, color="black", lw=0.8, ls="--", label="$f_h$ (operator)")

ax_d.set_ylabel("delay m→s (s)")
ax_d.set_title("the age of the sample the slave uses")
ax_e.set_ylabel("$x_m - x_s$ (rad)")
ax_e.set_title("tracking error")
ax_f.set_ylabel("torque (N·m)")
ax_f.set_title(r"$\hat f_e^T$: the force estimate the master receives")
ax_f.set_xlabel("t (s)")
# One legend for the three panels, below them.
fig.legend(*ax_f.get_legend_handles_labels(), loc="outside lower center", ncols=5,
           fontsize=8)
plt.show()

# %%
# The delay the slave experienced, closer
# ---------------------------------------
#
# In the first panel the jitter and the trace hide under the constant channel.
# The share of ticks at each delay (on a log scale) shows them. The constant
# channel is 0.1 s at every tick but the first 0.1 s (before the first packet
# arrives the age counts up from 0; those ticks are the thin floor on the left
# of every run). The jitter spreads the delay
# a few milliseconds above 0.1 s: the receiver holds the newest packet that has
# arrived, so the heavy tail of single packets is cut short by the packets sent
# after them. The trace spreads it above its 90 ms floor. With a packet every
# 10 ticks the held sample ages from 0.100 to 0.109 s between packets, and in
# the loss bursts (a third of this run's ticks) far beyond the plot's right edge.

fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
bins = np.arange(0.085, 0.13, 0.001)
for name, (traj, _) in runs.items():
    ax.hist(traj.delay_m2s, bins=bins, histtype="step", lw=1.2, label=name,
            weights=np.full(len(traj), 1 / len(traj)))
ax.set_xlabel("delay m→s: the age of the sample the slave uses (s)")
ax.set_ylabel("share of ticks")
ax.set_yscale("log")
ax.legend(fontsize=8)
plt.show()

# %%
# Where next
# ----------
#
# The shipped scenes ``contact_wall_jitter`` and ``contact_wall_trace`` hold
# channels like these, with their findings in their comments; ``mt.sweep`` (or
# ``mj-teleop sweep --grid channel.ge_p=0:0.02:5``) runs a grid of them, and
# ``sim.seed`` draws another realisation of a random channel.
# :doc:`/howto/network` sets up each channel, and :doc:`/explanation/channel`
# says what the receiver does with the packets it gets.
