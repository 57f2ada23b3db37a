"""The controller interface on n joints (issue 29): a law over arrays
(``joint_arrays = True``) gets arrays (n,); a one-joint law over floats runs on any arm
as n deep copies of it, one a joint, through ``JointwiseController``.  Checked against
the tutorial's own class, the scene's compiled pd run and the run's own log."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import tutorials_damped

import mj_teleop as mt
from mj_teleop.controllers.base import StatePacket
from mj_teleop.controllers.vector import make_vector
from mj_teleop.errors import ArgumentError
from mj_teleop.scene import blocks

ROOT = Path(__file__).resolve().parent.parent
ARM3 = str(ROOT / "tests" / "data" / "arm3" / "arm3_wall.toml")


def _finite(traj: mt.Trajectory) -> bool:
    return all(np.isfinite(col).all() for col in traj.columns.values() if col.dtype.kind == "f")


@pytest.mark.parametrize("name, joints", [("planar2_wall", 2), ("openarm_table", 7),
                                          (ARM3, 3)])
def test_the_tutorials_one_joint_law_runs_on_every_arm(name, joints):
    # It crashed on every jointed scene ("truth value of an array is ambiguous"): its
    # command tests abs(v) > 0.05, a float's test.
    Damped = tutorials_damped()
    scene = mt.load_scene(name, ["sim.duration=1.0"])
    traj = mt.run(scene, controllers=(Damped(0.85, 0.45), Damped(0.85, 0.45)))
    assert traj.joints == joints
    rows = scene.sim.n_logged
    for col in ("x_m", "x_s", "v_m", "u_s", "f_e_hat", "x_m_T", "s_m", "s_s"):
        assert traj.columns[col].shape == (rows, joints), col
    assert _finite(traj)
    assert np.abs(traj.x_s - traj.x_s[0]).max() > 1e-3  # the slave followed the master


class _Recorder:
    """A one-joint law (PD toward the received state) that records, in a list shared by
    its copies (a class attribute: deepcopy copies the instance only), who saw what."""

    Packet = StatePacket
    seen: list = []

    def __init__(self, K: float, B: float):
        self.K, self.B, self.s = K, B, 0.0

    def initial_packet(self, x, v):
        return (x, v, 0.0)

    def send(self, x, v, f_hat):
        return (x, v, f_hat)

    def command(self, x, v, received, f_hat):
        self.seen.append((id(self), x, type(x), type(received.v)))
        return (self.K, self.B, received.x, received.v, 0.0)

    def update(self, v_new, u_applied, f_hat):
        self.s += 1.0  # its own count of ticks: a copy shared by joints would count n a tick


def test_each_joint_gets_its_own_copy_and_floats():
    scene = mt.load_scene(ARM3, ["sim.duration=0.4"])
    _Recorder.seen = []
    master = _Recorder(20.0, 2.0)
    traj = mt.run(scene, controllers=(master, _Recorder(20.0, 2.0)))
    n, ticks, every = traj.joints, scene.sim.n_steps, scene.sim.log_every
    assert len(_Recorder.seen) == 2 * n * ticks
    # Per tick the master's n commands, then the slave's n.
    seen = [_Recorder.seen[2 * n * k + i] for k in range(ticks) for i in range(n)]
    ids = [who for who, *_ in seen]
    assert len(set(ids)) == n and id(master) not in ids  # n copies; the object given idle
    assert ids[:n] * ticks == ids  # joint i is always the same copy
    assert all(issubclass(t, float) for _, _, tx, tv in seen for t in (tx, tv))
    x = np.array([x for _, x, *_ in seen]).reshape(ticks, n)
    np.testing.assert_array_equal(x[::every], traj.x_m)  # copy i saw joint i's x
    # s is logged before the tick's update: each copy counted its own ticks, once each.
    np.testing.assert_array_equal(traj.s_m[-1], np.full(n, (scene.sim.n_logged - 1) * every))
    assert master.s == 0.0


class _ArrayLaw(_Recorder):
    """The same PD over arrays, declared so."""

    joint_arrays = True

    def initial_packet(self, x, v):
        return (x, v, np.zeros_like(x))

    def command(self, x, v, received, f_hat):
        self.seen.append((x.copy(), f_hat.shape, tuple(np.shape(f) for f in received)))
        n = x.shape
        return (np.full(n, self.K), np.full(n, self.B), received[0], received[1], np.zeros(n))

    def update(self, v_new, u_applied, f_hat):
        assert v_new.shape == u_applied.shape == f_hat.shape == (3,)
        self.s = np.zeros(3)


def test_a_law_declaring_arrays_gets_arrays_of_the_joints():
    scene = mt.load_scene(ARM3, ["sim.duration=0.4"])
    _ArrayLaw.seen = []
    master, slave = _ArrayLaw(20.0, 2.0), _ArrayLaw(20.0, 2.0)
    traj = mt.run(scene, controllers=(master, slave))
    assert {(shape, fields) for _, shape, fields in _ArrayLaw.seen} == {((3,), ((3,),) * 3)}
    x = np.array([x for x, *_ in _ArrayLaw.seen[0::2]])  # the master's, tick by tick
    np.testing.assert_array_equal(x[::scene.sim.log_every], traj.x_m)
    assert master.s.shape == (3,)  # the object given ran: no copies


class _UserPD:
    """pd.PDController per joint as a user writes it: its packet, its command, over
    floats (``float()`` of a float changes no bit; of an array (n,) it fails)."""

    Packet = StatePacket

    def __init__(self, K: float, B: float):
        self.K, self.B, self.s = K, B, 0.0

    def initial_packet(self, x, v):
        return StatePacket(x, v, 0.0)

    def send(self, x, v, f_hat):
        return StatePacket(x, v, f_hat)

    def command(self, x, v, received, f_hat):
        return (self.K, self.B, float(received.x), float(received.v), 0.0)

    def update(self, v_new, u_applied, f_hat):
        pass


@pytest.mark.parametrize("name", ["planar2_wall", "planar2_wall_jitter"])
@pytest.mark.parametrize("master_kind", ["user", "vector"])
def test_a_users_one_joint_pd_is_the_scenes_pd_bit_for_bit(name, master_kind):
    # The scene's own pd runs compiled (compiled_tick, the vector laws' numbers); the
    # user's scalar pd, copied to every joint, runs the plain loop through
    # JointwiseController: the same expressions, so the same arrays, packets too.  With
    # master_kind "vector" the master is controllers.vector's pd (a law over arrays)
    # beside the user's slave: the two kinds of law in one pair.
    scene = mt.load_scene(name, ["sim.duration=2.0", 'controller.kind="pd"'])
    n = blocks.arm_model(scene).n
    params = blocks.joint_controller_params(scene, (np.ones(n), np.ones(n)),
                                            (np.zeros(n), np.zeros(n)))
    gains = {(p.master.K, p.master.B, p.slave.K, p.slave.B) for p in params}
    assert len(gains) == 1  # one object copied to every joint: the scene's gains are one
    (K_m, B_m, K_s, B_s), = gains
    master = _UserPD(K_m, B_m) if master_kind == "user" else make_vector("pd", params)[0]
    users = mt.run(scene, controllers=(master, _UserPD(K_s, B_s)))
    own = mt.run(scene)
    assert own.contact.any()  # the arms met the wall: the comparison covers contact
    assert users.columns.keys() == own.columns.keys()
    for col, values in own.columns.items():
        np.testing.assert_array_equal(users.columns[col], values, err_msg=col)
    for col, values in own.packets.items():
        np.testing.assert_array_equal(users.packets[col], values, err_msg=col)


class _Locked(_UserPD):
    def __init__(self, K, B):
        super().__init__(K, B)
        self.lock = threading.Lock()  # deepcopy cannot copy a lock


def test_a_one_joint_law_that_cannot_be_copied_is_refused_naming_it():
    scene = mt.load_scene("planar2_wall", ["sim.duration=0.3", "human.t_start=0.1"])
    with pytest.raises(ArgumentError, match=r"run: controllers: the slave \(_Locked\) is a "
                       r"one-joint law .* 2 joints.* cannot be copied: TypeError"):
        mt.run(scene, controllers=(_UserPD(1.0, 0.1), _Locked(1.0, 0.1)))
    # On the single-link pair it is not copied: it runs.
    one = mt.load_scene("contact_wall", ["sim.duration=0.3", "human.t_start=0.1"])
    assert mt.run(one, controllers=(_UserPD(1.0, 0.1), _Locked(1.0, 0.1))).x_m.ndim == 1


def test_a_marker_that_is_not_a_bool_is_refused():
    class Unsure(_UserPD):
        joint_arrays = "yes"

    for name in ("contact_wall", "planar2_wall"):
        scene = mt.load_scene(name, ["sim.duration=0.3", "human.t_start=0.1"])
        with pytest.raises(ArgumentError, match=r"the master \(Unsure\)\.joint_arrays = "
                           r"'yes': expected True .* or False/absent"):
            mt.run(scene, controllers=(Unsure(1.0, 0.1), _UserPD(1.0, 0.1)))
