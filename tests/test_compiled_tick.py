"""The compiled tick of arms with many joints (``compiled_tick``, ``run``'s path for every
shipped kind; the paper's pair through its n = 1 case too) against the reference loop
(``run_jointed`` with one scalar law a joint):
identical arrays over every channel and option the fast path takes, and the same stop,
at the same tick with the same rows, when a value leaves its bound."""

from __future__ import annotations

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop import simulate_jointed
from mj_teleop.plant.jointed import ArmPlant
from mj_teleop.scene import blocks


def _reference(scene: mt.Scene) -> mt.Trajectory:
    laws = simulate_jointed.jointed_controllers(scene, ArmPlant(blocks.arms_params(scene)),
                                                vector=False)
    return simulate_jointed.run_jointed(scene, controllers=laws)


def _same(fast: mt.Trajectory, plain: mt.Trajectory) -> None:
    assert fast.columns.keys() == plain.columns.keys()
    for name, col in fast.columns.items():
        np.testing.assert_array_equal(col, plain.columns[name], err_msg=name)
    for name, col in fast.packets.items():
        np.testing.assert_array_equal(col, plain.packets[name], err_msg=name)


@pytest.mark.parametrize("name, overrides", [
    # over the jittery, lossy network: the channel objects, not the inline FIFO
    ("planar2_wall_jitter", ["sim.duration=4.0"]),
    # no delay (a ring one deep), every third tick kept, the law alone (no compensation)
    ("planar2_wall", ["channel.T1=0.0", "channel.T2=0.0", "sim.log_every=3",
                      "arms.compensate=false", "sim.duration=4.0", 'controller.kind="pd"']),
    # unequal delays, gravity off
    ("planar2_wall", ["channel.T1=0.03", "channel.T2=0.11", "arms.gravity=false",
                      "sim.duration=4.0"]),
    # the operator an impedance along the push
    ("planar2_wall", ['human.kind="impedance"', "human.K_h=200.0", "human.B_h=10.0",
                      "human.value=0.12", "sim.duration=3.0"]),
    # the operator in joint space (arms.push_joints): a torque along w, and the hand's
    # implicit impedance on the tendon w·x
    ("planar2_wall", ["arms.push=[]", "arms.push_joints=[1.0, 0.3]", "human.value=-4.0",
                      "sim.duration=3.0"]),
    ("planar2_wall", ["arms.push=[]", "arms.push_joints=[1.0, 0.3]", 'human.kind="impedance"',
                      "human.K_h=20.0", "human.B_h=2.0", "human.value=-0.5",
                      "sim.duration=3.0"]),
    # ... sub-stepped: the hand's torque the mean of its per-step torques (compiled_tick.
    # substep), as the motors'
    ("planar2_wall", ["arms.push=[]", "arms.push_joints=[1.0, 0.3]", 'human.kind="impedance"',
                      "human.K_h=20.0", "human.B_h=2.0", "human.value=-0.5",
                      "sim.duration=3.0", "sim.control_dt=0.005"]),
    ("planar2_wall", ["arms.push=[]", "arms.push_joints=[1.0, 0.3]", "human.value=-4.0",
                      'controller.kind="wave"', "sim.duration=3.0", "sim.control_dt=0.002"]),
])
def test_the_compiled_tick_is_the_reference_loop(name, overrides):
    scene = mt.load_scene(name).with_overrides(overrides)
    fast = mt.run(scene)
    assert fast.contact.any()
    _same(fast, _reference(scene))


@pytest.mark.parametrize("bound, value, signal", [
    # x past its bound (the slave's shoulder, pushed 1e-6 rad up by the master's first
    # move), v while x is not, u, and the motors' ctrl (gravity's torque and K x_ref)
    ("x", 0.6000005, "x_s"), ("v", 0.05, "v_"), ("u", 0.5, "u_"),
    ("ctrl", 27.2, "ctrl of the master"),
])
def test_a_value_past_its_bound_stops_both_loops_alike(monkeypatch, bound, value, signal):
    # The bounds are the loops' own (LIMITS, mjMAXVAL); lowered here so that an ordinary
    # run crosses them: both loops stop at the same tick, name the same value and keep
    # the same rows before it.
    if bound == "ctrl":
        monkeypatch.setattr(simulate_jointed, "CTRL_LIMIT", value)
    else:
        monkeypatch.setitem(simulate_jointed._BOUNDS, bound, value)
    scene = mt.load_scene("planar2_wall").with_overrides(["sim.duration=3.0",
                                                          "sim.log_every=2"])
    with pytest.raises(mt.errors.DivergenceError) as fast:
        mt.run(scene)
    with pytest.raises(mt.errors.DivergenceError) as plain:
        _reference(scene)
    f, p = fast.value, plain.value
    assert f.signal.startswith(signal), f.signal
    assert (f.time, f.signal, f.value) == (p.time, p.signal, p.value)
    assert 0 < f.time < 3.0
    assert len(f.trajectory) == len(p.trajectory) == -(-round(f.time / scene.sim.tick) // 2)
    _same(f.trajectory, p.trajectory)


#: Each arms' scene over a jittery, lossy network (planar2_wall_jitter's channel on
#: openarm_table too), short.
_JITTER = {"planar2": ("planar2_wall_jitter", ["sim.duration=5.0"]),
           "openarm": ("openarm_table", ['channel.model="jitter"', 'channel.distribution="uniform"',
                                         "channel.jitter=0.02", "channel.loss=0.05",
                                         "sim.duration=1.5"])}
#: Every shipped kind but smc and pd (test_the_compiled_tick_is_the_reference_loop's),
#: with options that reach each branch of its law.
_KINDS = {
    "four_channel": ['controller.kind="four_channel"'],
    "four_channel gains": ['controller.kind="four_channel"', "controller.C1=0.9",
                           "controller.C2=0.7", "controller.C3=1.1", "controller.C4=0.8",
                           "controller.C5=0.3", "controller.C6=0.5"],
    **{f"tdpa {base} {mode}": ['controller.kind="tdpa"', f'controller.base="{base}"',
                               f'controller.mode="{mode}"', "controller.max_damping=50.0"]
       for base in ("pd", "smc", "four_channel", "wave") for mode in ("predict", "bound")},
    "wave": ['controller.kind="wave"'],
    "wave filter": ['controller.kind="wave"', "controller.filter_cutoff=40.0"],
    "wave observer": ['controller.kind="wave"', 'controller.force="observer"'],
    "wave pd": ['controller.kind="wave"', 'controller.local="pd"',
                'controller.master_local="pd"', "controller.filter_cutoff=20.0"],
    "wave observer pd": ['controller.kind="wave"', 'controller.force="observer"',
                         'controller.local="pd"', "controller.b=0.8"],
}


def _run_compiled(monkeypatch, scene: mt.Scene) -> mt.Trajectory:
    """``mt.run(scene)``, asserting that it took the compiled tick (a spy on it)."""
    calls = []
    compiled = simulate_jointed._run_compiled
    monkeypatch.setattr(simulate_jointed, "_run_compiled",
                        lambda *a: calls.append(1) or compiled(*a))
    fast = mt.run(scene)
    assert calls == [1]
    return fast


@pytest.mark.parametrize("arms", sorted(_JITTER))
@pytest.mark.parametrize("case", sorted(_KINDS))
def test_every_shipped_kind_runs_compiled_as_its_scalar_law(monkeypatch, arms, case):
    # run takes the compiled tick for the kind (the spy sees it) and gives the arrays of
    # the reference loop with one scalar law a joint (the kind's own module), every
    # column and packet; the sent fields ride the ring, so the jitter and losses of the
    # network reorder and drop them as they do the reference's packets.
    name, sets = _JITTER[arms]
    scene = mt.load_scene(name).with_overrides([*sets, *_KINDS[case]])
    assert simulate_jointed.compiles(scene)
    fast = _run_compiled(monkeypatch, scene)
    assert fast.contact.any()
    assert (fast.packets["packet_fate_m2s"] == 1).any()  # some packets lost
    if case.startswith("tdpa"):  # the passivity controller added damping (bound: or
        assert (fast.s_m != 0).any() or (fast.s_s != 0).any()  # it scaled the drive)
    _same(fast, _reference(scene))


@pytest.mark.parametrize("arms, S", [("planar2", 5), ("openarm", 2)])
@pytest.mark.parametrize("case", ["smc", "pd", "four_channel gains", "wave pd",
                                  "wave observer pd", "tdpa smc predict", "tdpa wave bound"])
def test_a_sub_stepped_run_is_compiled_as_the_reference_loop(monkeypatch, arms, S, case):
    # sim.control_dt = S sim.dt: the command held over S physics steps, the applied torque
    # and the plate's contact their means (ArmPlant.finish_stacked), the observers and
    # laws once a tick; the compiled tick (the spy sees it) gives the reference's arrays,
    # every other tick kept.
    name, sets = _JITTER[arms]
    scene = mt.load_scene(name).with_overrides([*sets, *_KINDS.get(case, [
        f'controller.kind="{case}"'])])
    scene = scene.with_overrides([f"sim.control_dt={S * scene.sim.dt!r}", "sim.log_every=2"])
    assert scene.sim.substeps == S
    fast = _run_compiled(monkeypatch, scene)
    assert fast.contact.any()
    _same(fast, _reference(scene))


#: arms.computed_torque (each joint's motor command P (u - Ĉ q̇) + Ĉ q̇ + h, the biases
#: set every tick): the operator in joint space, so that the slave reaches planar2's wall
_COMPUTED = ["arms.computed_torque=true", "arms.push=[]", "arms.push_joints=[1.0, 0.3]",
             "human.value=-4.0", "sim.duration=3.0"]


@pytest.mark.parametrize("name, overrides", [
    ("planar2_wall_jitter", [*_COMPUTED, 'controller.kind="pd"']),
    ("planar2_wall", [*_COMPUTED, 'controller.kind="pd"', "sim.control_dt=0.005",
                      "sim.log_every=2"]),
    ("planar2_wall", [*_COMPUTED, 'controller.kind="four_channel"']),
    ("planar2_wall", [*_COMPUTED, 'controller.kind="tdpa"']),
    ("planar2_wall", ["arms.computed_torque=true", "sim.duration=3.0",
                      'controller.kind="wave"']),
    ("openarm_table", ["arms.computed_torque=true", "sim.duration=3.0",
                       'controller.kind="pd"']),
], ids=["planar2 pd jitter", "planar2 pd S=5", "planar2 four_channel", "planar2 tdpa",
        "planar2 wave at the tip", "openarm pd"])
def test_computed_torque_runs_compiled_as_the_reference_loop(monkeypatch, name, overrides):
    # the compiled tick (the spy sees it) computes each side's P c - P_o (K q + W q̇) and
    # the biases as controllers.computed_torque.motor_command does, the law's own torque
    # as u: the reference's arrays bit for bit, in contact
    scene = mt.load_scene(name).with_overrides(overrides)
    fast = _run_compiled(monkeypatch, scene)
    assert fast.contact.any()
    _same(fast, _reference(scene))


#: The paper's pair (its n = 1 case, paper_pair.as_mjcf_pair) over contact_wall_jitter's
#: jittery, lossy channel, short: every kind, and sub-stepped.
_PAPER = ["sim.duration=4.0"]


@pytest.mark.parametrize("case", ["smc", "pd", *sorted(_KINDS), "smc S=5", "wave pd S=2"])
def test_every_shipped_kind_runs_compiled_on_the_paper_pair(monkeypatch, tmp_path, case):
    # issue 29's acceptance on the single-link pair: the compiled tick is the reference
    # loop's arrays bit for bit for every kind, over a jittery lossy channel, sub-stepped
    from mj_teleop.paper_pair import as_mjcf_pair

    kind, _, steps = case.partition(" S=")
    sets = _KINDS.get(kind, [f'controller.kind="{kind}"'])
    single = mt.load_scene("contact_wall_jitter", [*_PAPER, *sets])
    if steps:
        single = single.with_overrides([f"sim.control_dt={int(steps) * single.sim.dt!r}"])
    scene = as_mjcf_pair(single, tmp_path)
    assert scene.arms.jointed and simulate_jointed.compiles(scene)
    fast = _run_compiled(monkeypatch, scene)
    assert fast.contact.any() and (fast.packets["packet_fate_m2s"] != 0).any()  # the
    _same(fast, _reference(scene))  # network lost, dropped or delayed some


@pytest.mark.parametrize("overrides", [
    [],  # the operator at the tip (idle), smc
    ['controller.kind="wave"'],  # a wave's filter and local PD
    ["sim.control_dt=0.005"],  # sub-stepped
    ["arms.push=[]", "arms.push_joints=[1.0, 0.3]", 'human.kind="impedance"',
     "human.K_h=20.0", "human.B_h=2.0"],  # the hand in joint space, made idle
])
def test_identifications_torques_run_alike_in_both_loops_and_are_what_is_applied(
        overrides):
    # run_jointed's hand_torque and env_torque (identify_jointed's experiments, on the one
    # tick, issue 29; env_torque is mt.run's on every arm): the compiled tick and the
    # reference loop give the same arrays bit for bit; the master's torques are the
    # logged f_h, the operator's force is not applied, the environment's is in f_e (the
    # wall's contact is not: contact stays False), and each momentum observer settles on
    # its arm's torque (a constant step here: f_hat
    # is L/(s+L) of it, e^{-L t} of the step left, 0.5 s after it with L = 12/s: 0.25 %;
    # not sub-stepped: over sub-steps the observer sees the tick's mean torque, and its
    # error is the tick's: 3.4 % for wave at control_dt = 0.005 s)
    scene = mt.load_scene("planar2_wall").with_overrides(
        ["sim.duration=2.0", "wall.enabled=false", "human.value=3.0", *overrides])
    n, t = scene.sim.n_steps, np.arange(scene.sim.n_steps) * scene.sim.tick
    tau_h = np.zeros((n, 2))
    tau_e = np.zeros((n, 2))
    tau_h[t >= 1.0] = [0.2, -0.1]
    tau_e[t >= 1.0] = [-0.15, 0.05]
    fast = simulate_jointed.run_jointed(scene, hand_torque=tau_h, env_torque=tau_e)
    laws = simulate_jointed.jointed_controllers(scene, ArmPlant(blocks.arms_params(scene)),
                                                vector=False)
    _same(fast, simulate_jointed.run_jointed(scene, controllers=laws, hand_torque=tau_h,
                                             env_torque=tau_e))
    np.testing.assert_array_equal(fast.f_h, tau_h)
    np.testing.assert_array_equal(fast.f_e, tau_e)  # no contact: f_e is 0 + tau_e
    assert not fast.f_tip_h.any() and not fast.contact.any()
    if scene.sim.substeps > 1:
        return
    late = fast.t >= 1.5
    L = scene.controller.L_h
    for est, true in ((fast.f_h_hat, tau_h), (fast.f_e_hat, tau_e)):
        err = np.abs(est[late] - true[late]).max() / np.abs(true[late]).max()
        assert err < 2 * np.exp(-L * 0.5), err


@pytest.mark.parametrize("hold", [
    lambda a: a.copy(order="F"),       # Fortran order
    lambda a: a.astype(np.float32),    # another dtype
    lambda a: a.tolist(),              # a list of rows
])
def test_a_torque_input_runs_however_the_caller_holds_it(hold):
    # hand_torque and env_torque as a user may hold them, and read-only: the same run as
    # a plain array (the compiled tick takes its own C-ordered, writeable copy)
    scene = mt.load_scene("planar2_wall").with_overrides(["sim.duration=1.0"])
    n, t = scene.sim.n_steps, np.arange(scene.sim.n_steps) * scene.sim.tick
    tau = np.zeros((n, 2))
    tau[t >= 0.5] = [0.25, -0.5]  # exact in float32 too
    ro = tau.copy()
    ro.flags.writeable = False
    plain = simulate_jointed.run_jointed(scene, hand_torque=tau, env_torque=tau)
    for held in (hold(tau), ro):
        _same(simulate_jointed.run_jointed(scene, hand_torque=held, env_torque=held), plain)


@pytest.mark.parametrize("overrides", [[], ["sim.control_dt=0.005", "sim.log_every=2"]])
def test_an_environment_torque_in_contact_adds_to_the_walls_and_leaves_contact_alone(
        overrides):
    # mt.run's env_torque on arms with many joints, with the slave on the plate and the
    # operator pushing: both loops alike; f_e is the wall's contact torque (the run
    # without it, the same until the torque starts) plus the torque, and contact is the
    # wall's alone
    scene = mt.load_scene("planar2_wall").with_overrides(
        ["sim.duration=2.0", "arms.wall_position=[0.36, 0.0, 0.1]", "human.t_start=0.0",
         *overrides])
    n, t = scene.sim.n_steps, np.arange(scene.sim.n_steps) * scene.sim.tick
    tau_e = np.zeros((n, 2))
    tau_e[t >= 1.5] = [0.01, -0.02]
    fast = mt.run(scene, env_torque=tau_e)
    laws = simulate_jointed.jointed_controllers(scene, ArmPlant(blocks.arms_params(scene)),
                                                vector=False)
    _same(fast, simulate_jointed.run_jointed(scene, controllers=laws, env_torque=tau_e))
    plain = mt.run(scene)
    before = fast.t < 1.5
    assert fast.contact[before].any()
    _same(fast.__class__({c: v[before] for c, v in fast.columns.items()}),
          plain.__class__({c: v[before] for c, v in plain.columns.items()}))
    # after the torque starts the wall's own torque moves with the arm; the contact flag
    # still comes from the wall alone: the rows where f_e minus the torque is non-zero
    kept = tau_e[::scene.sim.log_every][:len(fast)]
    wall = fast.f_e - kept
    np.testing.assert_array_equal(fast.contact, wall.any(axis=1))


@pytest.mark.parametrize("name", ["contact_wall_jitter", "planar2_wall_jitter"])
def test_reference_run_is_the_plain_tick_and_run_the_compiled_one_alike(monkeypatch, name):
    # reference_run never takes the compiled tick (it ran it for the shipped kinds until
    # issue 29); run does, and gives its arrays bit for bit, on the paper's pair (its
    # n = 1 case) and on planar2, over a jittery lossy channel and sub-stepped.
    from mj_teleop import compiled_tick as ct

    scene = mt.load_scene(name, ["sim.duration=4.0", "human.t_start=0.2",
                                 "sim.control_dt=0.002"])
    real = ct.tick_begin
    calls = []

    def counted(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(ct, "tick_begin", counted)
    ref = mt.reference_run(scene)
    assert not calls
    fast = mt.run(scene)
    assert len(calls) == scene.sim.n_steps
    assert fast.contact.any()
    for c in fast.columns:
        np.testing.assert_array_equal(fast[c], ref[c], err_msg=c)
    for k, v in fast.packets.items():
        np.testing.assert_array_equal(v, ref.packets[k], err_msg=k)


#: Task-space scenes (issue 32, ``arms.coupling = "task"``) with options that reach each
#: branch of the task tick: the wrench rows and the orientation hold (stylus_openarm's
#: seven-joint follower), the clutch (released and engaged again, the blend), the jittery
#: lossy network, sub-steps, every third tick kept, no compensation, no posture, λ = 0.
_TASK = {
    "planar2_planar3": ("planar2_planar3", []),
    "stylus_openarm": ("stylus_openarm", ["sim.duration=1.5"]),
    "stylus_openarm pd": ("stylus_openarm", ["sim.duration=1.5", 'controller.kind="pd"']),
    "clutch": ("planar2_planar3", ["sim.duration=4.0", "arms.clutch=[1.5, 2.5]",
                                   "human.t_start=1.0", "human.rise=2.0"]),
    "jitter": ("planar2_planar3_jitter", []),
    "options": ("planar2_planar3", ["sim.control_dt=0.002", "sim.log_every=3",
                                    "arms.gravity=false", "arms.compensate=false",
                                    "arms.posture_K=0.0",
                                    "arms.posture_B=0.0", "arms.task_damping=0.0",
                                    "arms.scale=1.5", "arms.force_scale=0.5"]),
}


@pytest.mark.parametrize("case", [*sorted(_TASK), *(f"kind {k}" for k in sorted(_KINDS))])
def test_the_compiled_task_tick_is_the_plain_one(monkeypatch, case):
    # In task space the compiled tick (the spy sees it) gives the plain loop's arrays,
    # TaskSide's, every column (the task columns too) and packet: the tools' linear
    # algebra is task_kernels' in both, the laws the scalar laws' per axis.
    name, sets = _TASK[case] if case in _TASK else ("planar2_planar3", _KINDS[case[5:]])
    scene = mt.load_scene(name).with_overrides(["sim.duration=2.5", *sets])
    assert scene.arms.task and simulate_jointed.compiles(scene)
    fast = _run_compiled(monkeypatch, scene)
    # the slave meets the plate (four_channel's own gains: it swings off, F_m still acts)
    assert (fast.contact.any() and np.abs(fast["F_e_hat"]).max() > 0.5
            or case == "kind four_channel gains" and np.abs(fast["F_m"]).max() > 0.5)
    if case == "clutch":
        assert not fast["engaged"].all() and fast["engaged"][-1]
    _same(fast, simulate_jointed.run_jointed(scene, reference=True))


def test_the_compiled_task_tick_takes_an_environment_torque_and_stops_as_the_plain_one(
        monkeypatch):
    # run_jointed's env_torque (a pulse on the slave's joints) in task space, both loops;
    # then u's bound lowered so that both stop at the same tick naming the same value.
    scene = mt.load_scene("planar2_planar3").with_overrides(["sim.duration=2.0"])
    tau = np.zeros((scene.sim.n_steps, 3))
    tau[800:1000] = [0.0, 0.1, 0.2]
    fast = simulate_jointed.run_jointed(scene, env_torque=tau)
    _same(fast, simulate_jointed.run_jointed(scene, env_torque=tau, reference=True))
    monkeypatch.setitem(simulate_jointed._BOUNDS, "u", 0.5)
    with pytest.raises(mt.errors.DivergenceError) as fast:
        mt.run(scene)
    with pytest.raises(mt.errors.DivergenceError) as plain:
        simulate_jointed.run_jointed(scene, reference=True)
    f, p = fast.value, plain.value
    assert (f.time, f.signal, f.value) == (p.time, p.signal, p.value)
    assert 0 < f.time < 2.0
    _same(f.trajectory, p.trajectory)
