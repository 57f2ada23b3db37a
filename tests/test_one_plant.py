"""The paper's pair is the n = 1 case of arms with many joints (issue 29, "One loop for
every arm"): ``models/teleop.xml``'s master and slave written as a user's MJCF pair
(``arms.model = "mjcf"``, Table 1's inertia as the single-link ``Plant`` builds it), the
operator in joint space (``arms.push_joints = [1]``: a torque on the master's joint, or
the implicit hand impedance, as on the single-link plant) and the wall placed where the
single-link plant places it, is what ``mt.run`` runs for the paper's pair.

Checked against the loop it replaced: ``tests/golden/float_loop.npz`` holds the arrays
of the single-link pair's own loop (``simulate.run``'s float loop and its ``Plant``,
deleted in issue 29), made at 83ad479 (and 395e38d, the same loop) on mujoco 4.1.0 +
numpy 2.4.6: the golden cases (``tests/golden``, 3 s) at every 10th kept tick, the
packets whole, and the hand in contact, ``[controller.nominal]``, ``[plant]`` off its
defaults and ``wall.angle`` (every 10th tick).  The shipped single-link scene (``mt.run``)
and the same pair written as a user's MJCF file (``as_mjcf_pair``) each give them within
1e-12 of each column's peak.  Measured on mujoco 4.1.0, at the saved samples: the worst
2.6e-13 (s_s of the nominal case; 3.0e-13 on the whole arrays), the golden cases'
2.0e-13 (contact_wall_jitter).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop.paper_pair import as_mjcf_pair

GOLDEN = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("make_golden", GOLDEN / "make_golden.py")
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)
FLOAT_LOOP = np.load(GOLDEN / "float_loop.npz")

#: Within this of each column's peak (the issue's acceptance).
TOLERANCE = 1e-12
#: A column whose peak is below this in both runs is zero to rounding: the slave's
#: estimate and sliding variable before any contact (1e-19 to 7e-18 N·m, N·m·s, the
#: residue of a zero torque through the observer), compared as zeros.
ZERO = 1e-15
#: The frozen cases beyond the golden ones (their names in ``float_loop.npz``).  The
#: hand in contact: the paper's Table 2 (K_h = 5000 N·m/rad, B_h = 100 N·m·s/rad on a
#: 1e5 N/m wall) for 6 s, whose slave meets the wall at 3.4 s (the golden's 3 s stop
#: before it).
MORE = {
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
    "contact_wall[nominal m_s=0.02,c_m=0.3]": ("contact_wall", [
        "sim.duration=4.0", "controller.nominal.m_s=0.02", "controller.nominal.c_m=0.3"]),
    "contact_wall[pd,nominal m_m=0.02]": ("contact_wall", [
        "sim.duration=4.0", 'controller.kind="pd"', "controller.nominal.m_m=0.02"]),
    "contact_wall[control_dt=0.005,nominal m_m=0.01]": ("contact_wall", [
        "sim.duration=4.0", "sim.control_dt=0.005", "controller.nominal.m_m=0.01"]),
    "contact_wall[plant m_s=0.03,c_s=0.2]": ("contact_wall", [
        "sim.duration=4.0", "plant.m_s=0.03", "plant.c_s=0.2"]),
    "contact_wall[wall.angle=0.3]": ("contact_wall", ["sim.duration=4.0", "wall.angle=0.3"]),
}


def _cases() -> dict[str, tuple[str, list[str]]]:
    # paper_table2's golden 3 s stop before its contact, where u_s, a difference of ~100
    # N·m terms (K = 850 times the joint error) peaking at 1.0e-3 N·m, is within 5.8e-15
    # N·m (5.8e-12 of its own peak, ~6e-17 of its terms): its 6 s run (MORE) instead.
    cases = {name: case for name, case in make_golden.cases().items()
             if name != "paper_table2"}
    cases.update({name: (str(make_golden.SCENES / f"{scene}.toml"), overrides)
                  for name, (scene, overrides) in MORE.items()})
    return cases


CASES = _cases()
#: The one case with a wall that the slave does not reach (the hand's multisine, 3 s).
NO_CONTACT = ("contact_wall[impedance,multisine]",)
#: The fast loop's cases: the shipped scene (smc, a force) and the hand in contact.
FAST = ("contact_wall", "paper_table2[6 s]")


def frozen(case: str) -> dict[str, np.ndarray]:
    """The single-link loop's saved arrays of ``case``, by name (``packets.<name>``)."""
    prefix = f"{case}/"
    return {k.removeprefix(prefix): FLOAT_LOOP[k] for k in FLOAT_LOOP.files
            if k.startswith(prefix)}


def differences(saved: dict[str, np.ndarray], traj: mt.Trajectory) -> dict[str, float]:
    """Each saved array's max |Δ| from ``traj``'s (every 10th kept tick of a column, a
    (ticks, 1) one as 1-D; a packet array whole) over its peak; a boolean or integer
    array 0 or inf (equal or not); a column zero to rounding (``ZERO``) in both, 0."""
    out = {}
    for name, a in saved.items():
        b = (traj.packets[name.removeprefix("packets.")] if name.startswith("packets.")
             else np.asarray(traj[name])[::10])
        b = b.reshape(a.shape) if b.size == a.size else b  # a (ticks, 1) column: 1-D
        if a.shape != b.shape:
            out[name] = np.inf
        elif a.dtype.kind != "f":
            out[name] = 0.0 if np.array_equal(a, b) else np.inf
        elif np.abs(a).max(initial=0.0) < ZERO and np.abs(b).max(initial=0.0) < ZERO:
            out[name] = 0.0
        else:
            out[name] = float(np.abs(a - b).max() / np.abs(a).max())
    return out


def test_every_case_has_its_single_link_loop_arrays():
    assert {k.split("/")[0] for k in FLOAT_LOOP.files} == {*CASES, "paper_table2"}
    for case in CASES:
        assert set(mt.COLUMNS) <= set(frozen(case)), case


@pytest.mark.parametrize("case", [pytest.param(c, marks=() if c in FAST else pytest.mark.slow)
                                  for c in CASES])
def test_the_paper_pair_and_a_users_mjcf_of_it_give_the_single_link_loops_arrays(
        case, tmp_path):
    path, overrides = CASES[case]
    single = mt.load_scene(path, overrides)
    saved = frozen(case)
    for traj in (mt.run(single), mt.run(as_mjcf_pair(single, tmp_path))):
        diff = differences(saved, traj)
        worst = max(diff, key=diff.get)
        assert diff[worst] <= TOLERANCE, (worst, diff[worst])
    # the run does what the case is about: the wall is met where the scene has one
    assert saved["contact"].any() == (single.wall.enabled and case not in NO_CONTACT)
