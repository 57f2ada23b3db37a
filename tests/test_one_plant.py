"""The paper's pair is the n = 1 case of arms with many joints (issue 29, "One loop for
every arm"): ``models/teleop.xml``'s master and slave written as a user's MJCF pair
(``arms.model = "mjcf"``, Table 1's inertia as the single-link ``Plant`` builds it), the
operator in joint space (``arms.push_joints = [1]``: a torque on the master's joint, or
the implicit hand impedance, as on the single-link plant) and the wall placed where the
single-link plant places it, runs through the n-joint loop (``simulate_jointed``: the
compiled tick for every shipped kind, sub-stepped too, which ``tests/test_compiled_tick.py``
checks bit for bit against the reference loop on this pair) to the single-link loop's
(``simulate.run``) arrays: every shared column within 1e-12 of its peak, over the golden
cases (``tests/golden``) and the hand in contact, S = 1 and sub-stepped.  Measured on
mujoco 4.1.0: the worst is 7.6e-13 (f_e of ``contact_wall_jitter[tdpa,wave,bound]``); the
others 1e-14 to 4e-13."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop.paper_pair import as_mjcf_pair
from mj_teleop.plant.engine import Plant
from mj_teleop.scene import blocks
from mj_teleop.simulate_jointed import arm_plant

GOLDEN = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("make_golden", GOLDEN / "make_golden.py")
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)

#: Within this of each column's peak (the issue's acceptance).
TOLERANCE = 1e-12
#: A column whose peak is below this in both runs is zero to rounding: the slave's
#: estimate and sliding variable before any contact (1e-19 to 7e-18 N·m, N·m·s, the
#: residue of a zero torque through the observer), compared as zeros.
ZERO = 1e-15
#: The hand in contact (the golden impedance case never touches the wall): the paper's
#: Table 2 (K_h = 5000 N·m/rad, B_h = 100 N·m·s/rad on a 1e5 N/m wall) for 6 s, whose
#: slave meets the wall at 3.4 s; the golden's 3 s stop before it, where u_s, a
#: difference of ~100 N·m terms (K = 850 times the joint error) peaking at 1.3e-3 N·m,
#: is within 5.8e-15 N·m (4e-17 of its terms, 4.5e-12 of its own peak) instead.
HAND = {
    "paper_table2[6 s]": ("paper_table2", ["sim.duration=6.0"]),
    "paper_table2[6 s,control_dt=0.005]": ("paper_table2", ["sim.duration=6.0",
                                                            "sim.control_dt=0.005"]),
    "contact_wall[impedance,ramp]": ("contact_wall", [
        "sim.duration=3.0", "human.kind=impedance", "human.K_h=1.0", "human.B_h=0.05",
        "human.value=0.6"]),
    "contact_wall[impedance,ramp,control_dt=0.005]": ("contact_wall", [
        "sim.duration=3.0", "human.kind=impedance", "human.K_h=1.0", "human.B_h=0.05",
        "human.value=0.6", "sim.control_dt=0.005"]),
    "contact_wall[pd,control_dt=0.005]": ("contact_wall", [
        "sim.duration=3.0", "controller.kind=pd", "sim.control_dt=0.005"]),
}


def _cases() -> dict[str, tuple[str, list[str]]]:
    cases = {name: case for name, case in make_golden.cases().items()
             if name != "paper_table2"}  # its 3 s: HAND's docstring
    cases.update({name: (str(make_golden.SCENES / f"{scene}.toml"), overrides)
                  for name, (scene, overrides) in HAND.items()})
    return cases


CASES = _cases()
#: The one case with a wall that the slave does not reach (the hand's multisine, 3 s).
NO_CONTACT = ("contact_wall[impedance,multisine]",)
#: The fast loop's cases: the shipped scene (smc, a force) and the hand in contact.
FAST = ("contact_wall", "paper_table2[6 s]")


def differences(single: mt.Trajectory, jointed: mt.Trajectory) -> dict[str, float]:
    """Each shared column's (and packet array's) max |Δ| over its peak in the single-link
    run (a (ticks, 1) column squeezed to the single-link's 1-D); a boolean or integer
    array 0 or inf (equal or not); a column zero to rounding (``ZERO``) in both, 0."""
    out = {}
    pairs = [(c, single[c], jointed[c]) for c in single.columns if c in jointed.columns]
    pairs += [(f"packets.{k}", v, jointed.packets[k]) for k, v in single.packets.items()]
    for name, a, b in pairs:
        a, b = np.asarray(a), np.asarray(b)
        b = b.reshape(a.shape) if b.size == a.size else b
        if a.shape != b.shape:
            out[name] = np.inf
        elif a.dtype.kind != "f":
            out[name] = 0.0 if np.array_equal(a, b) else np.inf
        elif np.abs(a).max(initial=0.0) < ZERO and np.abs(b).max(initial=0.0) < ZERO:
            out[name] = 0.0
        else:
            out[name] = float(np.abs(a - b).max() / np.abs(a).max())
    return out


@pytest.mark.parametrize("case", [pytest.param(c, marks=() if c in FAST else pytest.mark.slow)
                                  for c in CASES])
def test_the_paper_pair_through_a_users_mjcf_is_the_single_link_loop(case, tmp_path):
    path, overrides = CASES[case]
    single = mt.load_scene(path, overrides)
    jointed = as_mjcf_pair(single, tmp_path)
    a, b = mt.run(single), mt.run(jointed)
    assert b.joints == 1
    # every column of the single-link run is there, and every packet array
    assert set(a.columns) <= set(b.columns) and set(a.packets) == set(b.packets)
    diff = differences(a, b)
    worst = max(diff, key=diff.get)
    assert diff[worst] <= TOLERANCE, (worst, diff[worst])
    # the run does what the case is about: the wall is met where the scene has one
    assert a.contact.any() == (single.wall.enabled and case not in NO_CONTACT)


def test_one_step_of_the_hand_and_motors_is_the_single_link_plants_bit_for_bit(tmp_path):
    # The n = 1 case of the hand in joint space (the actuator on the tendon w·x, w = 1)
    # and the motors' biases: from the same state and commands, one physics step of the
    # n-joint plant gives the single-link Plant's new velocity, its applied motor torque
    # and its hand's torque (actuator_force + b2 (v' - v)) exactly, 200 random states.
    single = mt.load_scene("contact_wall").with_overrides([
        "human.kind=impedance", "human.K_h=1.5", "human.B_h=0.05", "human.value=0.2"])
    plant = Plant(blocks.plant_params(single))
    arms = arm_plant(as_mjcf_pair(single, tmp_path), visuals=False)
    assert arms.joint_hand and arms.b2_h == plant.b2_h == -0.05
    rng = np.random.default_rng(0)
    for side in (+1.0, -1.0):
        plant.set_impedance(side, 0.85, 0.45)
        arms.set_impedance(side, np.array([0.85]), np.array([0.45]))
    zero = np.zeros(1)
    for _ in range(200):
        x, v, c_m, c_h = rng.normal(0.0, (0.1, 0.5, 1.0, 1.0))
        plant.set_state(x, 0.0, v, 0.0)
        arms.set_pose(np.array([x]), zero, 0.0)
        arms.data.qvel[arms.dofs_m] = v
        u_m, _, f_h, *_, v_m1, _, _, _ = plant.step(c_m, 0.0, c_h, None, v, 0.0)
        x_a, v_a, *_ = arms.begin()
        assert (x_a[0], v_a[0]) == (x, v)
        ua_m, _, _, _, fa_h = arms.finish(np.array([c_m]), zero, None, v_a, zero, c_h)
        assert (float(arms.data.qvel[arms.dofs_m[0]]), ua_m[0], fa_h[0]) == (v_m1, u_m, f_h)
