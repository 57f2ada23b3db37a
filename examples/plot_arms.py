"""
Arms with many joints: the shipped two-link pair and your own MJCF
==================================================================

The paper's method works joint by joint: each joint of the slave has its own
disturbance observer, which estimates the torque the environment exerts on that
joint, and its own sliding-mode law. This example runs two pairs of jointed arms
against a sprung plate and draws, for every joint, the tracking (master against
slave) and the observer's estimate :math:`\\hat f_e` against the torque MuJoCo's
contact really exerts on the joint, :math:`f_e = J^T f` (the ``f_e`` column):

1. ``planar2_wall``, the shipped two-link arms in a vertical plane (gravity on and
   compensated), and
2. a three-link arm of your own, an MJCF file the example writes into a temporary
   folder, with a scene file beside it (``arms.model = "mjcf"``).
"""

# %%
# The shipped pair: ``planar2_wall``
# ----------------------------------
#
# The operator pushes the master's tip along +x with 5 N; the slave's second link
# reaches the plate at about 3.3 s, and the push is held. The scene's own 12 s
# would take several seconds to simulate; 5 s show the approach and the first
# seconds of contact.

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import mj_teleop as mt

scene = mt.load_scene("planar2_wall", ["sim.duration=5"])
traj = mt.run(scene)

# On arms with many joints the per-joint columns are (ticks, joints): column j
# is joint j, in the order of the model's joints (here: shoulder, elbow).
print(f"{traj.joints} joints, x_s has shape {traj.x_s.shape}")

metrics = mt.compute_metrics(traj)
for j in range(traj.joints):
    print(f"joint {j}: pos_err_rms {metrics[f'pos_err_rms_j{j}']:.4f} rad, "
          f"f_e_est_err_rms {metrics[f'f_e_est_err_rms_j{j}']:.4f} N·m, "
          f"f_e_peak {metrics[f'f_e_peak_j{j}']:.3f} N·m")
print(f"the plate's force on the slave's tip at the end: {metrics['f_tip_e_final']:.2f} N")


# %%
# Per joint: tracking and the estimate
# ------------------------------------
#
# One row a joint: on the left the master's and the slave's angle, on the right
# the contact torque on the slave's joint and the observer's estimate of it.
# Each joint's torque has the sign of its own axis: the plate's push back along
# -x is a negative torque on both of planar2's joints. The estimate follows the
# contact torque with the observer's first-order lag, :math:`L/(s + L)`,
# :math:`L` = 12 1/s; the small ripple in contact is the arm settling against the
# plate's spring.


def plot_joints(traj, names, title):
    """Per joint: x_m against x_s, and f_e against f_e_hat (one row a joint)."""
    t = traj.t
    fig, axes = plt.subplots(traj.joints, 2, sharex=True, squeeze=False,
                             figsize=(8, 2.2 * traj.joints + 0.8), layout="constrained")
    for j, (ax_x, ax_f) in enumerate(axes):
        ax_x.plot(t, traj.x_m[:, j], label="$x_m$ (master)")
        ax_x.plot(t, traj.x_s[:, j], "--", label="$x_s$ (slave)")
        ax_x.set_ylabel(f"{names[j]} (rad)")
        ax_f.plot(t, traj.f_e[:, j], color="tab:orange", label="$f_e$ (MuJoCo's contact)")
        ax_f.plot(t, traj.f_e_hat[:, j], ":", color="black", label=r"$\hat f_e$ (observer)")
        ax_f.set_ylabel(f"{names[j]} (N·m)")
    axes[0, 0].set_title("position tracking")
    axes[0, 1].set_title("environment torque and its estimate")
    axes[0, 0].legend(fontsize=8)
    axes[0, 1].legend(fontsize=8, loc="lower left")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    return fig


plot_joints(traj, ["shoulder", "elbow"], "planar2_wall: two joints, T1 = T2 = 0.1 s")
plt.show()

# %%
# Your own arm, from MJCF
# -----------------------
#
# A pair of your own is ``model = "mjcf"`` in the scene's ``[arms]`` section.
# Here one file describes a three-link arm in a vertical plane (hinges about -y,
# each link a rod with its mass and inertia stated), and the scene uses it twice,
# as the master and as the slave: the testbed attaches the two copies side by
# side, gives every paired joint a torque motor (the file needs none), adds the
# plate, and lets every geom of the slave's arm touch it. ``master_tip`` and
# ``slave_tip`` name the site where the operator pushes and whose position is
# logged. The files go into a temporary folder, so nothing is left behind.

ARM_XML = """\
<mujoco model="my_arm3">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.05"/>
    <geom contype="0" conaffinity="0" type="capsule" size="0.02"/>
  </default>
  <worldbody>
    <body name="upper">
      <joint name="shoulder"/>
      <inertial pos="0.125 0 0" mass="0.8" diaginertia="0.0001 0.004167 0.004167"/>
      <geom name="upper_geom" fromto="0 0 0 0.25 0 0"/>
      <body name="fore" pos="0.25 0 0">
        <joint name="elbow"/>
        <inertial pos="0.1 0 0" mass="0.5" diaginertia="0.00005 0.001667 0.001667"/>
        <geom name="fore_geom" fromto="0 0 0 0.2 0 0"/>
        <body name="hand" pos="0.2 0 0">
          <joint name="wrist"/>
          <inertial pos="0.075 0 0" mass="0.3" diaginertia="0.00002 0.0005625 0.0005625"/>
          <geom name="hand_geom" fromto="0 0 0 0.15 0 0" size="0.015"/>
          <site name="tip" pos="0.15 0 0" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

# The scene: the same sections as any scene; [arms] names the files (relative to
# the scene file), the tips, the start pose q0, the plate and the push.
SCENE_TOML = """\
[sim]
dt = 0.001
duration = 5.0

[channel]
T1 = 0.05
T2 = 0.05

[controller]
kind = "smc"
K_m = 20.0
B_m = 2.0
K_s = 20.0
B_s = 2.0
K1 = 0.05
K2 = 0.05

[human]
kind = "force"        # N at the master's tip, along arms.push
profile = "ramp"
value = 5.0
t_start = 0.2
rise = 0.5
t_stop = -1.0         # held to the end

[wall]
stiffness = 2000.0    # N/m
damping = 20.0        # N*s/m
mass = 0.05           # kg

[arms]
model = "mjcf"
master_file = "arm3.xml"          # the same file twice: two alike arms
slave_file = "arm3.xml"
master_pos = [-0.8, 0.0, 0.0]     # m, the master's base, behind the slave's
master_tip = "tip"
slave_tip = "tip"
q0 = [0.6, -0.6, -0.4]            # rad, both arms
wall_position = [0.58, 0.0, 0.05]
wall_normal = [1.0, 0.0, 0.0]
push = [1.0, 0.0, 0.0]
"""

with tempfile.TemporaryDirectory() as folder:
    (Path(folder) / "arm3.xml").write_text(ARM_XML)
    (Path(folder) / "my_arm3.toml").write_text(SCENE_TOML)
    my_scene = mt.load_scene(Path(folder) / "my_arm3.toml")
    my_traj = mt.run(my_scene)  # the model is read at load; the run is in memory

my_metrics = mt.compute_metrics(my_traj)
first = my_traj.t[np.argmax(my_traj.contact)]  # the first tick in contact
print(f"{my_traj.joints} joints; first contact at t = {first:.3f} s; "
      f"f_e_est_err_rms = {my_metrics['f_e_est_err_rms']:.4f} N·m (all joints)")

# The same plate's push back along -x is now a negative torque on the shoulder and
# a positive one on the elbow and the wrist: each joint's sign is its own axis's.
plot_joints(my_traj, ["shoulder", "elbow", "wrist"],
            "my_arm3 (MJCF): three joints, T1 = T2 = 0.05 s")
plt.show()

# %%
# Where next
# ----------
#
# ``master_joints`` and ``slave_joints`` pair joints by name or by a prefix, and
# ``file`` holds both arms in one MJCF. The command line runs the same scene:
# ``mj-teleop run my_arm3.toml --out runs/arm3`` writes a run folder that copies
# the MJCF beside the trajectory. :doc:`/tutorials/mjcf-arms` is the tutorial,
# :doc:`/reference/scene-keys` lists every ``[arms]`` key, and
# :doc:`/reference/refusals` what is refused at load.
