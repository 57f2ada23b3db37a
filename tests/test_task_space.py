"""Unlike arms in task space (issue 32): a two-link master leads a redundant three-link
slave (``scenes/planar2_planar3.toml``), coupled at their tool points.

Each check is against something independent of the controller layer: MuJoCo's own
contact force on the plate and the operator's force at the master's tool (both logged
by the plant, not estimated), the ZOH low-pass that eqs. (5)-(7) are (``observer``'s
docstring), the damped least squares formulas written out here, and the arms'
configuration read back from MuJoCo.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop import metrics
from mj_teleop.controllers.task import (
    SINGULAR,
    damped_pinv,
    null_space_torque,
    task_inertia,
)
from mj_teleop.errors import SceneError

#: The scene's task axes (x and z of the vertical plane), as indices into a world vector.
AX = [0, 2]
#: The master's tool pushed along its arm's radial direction from its base (-0.8, 0, 0)
#: at its start (-0.5702, 0, 0.3321): a path that straightens the arm past its reach.
_RADIAL = np.array([-0.5702 + 0.8, 0.3321]) / np.hypot(-0.5702 + 0.8, 0.3321)
#: Free motion: no wall, the operator an impedance at the master's tool toward 3 cm along
#: +x (N/m, N·s/m), so the arms come to rest apart from the wall.
FREE = ("wall.enabled=false", 'human.kind="impedance"', "human.K_h=200.0", "human.B_h=10.0",
        "human.value=0.03")


#: The shipped task-space scenes and their axes.
SCENES = {"planar2_planar3": [0, 2], "stylus_openarm": [0, 1, 2]}


@functools.lru_cache(maxsize=16)
def _run(*overrides: str, name: str = "planar2_planar3") -> mt.Trajectory:
    return mt.run(mt.load_scene(name).with_overrides(list(overrides)))


def _low_pass(f: np.ndarray, L: float, dt: float) -> np.ndarray:
    """The ZOH low-pass L/(s + L) of a torque held over each tick (eqs. (5)-(7)'s discrete
    form, ``observer``): f̂_0 = 0, f̂_{k+1} = α f̂_k + (1 - α) f_k, α = exp(-L dt)."""
    a = np.exp(-L * dt)
    out = np.zeros_like(f)
    for k in range(len(f) - 1):
        out[k + 1] = a * out[k] + (1.0 - a) * f[k]
    return out


def _steady(tr: mt.Trajectory, after: float = 6.0) -> np.ndarray:
    return tr["t"] > after


@pytest.mark.parametrize("name", SCENES)
def test_the_tool_estimates_are_the_low_passed_forces_mujoco_applies(name):
    """F̂_e at the slave's tool (the damped J⁺ᵀ of the joints' momentum-observer estimates)
    is L/(s+L) of MuJoCo's contact force on the plate within 2 % of its peak, gravity on:
    the planar slave's tool (its capsule's end) and OpenArm's hand (a finger pad 2 cm off
    the tool point: its wrench is estimated, the force exact); the master's F̂_h likewise
    of the operator's force at its tool."""
    scene = mt.load_scene(name)
    tr = _run(name=name)
    dt, c, ax = scene.sim.tick, scene.controller, SCENES[name]
    for est, real, L in ((tr["F_e_hat"], tr["f_tip_e"][:, ax], c.L_e),
                         (tr["F_h_hat"], tr["f_tip_h"][:, ax], c.L_h)):
        peak = np.abs(real).max()
        assert peak > 1.5  # the push, and the contact it makes
        err = np.abs(est - _low_pass(real, L, dt)).max()
        assert err <= 0.02 * peak, (err, peak)
    assert tr["contact"][-2000:].all()  # steady contact at the end


def test_the_estimate_is_the_damped_pseudo_inverse_of_the_joint_estimates():
    """At the logged ticks F̂ is the force of Ŵ = J⁺ᵀ τ̂ with J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹, J the
    tool's Jacobian rows (``mj_jac``) at the logged joint angles."""
    from mj_teleop.simulate_jointed import arm_plant

    scene = mt.load_scene("planar2_planar3")
    tr = _run()
    plant = arm_plant(scene, visuals=False)
    m, d = plant.model, plant.data
    lam = scene.arms.task_damping
    for k in (0, 1500, 3000, 7999):
        d.qpos[plant.q_m], d.qpos[plant.q_s] = tr["x_m"][k], tr["x_s"][k]
        import mujoco

        mujoco.mj_forward(m, d)
        # the master's two joints: its tool's force along x, z; the slave's three: its
        # wrench in the plane (x, z and the moment about y), the force its first two
        for side, tau, est, rows in ((1.0, tr["f_h_hat"][k], tr["F_h_hat"][k], [0, 2]),
                                     (-1.0, tr["f_e_hat"][k], tr["F_e_hat"][k], [0, 2, 4])):
            _, J, _, _ = plant.tool_state(side)
            J = J[rows]
            want = np.linalg.solve(J @ J.T + lam**2 * np.eye(len(rows)), J @ tau)[:2]
            np.testing.assert_allclose(est, want, rtol=0, atol=1e-12 * (1 + abs(want).max()))


def test_damped_least_squares_and_null_space_formulas():
    """``damped_pinv``, ``task_inertia`` and ``null_space_torque`` against their
    definitions: J J⁺ = I at λ = 0 for a J of full row rank; Λ = (J M⁻¹ Jᵀ)⁻¹; a null-space
    torque gives the tool no acceleration (J M⁻¹ τ = 0) and leaves a torque Jᵀ F as it is
    projected away."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(2, 3))
    A = rng.normal(size=(3, 3))
    M = A @ A.T + 3 * np.eye(3)
    np.testing.assert_allclose(J @ damped_pinv(J, 0.0), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(task_inertia(J, M), np.linalg.inv(J @ np.linalg.inv(M) @ J.T),
                               rtol=1e-12)
    tau = null_space_torque(J, M, rng.normal(size=3))
    assert abs(J @ np.linalg.solve(M, tau)).max() < 1e-12
    F = rng.normal(size=2)
    assert abs(null_space_torque(J, M, J.T @ F)).max() < 1e-12


def _rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.diag(R))


@pytest.mark.parametrize("n, d", [(2, 2), (3, 2), (3, 3), (7, 3), (7, 1)])
def test_the_ticks_kernels_are_lapacks_numbers(n, d):
    """``task_kernels`` (the arithmetic both ticks share, every sum left to right) against
    numpy's LAPACK and the formulas written out here, on random poses: the solve, J's least
    singular value (also within 1e-9 of it near a singularity, σ_min = 1e-4 of σ_max), the
    tool's read (J_w⁺ with the rotation rows, the estimate) and its torque (Jᵀ F, the
    orientation hold, the null-space posture), each within 1e-11 of its scale; and an
    exactly singular undamped J_w J_wᵀ gives NaN, not a number."""
    from mj_teleop import task_kernels as tk

    rng = np.random.default_rng(n * 10 + d)
    for _ in range(20):
        A = rng.normal(size=(n, n))
        M = A @ A.T + 0.5 * np.eye(n)
        B = rng.normal(size=(n, 2))
        X = np.empty_like(B)
        tk.cho_solve(M, B, X)
        np.testing.assert_allclose(X, np.linalg.solve(M, B), rtol=0,
                                   atol=1e-11 * abs(X).max())
        J6 = rng.normal(size=(6, n))
        axes = np.sort(rng.choice(3, size=d, replace=False)).astype(np.int64)
        J = J6[axes]
        assert tk.least_singular(np.ascontiguousarray(J)) == pytest.approx(
            np.linalg.svd(J, compute_uv=False)[-1], rel=1e-11)
        rows = np.array([*axes, 3, 4, 5][:max(d, min(n, d + 3))], dtype=np.int64)
        lam, v, f_hat = 0.05, rng.normal(size=n), rng.normal(size=n)
        p, Jr, Jp = np.empty(d), np.empty((d, n)), np.empty((n, rows.size))
        pd, F = np.empty(d), np.empty(d)
        p6 = rng.normal(size=3)
        sigma = tk.tool_read(J6, p6, axes, rows, lam, v, f_hat, p, Jr, Jp, pd, F)
        Jw = J6[rows]
        want = np.linalg.solve(Jw @ Jw.T + lam**2 * np.eye(rows.size), Jw).T
        np.testing.assert_allclose(Jp, want, rtol=0, atol=1e-11 * abs(want).max())
        np.testing.assert_allclose(F, (want.T @ f_hat)[:d], rtol=0, atol=1e-11 * abs(F).max())
        np.testing.assert_array_equal(p, p6[axes])
        np.testing.assert_allclose(pd, J @ v, rtol=1e-12, atol=1e-14)
        assert sigma == pytest.approx(np.linalg.svd(J, compute_uv=False)[-1], rel=1e-11)
        R, R0 = _rotation(rng), _rotation(rng)
        force, q0, x = rng.normal(size=d), rng.normal(size=n), rng.normal(size=n)
        K_o, B_o, K_p, B_p = (0.0, 0.0, 2.0, 0.2) if n < d + 3 else (3.0, 0.3, 2.0, 0.2)
        tau = np.empty(n)
        tk.tool_torque(np.ascontiguousarray(J), J6, R, R0, K_o, B_o, K_p, B_p, q0, x, v, M,
                       lam, force, tau)
        # the plain formulas (controllers.task's docstring)
        want = J.T @ force
        J_null = J
        if K_o:
            J_rot = J6[3:]
            turn = 0.5 * np.cross(R.T, R0.T).sum(axis=0)
            want = want + J_rot.T @ (K_o * turn - B_o * (J_rot @ v))
            J_null = np.vstack((J, J_rot))
        tau0 = K_p * (q0 - x) - B_p * v
        Minv_Jt = np.linalg.solve(M, J_null.T)
        Jbar = Minv_Jt @ np.linalg.inv(J_null @ Minv_Jt + lam**2 * np.eye(len(J_null)))
        want = want + tau0 - J_null.T @ (Jbar.T @ tau0)
        np.testing.assert_allclose(tau, want, rtol=0, atol=1e-11 * abs(want).max())
    # near a singularity: two rows almost parallel
    J = np.array([[1.0, 0.0, 0.0], [1.0, 1e-4, 0.0]])
    assert tk.least_singular(J) == pytest.approx(np.linalg.svd(J, compute_uv=False)[-1],
                                                 rel=1e-9)
    out = np.empty((2, 3))
    tk.cho_solve(np.array([[1.0, 1.0], [1.0, 1.0]]), np.ones((2, 3)), out)
    assert np.isnan(out).all()


#: Each law in task space (docs/howto/task-space.md derives its steady state): wave with its
#: task-space impedance (b = B_s, N·s/m), 12 s to settle, and with b = 20 N·s/m; tdpa over
#: its default base (pd) and over smc.
LAWS = {
    "smc": ['controller.kind="smc"'],
    "pd": ['controller.kind="pd"'],
    "four_channel": ['controller.kind="four_channel"'],
    "wave": ['controller.kind="wave"', "sim.duration=12.0"],
    "wave b": ['controller.kind="wave"', "controller.b=20.0", "sim.duration=12.0"],
    "wave pd": ['controller.kind="wave"', 'controller.local="pd"',
                'controller.master_local="pd"', "sim.duration=12.0"],
    "tdpa": ['controller.kind="tdpa"'],
    "tdpa smc": ['controller.kind="tdpa"', 'controller.base="smc"'],
}


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("law", LAWS)
def test_steady_contact_balances_the_operator_and_reflects_the_estimate(law, name):
    """In steady contact (the last 2 s) the master's motors' force at its tool (F_m)
    balances the operator's (f_tip_h) within 2 %, and equals minus κ times the slave's
    estimate (F̂_e: the reflected force; κ = 1 on planar2_planar3, 0.1 on stylus_openarm)
    within 2 %; the estimate is the wall's force within 2 %, and that is the operator's
    over κ: every law (measured at most 0.04 %, 0.74 %, 0.72 % and 0.78 %)."""
    scene = mt.load_scene(name)
    kappa, ax = scene.arms.force_scale, SCENES[name]
    tr = _run(*LAWS[law], name=name)
    w = _steady(tr, tr["t"][-1] - 2.0)
    F_h, F_m = tr["f_tip_h"][w][:, ax].mean(0), tr["F_m"][w].mean(0)
    F_e_hat, F_e = tr["F_e_hat"][w].mean(0), tr["f_tip_e"][w][:, ax].mean(0)
    size = np.abs(F_h).max()
    assert size == pytest.approx(scene.human.value)
    assert np.abs(F_m + F_h).max() <= 0.02 * size
    assert np.abs(F_m + kappa * F_e_hat).max() <= 0.02 * size
    assert np.abs(F_e_hat - F_e).max() <= 0.02 * size / kappa
    assert np.abs(F_e - F_h / kappa).max() <= 0.02 * size / kappa


def test_force_scale_scales_the_reflected_force_and_scale_the_motion():
    """force_scale κ = 2: the slave pushes the wall with half the operator's force and the
    master reflects κ times its estimate (each within 2 % in steady contact); scale α = 2 in
    free motion: the slave's tool moves α times as far as the master's (within 0.1 %)."""
    tr = _run("arms.force_scale=2.0")
    w = _steady(tr)
    F_h = tr["f_tip_h"][w][:, AX].mean(0)
    F_e, F_e_hat, F_m = (tr["f_tip_e"][w][:, AX].mean(0), tr["F_e_hat"][w].mean(0),
                         tr["F_m"][w].mean(0))
    assert np.abs(F_e - F_h / 2).max() <= 0.02 * 2.0
    assert np.abs(F_m + 2.0 * F_e_hat).max() <= 0.02 * 4.0
    for scale in (1.0, 2.0):
        tr = _run(*FREE, f"arms.scale={scale}")
        w = _steady(tr)
        moved_m = tr["p_m"][w].mean(0) - tr["p_m"][0]
        moved_s = tr["p_s"][w].mean(0) - tr["p_s"][0]
        assert moved_m[0] == pytest.approx(0.03, rel=0.05)
        assert moved_s[0] / moved_m[0] == pytest.approx(scale, rel=1e-3)


def test_the_redundant_slave_holds_its_posture_in_the_null_space():
    """A torque pulse on the slave's joints in the null space of its tool Jacobian (0.2 N·m
    on the wrist, projected; 0.2 s at t = 1 s) moves the redundant arm's posture, not its
    tool: with the posture task the arm is back within 0.01 rad of the posture of the same
    run without the pulse (measured 0.0056), without it the posture is left more than 0.5
    rad away (measured 0.72-0.78); either way its joints come to rest below 1e-3 rad/s
    (measured at most 3.4e-4 over the last second), in free motion and in steady contact."""
    from mj_teleop.simulate_jointed import arm_plant, run_jointed

    for extra in (FREE, ()):
        scene = mt.load_scene("planar2_planar3").with_overrides(list(extra))
        plant = arm_plant(scene, visuals=False)
        plant.begin()
        _, J, M, _ = plant.tool_state(-1.0)
        pulse = null_space_torque(J[AX], M, np.array([0.0, 0.0, 0.2]))
        tau = np.zeros((scene.sim.n_steps, 3))
        tau[1000:1200] = pulse
        for posture in (True, False):
            sc = scene if posture else scene.with_overrides(["arms.posture_K=0.0",
                                                             "arms.posture_B=0.0"])
            calm, pushed = run_jointed(sc), run_jointed(sc, env_torque=tau)
            off = np.abs(pushed["x_s"][-1] - calm["x_s"][-1]).max()
            assert off < 0.01 if posture else off > 0.5, (extra, posture, off)
            assert np.abs(pushed["v_s"][-1000:]).max() < 1e-3


def test_reengaging_the_clutch_leaves_no_force_step():
    """The clutch released from 3 to 4 s while the operator's hand moves the master on (a
    ramp to 3 cm over 2.5-4.5 s): released, the master's law force is off and the slave
    holds; engaged, the offset is re-indexed and the law's force blended in over
    ``ENGAGE_RAMP``, so the master's force changes by less than 0.02 N from one tick to the
    next around the engagement (measured 0.0058 N; without the blend 0.57 N, its damping on
    the moving master), and the slave goes on from where it was held."""
    tr = _run(*FREE, "human.t_start=2.5", "human.rise=2.0", "arms.clutch=[3.0, 4.0]")
    t = tr["t"]
    off = (t >= 3.0) & (t < 4.0)
    assert not tr["engaged"][off].any() and tr["engaged"][~off].all()
    assert np.abs(tr["F_m"][off]).max() == 0.0
    k = int(np.flatnonzero(t >= 4.0)[0])
    step = np.abs(np.diff(tr["F_m"][k - 2:k + 200], axis=0)).max()
    assert step < 0.02, step
    held = tr["p_s"][(t >= 3.5) & (t < 4.0)]
    assert np.ptp(held, axis=0).max() < 1e-4  # the slave holds while released
    # engaged again the slave follows the master's moves from the held point
    moved_m = tr["p_m"][-1] - tr["p_m"][k]
    moved_s = tr["p_s"][-1] - tr["p_s"][k]
    assert moved_s[0] == pytest.approx(moved_m[0], rel=0.02)


def test_a_path_past_the_masters_reach_stays_bounded_and_is_reported():
    """The operator pulls the master's tool 0.2 m along its arm, past its reach: its tool
    Jacobian's least singular value falls below ``SINGULAR``; the damped inverse keeps the
    estimate and the motors' force bounded (below the operator's own force), and the
    metrics report the pose (``sigma_min_m``, ``near_singular_fraction``)."""
    push = f"arms.push=[{_RADIAL[0]:.6f}, 0.0, {_RADIAL[1]:.6f}]"
    tr = _run(*FREE[:-1], "human.value=0.2", "human.rise=3.0", push)
    m = metrics.compute(tr)
    assert m["sigma_min_m"] < 0.25 * SINGULAR
    assert m["near_singular_fraction"] > 0.3
    hand = np.linalg.norm(tr["f_tip_h"], axis=1).max()
    assert np.linalg.norm(tr["F_m"], axis=1).max() < hand
    assert np.linalg.norm(tr["F_h_hat"], axis=1).max() < 2 * hand


def test_unlike_joint_counts_under_joint_coupling_are_refused_naming_both(tmp_path):
    """planar2_planar3's pair under ``coupling = "joint"`` (its task keys removed): refused,
    naming both joint lists and the task coupling."""
    from mj_teleop._resources import scenes_dir

    text = (scenes_dir() / "planar2_planar3.toml").read_text()
    keep = [line for line in text.splitlines()
            if not line.startswith(("coupling", "task_axes", "master_q0", "posture_"))]
    path = tmp_path / "scenes" / "joint.toml"
    path.parent.mkdir()
    (tmp_path / "models").symlink_to(scenes_dir().parent / "models")
    path.write_text("\n".join(keep) + "\n")
    with pytest.raises(SceneError) as err:
        mt.load_scene(path)
    text = str(err.value)
    assert "arms.slave_joints" in text and "slave_shoulder, slave_elbow, slave_wrist" in text
    assert "master_shoulder, master_elbow" in text and "coupling = \"task\"" in text


@pytest.mark.parametrize("override, key, says", [
    ('arms.coupling="tool"', "arms.coupling", "'joint'"),
    ('arms.task_axes="zx"', "arms.task_axes", "in order"),
    ("arms.scale=0.0", "arms.scale", "from 0.01"),
    ("arms.clutch=[2.0, 1.0]", "arms.clutch", "increasing"),
    ("arms.task_m_nom=[1.0]", "arms.task_m_nom", "2 masses"),
    ("arms.master_q0=[0.1]", "arms.master_q0", "2 angles"),
    ("arms.m_nom=[0.1, 0.1, 0.1]", "arms.m_nom", "joint-space only"),
])
def test_bad_task_keys_are_refused_naming_the_key(override, key, says):
    with pytest.raises(SceneError) as err:
        mt.load_scene("planar2_planar3").with_overrides([override])
    assert key in str(err.value) and says in str(err.value)


def test_task_keys_under_joint_coupling_are_refused():
    with pytest.raises(SceneError, match="arms.scale.*coupling = 'task'"):
        mt.load_scene("planar2_wall").with_overrides(["arms.scale=2.0"])


def test_the_jittery_lossy_network_keeps_the_estimate():
    """planar2_planar3_jitter (0.1 s + up to 20 ms of jitter, 5 % loss each way): the
    slave's tool estimate is still L/(s+L) of the contact force within 2 % of its peak,
    and the contact settles to the push."""
    scene = mt.load_scene("planar2_planar3_jitter")
    tr = mt.run(scene)
    real = tr["f_tip_e"][:, AX]
    err = np.abs(tr["F_e_hat"] - _low_pass(real, scene.controller.L_e, scene.sim.tick)).max()
    assert err <= 0.02 * np.abs(real).max()
    assert tr["f_tip_e"][-1000:, 0].mean() == pytest.approx(4.0, rel=0.02)


def test_a_task_run_folder_round_trips(tmp_path):
    """A task-space run folder (its per-side joints, the axes; the MJCF pair copied in)
    reads back with ``load_run``, every column equal, and its scene reruns to the same
    arrays."""
    from mj_teleop.runfolder import load_run, write_run

    scene = mt.load_scene("planar2_planar3").with_overrides(["sim.duration=1.0"])
    tr = mt.run(scene)
    out = tmp_path / "run"
    out.mkdir()
    write_run(out, scene, tr)
    scene_back, back = load_run(out)
    assert set(back.columns) == set(tr.columns)
    again = mt.run(scene_back)
    for name, col in tr.columns.items():
        np.testing.assert_array_equal(back[name], col, err_msg=name)
        np.testing.assert_array_equal(again[name], col, err_msg=name)


def test_the_rerun_recording_and_the_video_of_a_task_space_run(tmp_path):
    """``mj-teleop run planar2_planar3 --rrd --video``: the recording holds exactly the
    listed entities (the packets and the task columns one a task axis, the ghost tool
    points instead of ghost arms), each task column reads back at every tick, and the
    ghost points are where the packets put the tools (the slave's target x_m^T; the
    slave's tool mapped back to the master's workspace); the video is written."""
    pytest.importorskip("rerun")
    from conftest import run_cli
    from rrd_reader import Recording

    from mj_teleop import recording
    from mj_teleop import recording_jointed as rj
    from mj_teleop.render.jointed import tool_ghosts
    from mj_teleop.runfolder import load_run

    out = tmp_path / "run"
    code, _, err = run_cli(["run", "planar2_planar3", "--set", "sim.duration=1.0",
                            "--set", "arms.scale=2.0", "--rrd", "--video", "--width", "320",
                            "--height", "240", "-q", "--out", str(out)])
    assert code == 0, err
    assert (out / "run.mp4").stat().st_size > 0
    scene, traj = load_run(out)
    rec = Recording(out / "run.rrd")
    assert rec.entities() == {"/" + p for p in recording.entity_paths(scene=scene, video=True)}
    for i, axis in enumerate("xz"):
        for c in ("p_s", "y_m", "F_e_hat", "x_m_T"):
            np.testing.assert_array_equal(rec.series(rj.axis_path(c, axis))[1],
                                          traj[c][:, i], err_msg=f"{c} {axis}")
    k = len(traj) // 2
    ghosts = tool_ghosts(traj, scene, k)
    np.testing.assert_array_equal(ghosts[0][AX], traj["x_m_T"][k])
    # the master's ghost: its tool moved by the slave's offset from its target, over α
    np.testing.assert_allclose(ghosts[1][AX] - traj["p_m"][k],
                               (traj["x_s_T"][k] - traj["y_m"][k]) / 2.0, atol=1e-15)


#: A user's four-joint arm (a yaw and three pitches), written for the two-file test.
_ARM4 = """<mujoco model="arm4">
  <compiler angle="radian"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <default><joint type="hinge" damping="0.05"/>
    <geom type="capsule" size="0.015" contype="0" conaffinity="0"/></default>
  <worldbody>
    <body name="base">
      <joint name="yaw" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
      <body name="l1" pos="0 0 0.05">
        <joint name="j1" axis="0 -1 0"/>
        <inertial pos="0.1 0 0" mass="0.4" diaginertia="0.0001 0.0013 0.0013"/>
        <geom fromto="0 0 0 0.2 0 0"/>
        <body name="l2" pos="0.2 0 0">
          <joint name="j2" axis="0 -1 0"/>
          <inertial pos="0.08 0 0" mass="0.3" diaginertia="0.0001 0.0006 0.0006"/>
          <geom fromto="0 0 0 0.16 0 0"/>
          <body name="l3" pos="0.16 0 0">
            <joint name="j3" axis="0 -1 0"/>
            <inertial pos="0.05 0 0" mass="0.2" diaginertia="0.00005 0.0002 0.0002"/>
            <geom fromto="0 0 0 0.1 0 0"/>
            <site name="tip" pos="0.1 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="yaw"/><motor joint="j1"/><motor joint="j2"/><motor joint="j3"/>
  </actuator>
</mujoco>
"""


def test_a_users_two_file_pair_of_three_and_four_joints(tmp_path):
    """A user's pair in two files, the shipped stylus (three joints) leading a four-joint
    arm written here (``arms.master_file``, ``arms.slave_file``): the columns are each
    side's joints and the three axes; the four-joint slave (a force estimate alone: four
    joints are too few for the wrench) sees L/(s+L) of its contact force within 2 % of
    the peak (measured 1.2 %); in steady contact the wall takes the operator's force over
    κ = 0.1 and the master reflects it, each within 2 %."""
    import shutil

    from mj_teleop._resources import models_dir, scenes_dir

    shutil.copy(models_dir() / "stylus.xml", tmp_path / "stylus.xml")
    (tmp_path / "arm4.xml").write_text(_ARM4)
    text = (scenes_dir() / "stylus_openarm.toml").read_text()
    text = text[:text.index("[arms]")].replace("value = 2.0 ", "value = 0.5 ") + """[arms]
model = "mjcf"
master_file = "stylus.xml"
slave_file = "arm4.xml"
slave_pos = [0.6, 0.0, 0.0]
master_tip = "stylus_tip"
slave_tip = "tip"
coupling = "task"
master_q0 = [0.0, 0.8, -1.8]
q0 = [0.0, 0.5, -0.8, -0.5]
scale = 2.0
force_scale = 0.1
posture_K = 2.0
posture_B = 0.2
push = [1.0, 0.0, 0.0]
wall_position = [1.035, 0.0, 0.027]
wall_normal = [1.0, 0.0, 0.0]
"""
    (tmp_path / "scene.toml").write_text(text)
    scene = mt.load_scene(tmp_path / "scene.toml")
    tr = mt.run(scene)
    assert (tr["x_m"].shape[1], tr["x_s"].shape[1], tr["x_m_T"].shape[1]) == (3, 4, 3)
    real = tr["f_tip_e"]
    err = np.abs(tr["F_e_hat"] - _low_pass(real, scene.controller.L_e, scene.sim.tick)).max()
    assert err <= 0.02 * np.abs(real).max()
    w = _steady(tr)
    F_h, F_e, F_m = (tr["f_tip_h"][w].mean(0), tr["f_tip_e"][w].mean(0),
                     tr["F_m"][w].mean(0))
    assert np.abs(F_e - F_h / 0.1).max() <= 0.02 * 5.0
    assert np.abs(F_m + F_h).max() <= 0.02 * 0.5


@pytest.mark.parametrize("name", SCENES)
def test_a_served_side_fed_the_runs_packets_is_that_runs_side(name):
    """``serve`` in task space (a packet holds the tool point's axes): each side served
    offline (``serve.replay``) with the packets the one loop's run delivered to it
    (x_m^T, v_m^T, f̂_h^T at the slave; the slave's at the master) is that run's side, bit
    for bit: its joints, its law, its estimates at the tool, the contact."""
    from mj_teleop.serve import replay, served_joints

    scene = mt.load_scene(name).with_overrides(["sim.duration=3.0"])
    assert served_joints(scene) == len(SCENES[name])
    tr = mt.reference_run(scene)
    n = len(tr)
    for side, T, them, mine in (
            ("slave", scene.T1_ticks, "m", ("x_s", "v_s", "u_s", "f_e", "f_e_hat", "s_s", "p_s",
                                            "pd_s", "F_e_hat", "F_s", "sigma_s", "f_tip_e",
                                            "wall_x", "contact")),
            ("master", scene.T2_ticks, "s", ("x_m", "v_m", "u_m", "f_h", "f_h_hat", "s_m",
                                             "p_m", "pd_m", "F_h_hat", "F_m", "sigma_m",
                                             "y_m", "engaged", "f_tip_h"))):
        f = "f_h_hat_T" if them == "m" else "f_e_hat_T"
        ticks = {"held_seq": np.where(np.arange(n) >= T, np.arange(n) - T, -1),
                 "held_x": tr[f"x_{them}_T"], "held_v": tr[f"v_{them}_T"],
                 "held_f_hat": tr[f], "held_age": np.zeros(n)}
        served = replay(scene, side, ticks).trajectory
        for c in mine:
            np.testing.assert_array_equal(served[c], tr[c], err_msg=f"{side}: {c}")
        if side == "slave":  # what it knows of the master: the tool it holds
            np.testing.assert_array_equal(served["y_m"], tr["x_m_T"])


def test_a_served_task_space_side_whose_peer_falls_silent_keeps_only_its_damping():
    """Past ``timeout`` without a new packet a served task-space side holds safe with its
    law's damping alone: the force at its tool is -B ẏ (B = ``controller.B_s``), tick for
    tick, and the ``hold`` column says so."""
    from mj_teleop.serve import replay

    scene = mt.load_scene("planar2_planar3").with_overrides(["sim.duration=2.0"])
    tr = mt.reference_run(scene)
    n, T = len(tr), scene.T1_ticks
    age = np.where(np.arange(n) >= 1200, 1.0 + 1e-3 * (np.arange(n) - 1200), 0.0)
    ticks = {"held_seq": np.where(np.arange(n) >= T, np.arange(n) - T, -1),
             "held_x": tr["x_m_T"], "held_v": tr["v_m_T"], "held_f_hat": tr["f_h_hat_T"],
             "held_age": age}
    run = replay(scene, "slave", ticks, timeout=0.5)
    held = run.ticks["hold"]
    assert held[1200:].all() and not held[:1200].any()
    served = run.trajectory
    np.testing.assert_array_equal(served["F_s"][1200:],
                                  -scene.controller.B_s * served["pd_s"][1200:])
    np.testing.assert_array_equal(served["F_s"][:1200], tr["F_s"][:1200])


@pytest.fixture(scope="module", params=sorted(SCENES))
def identified(request):
    """(scene name, its identification in task space): 1-5 rad/s, two analysed periods."""
    from mj_teleop.identify import identify

    scene = mt.load_scene(request.param)
    return request.param, identify(scene, w_min=1.0, w_max=5.0, n_lines=5, periods=2)


@pytest.mark.slow
def test_identify_measures_each_task_axis_as_the_sampled_task_loop(identified):
    """``identify`` in task space, axis by axis in the slave's coordinates (the master's
    force over κ, its tool's velocity times α): the hybrid matrix measured in MuJoCo is
    the sampled task loop's (``TaskMaps`` linearised at the start, the control tick) within
    1e-3 at every line (measured 2.2e-4 on planar2_planar3, 1.1e-4 on stylus_openarm, α = 2
    and κ = 0.1), and so is how far the other axes move (within 3 %); on planar2_planar3,
    whose tool inertia is nearly diagonal, the one-axis two-port (the diagonal of Λ at the
    start) is within 1 dB and 5 degrees too (measured 0.09 dB, 0.6 degrees)."""
    name, result = identified
    assert result.growth < 0
    assert result.names == tuple(mt.load_scene(name).arms.task_axes)
    for i, ident in enumerate(result.joints):
        assert ident.model == "smc_boundary" and ident.max_sliding < 1.0
        mask, rel = result.relative_errors(i, "sampled")
        assert mask.all() and rel.max() < 1e-3, rel.max(axis=0)
        measured, model = result.cross_coupling(i), result.cross_coupling(i, "sampled")
        for key in measured:
            assert measured[key] == pytest.approx(model[key], rel=0.03), (i, key)
        if name == "planar2_planar3":
            for r, c in ((0, 0), (1, 0), (0, 1), (1, 1)):
                used, db, deg = ident.errors(r, c)
                assert used.all(), (i, r, c)
                assert np.abs(db).max() < 1.0 and np.abs(deg).max() < 5.0, (i, r, c)


@pytest.mark.slow
def test_the_identify_command_writes_each_task_axis_report(tmp_path):
    from conftest import run_cli

    out = tmp_path / "id"
    code, stdout, stderr = run_cli(["identify", "planar2_planar3", "--out", str(out),
                                    "--lines", "2", "--periods", "2", "--w-min", "4",
                                    "--w-max", "8"])
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "identify.json", "identify.npz", "identify_x.png", "identify_z.png", "status.json"]
    assert "axis 0 (x)" in stdout and "axis 1 (z)" in stdout and "2 axes" in stdout
    with np.load(out / "identify.npz") as z:
        assert list(z["joints"]) == ["x", "z"]
        assert np.isnan(z["h_coupled"]).all() and np.isfinite(z["h_sampled"]).all()


def test_wave_in_task_space_defaults_its_impedance_to_the_slaves_damping(tmp_path):
    """wave's ``b`` not given on arms coupled in task space is ``controller.B_s`` (N·s/m),
    wave's own or under tdpa, and is written with the scene; given, it is kept; in joint
    space the default stays the paper pair's 0.45 N·m·s/rad."""
    from mj_teleop.scene import to_toml

    scene = mt.load_scene("planar2_planar3")
    wave = scene.with_overrides(['controller.kind="wave"'])
    assert wave.controller.options.b == scene.controller.B_s == 30.0
    tdpa = scene.with_overrides(['controller.kind="tdpa"', 'controller.base="wave"'])
    assert tdpa.controller.options.base_options.b == 30.0
    given = scene.with_overrides(['controller.kind="wave"', "controller.b=5.0"])
    assert given.controller.options.b == 5.0
    assert mt.load_scene("planar2_wall").with_overrides(
        ['controller.kind="wave"']).controller.options.b == 0.45
    (tmp_path / "scene.toml").write_text(to_toml(wave.with_overrides(["controller.B_s=40.0"])))
    assert mt.load_scene(tmp_path / "scene.toml").controller.options.b == 30.0
