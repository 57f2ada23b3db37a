"""``identify`` per joint for arms with many joints (issue 19): each paired joint's hybrid
matrix (29) measured in MuJoCo, against its one-joint model and the n-joint loop's.

With the bias torques compensated, joint i is eqs. (1)-(2) with its nominal m_i, c_i
but for the off-diagonal inertia: ``identify_joints`` measures each joint as
``identify`` measures the single-link pair.  For each paired joint i, with the wall's
contact off (``WallParams.enabled``) and gravity and compensation as the scene says:

A_i. the multisine as the operator's torque on master joint i (``ArmPlant.finish``'s
     f_h, that joint's entry only), no environment torque;
B_i. the same multisine as an environment torque on slave joint i (positive opposing
     +q, as f_e of eq. (2): ``qfrc_applied`` of the slave's dof, which ``finish``
     leaves alone), no operator torque;

the other joints run in the loop, driven by nothing.  ``identify.line_spectra`` and
``identify.hybrid_from_responses`` turn joint i's velocities into h_i at the lines,
as for one joint.  The comparisons:

* ``h_model``: the one-joint two-port (``analysis.hybrid_matrix``) with joint i's
  M_ii at the start, damping, gains and nominal arm (``joint_twoport``): exact if the
  arm's inertia were diagonal;
* ``h_coupled``: the n-joint linear loop of ``analysis.jointed`` (the full M at the
  start, every joint's law and observer) driven at joint i (``coupled_responses``):
  what the loop does with the off-diagonal inertia, for ``pd`` and ``smc`` inside its
  boundary layer;
* ``h_sampled``: the same loop as the control tick runs it (``sampled_responses``,
  ``analysis.jointed.sampled_map``'s map with the torque's input): the coupling and the
  tick, what MuJoCo's loop is once linearised.

Also measured: how far the other joints move (``cross_coupling``), and reported, the
sampled free loop's rightmost root (``free_growth``): a free loop that grows (planar2_wall
as shipped does) has no frequency response, whatever the spectra say.

In task space (``arms.coupling = "task"``, issue 32) the entries are the task axes, in the
slave's coordinates as the laws see them (``_task_entries``): on axis a, A_a a force F̃_h
along a at the master's virtual tool (F_h = κ F̃_h, its joints' torques κ J_mᵀ e_a at the
start) against ẏ = α ṗ_m, B_a an environment force along a at the slave's tool (J_sᵀ e_a)
against ṗ_s; ``h_model`` the axis's two-port with the tool's arm at the start (the
diagonals of Λ and J⁺ᵀ C J⁺, the master's virtual arm's), ``h_sampled`` the task loop
linearised at rest at the start (``jointed_analysis``' sampled map, ``TaskMaps``), no
``h_coupled`` (the continuous loop is written joint by joint).

The experiment (``joint_experiment``) is ``run_jointed`` itself, the one loop (the
compiled tick where the kind compiles), with the scene's own controllers, channel and
momentum observers and the multisine as its ``hand_torque`` (in place of the operator)
or its ``env_torque``; fed a run's f_h it gives that run's velocities bit for bit
(``tests/test_identify_jointed.py``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.analysis import hybrid_matrix
from mj_teleop.analysis.jointed import (
    CONTINUOUS_KINDS,
    JOINTED_KINDS,
    JointedLoop,
    _matrix,
    sampled_input,
    sampled_map,
    unknowns,
)
from mj_teleop.controllers import get_spec
from mj_teleop.identify import (
    NO_MODEL,
    Identification,
    check_size,
    experiment_scene,
    experiments,
    hybrid_from_responses,
    line_spectra,
    multisine_lines,
)
from mj_teleop.jointed_analysis import (
    free_growth,
    free_loop,
    joint_twoport,
    refuse_growing_free_loop,
)
from mj_teleop.operator import profile_values
from mj_teleop.scene import Scene, blocks
from mj_teleop.simulate_jointed import arm_plant, run_jointed

__all__ = ["JointedIdentification", "coupled_responses", "free_growth", "free_loop",
           "identify_joints",
           "joint_experiment", "joint_twoport", "sampled_responses"]


@dataclass(frozen=True)
class JointedIdentification:
    """``identify`` of a scene of arms with many joints: one ``Identification`` a paired
    joint, or a task axis in task space (its ``h_model`` the one-joint, or one-axis,
    two-port's), the n-joint loop's h_i and what couples the entries (frozen).

    Attributes:
      joints: joint i's ``Identification`` (experiments A_i, B_i).
      names: the paired joints' names (the slave's), or the task axes ("x", ...).
      h_coupled: complex (n, N, 2, 2): the continuous n-joint loop's h_i
        (``coupled_responses``: the one-joint model plus the off-diagonal inertia).
      h_sampled: the same for the sampled n-joint loop (``sampled_responses``: the
        control tick as MuJoCo integrates it, linearised at the start).
      response_a, response_b: complex (n, N, 2, n): ``[i, k, side, j]`` the velocity of
        joint j of the master (side 0) or slave (side 1) per unit torque on joint i at
        line k, measured in A_i (the operator's torque) and B_i (the environment's).
      sampled_a, sampled_b: the same from the sampled n-joint loop.
      growth: the sampled free loop's rightmost root's real part (1/s; its drift at s = 0
        left out): > 0, the loop identified grows and h is not its frequency response.
      scene_name: for titles.

    The n-joint arrays are NaN for a kind ``analysis.jointed`` does not write.
    """

    joints: tuple[Identification, ...]
    names: tuple[str, ...]
    h_coupled: np.ndarray
    h_sampled: np.ndarray
    response_a: np.ndarray
    response_b: np.ndarray
    sampled_a: np.ndarray
    sampled_b: np.ndarray
    growth: float = math.nan
    scene_name: str = "scene"

    @property
    def w(self) -> np.ndarray:
        """The lines (rad/s), every joint's."""
        return self.joints[0].w

    @property
    def model(self) -> str:
        """The one-joint model compared with."""
        return self.joints[0].model

    def relative_errors(self, i: int, against: str = "model",
                        min_coherence: float = 0.99) -> tuple[np.ndarray, np.ndarray]:
        """(mask (N, 2, 2), |h_meas - h_ref| / |h_ref| (N, 2, 2)) of joint i, h_ref the
        one-joint model (``against="model"``), the continuous n-joint loop's
        (``"coupled"``) or the sampled one's (``"sampled"``); the mask is
        ``Identification.errors``': the lines coherent enough for that entry."""
        ident = self.joints[i]
        ref = {"model": ident.h_model, "coupled": self.h_coupled[i],
               "sampled": self.h_sampled[i]}[against]
        mask = np.stack([np.stack([ident.errors(r, c, min_coherence)[0] for c in (0, 1)],
                                  axis=-1) for r in (0, 1)], axis=-2)
        mask &= np.isfinite(ref)
        with np.errstate(invalid="ignore"):
            return mask, np.abs(ident.h_measured - ref) / np.abs(ref)

    def cross_coupling(self, i: int, which: str = "measured") -> dict[str, float]:
        """The largest velocity response of another joint relative to joint i's own, over
        the lines and the joints j ≠ i: ``max |V_j| / |V_i|`` for the master's and the
        slave's velocities in A_i and B_i (``which="sampled"``: the sampled loop's)."""
        out = {}
        for exp, resp in (("A", self.response_a if which == "measured" else self.sampled_a),
                          ("B", self.response_b if which == "measured" else self.sampled_b)):
            for side, name in ((0, "master"), (1, "slave")):
                r = np.abs(resp[i, :, side, :])
                other = np.delete(r, i, axis=1) / r[:, i:i + 1]
                out[f"{exp}_{name}"] = float(other.max()) if other.size else 0.0
        return out

    def summary(self, min_coherence: float = 0.99) -> dict:
        """``identify.json``: the growth, and each joint's ``Identification.summary`` with
        the max relative error of each h_ij against the three models (over the lines
        above ``min_coherence``; None if none) and the cross-coupling."""
        joints = []
        for i, (name, ident) in enumerate(zip(self.names, self.joints, strict=True)):
            entry = {"joint": i, "name": name, **ident.summary(min_coherence)}
            for against in ("model", "coupled", "sampled"):
                mask, rel = self.relative_errors(i, against, min_coherence)
                entry[f"max_rel_error_{against}"] = {
                    f"h{r + 1}{c + 1}": (float(rel[mask[:, r, c], r, c].max())
                                         if mask[:, r, c].any() else None)
                    for r, c in ((0, 0), (1, 0), (0, 1), (1, 1))}
            entry["cross_coupling"] = self.cross_coupling(i)
            if np.isfinite(self.sampled_a[i]).all():
                entry["cross_coupling_sampled"] = self.cross_coupling(i, "sampled")
            joints.append(entry)
        return {"model": self.model, "lines": len(self.w),
                "band": [float(self.w[0]), float(self.w[-1])],
                "free_loop_growth": self.growth if math.isfinite(self.growth) else None,
                "joints": joints}

    def arrays(self) -> dict[str, np.ndarray]:
        """``identify.npz``: the joints' arrays stacked on a leading joint axis."""
        stack = {key: np.stack([getattr(j, key) for j in self.joints])
                 for key in ("h_measured", "h_model", "coherence_a", "coherence_b")}
        return {"w": self.w, "joints": np.asarray(self.names), **stack,
                "h_coupled": self.h_coupled, "h_sampled": self.h_sampled,
                "response_a": self.response_a, "response_b": self.response_b,
                "sampled_a": self.sampled_a, "sampled_b": self.sampled_b}

    def save(self, folder: str | Path) -> list[Path]:
        """Write identify.npz, identify.json and identify_<joint>.png (``plot``, one a
        joint; ``files.file_part`` of its name: slave/shoulder -> slave_shoulder) into
        ``folder``, each atomically; return their paths."""
        from mj_teleop.analysis._io import output_folder
        from mj_teleop.files import (
            atomic_write_bytes,
            atomic_write_text,
            file_part,
            npz_bytes,
            png_bytes,
        )

        out = output_folder(folder)
        paths = [out / "identify.npz", out / "identify.json"]
        atomic_write_bytes(paths[0], npz_bytes(self.arrays()))
        atomic_write_text(paths[1], json.dumps(self.summary(), indent=2) + "\n")
        for i, name in enumerate(self.names):
            paths.append(out / f"identify_{file_part(name)}.png")
            atomic_write_bytes(paths[-1], png_bytes(self.plot(i), dpi=90))
        return paths

    def plot(self, i: int, fig: Any = None) -> Any:
        """Joint i's ``Identification.plot``, with the sampled n-joint loop's h_i
        (crosses) over it; returns the figure."""
        ident = self.joints[i]
        fig = ident.plot(fig)
        if not np.isfinite(self.h_sampled[i]).all():
            return fig
        axes = np.asarray(fig.axes[:12]).reshape(3, 4)
        for col, (r, c) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
            hs = self.h_sampled[i, :, r, c]
            axes[0, col].loglog(self.w, np.abs(hs), "x", ms=6, label="n-joint loop, sampled")
            # on the branch the measured phase was put on (``Identification.plot``)
            meas = axes[1, col].lines[-1].get_ydata()
            axes[1, col].semilogx(self.w, meas + np.degrees(np.angle(hs / ident.h_measured[
                :, r, c])), "x", ms=6)
        axes[0, 0].legend()
        return fig


def coupled_responses(loop: JointedLoop, w: np.ndarray, i: int) -> tuple[np.ndarray, ...]:
    """``(vm_a, vs_a, vm_b, vs_b)``, each complex (N, n): every joint's velocity per unit
    torque on joint i at ω = ``w``, in the n-joint loop (``analysis.jointed``'s rows):
    A, the operator's torque on master joint i (row (1): + F_h, and its observer's
    L F_h); B, an environment torque on slave joint i (row (2): - F_e, and L F_e).
    Each row there is times s, so is its right-hand side."""
    if loop.kind not in CONTINUOUS_KINDS:
        raise ValueError(f"the continuous n-joint loop is written for "
                         f"{', '.join(CONTINUOUS_KINDS)}, not {loop.kind!r}")
    n, s = loop.n, 1j * np.asarray(w, dtype=float)
    A = _matrix(loop)(s, np.exp(-s * loop.T1), np.exp(-s * loop.T2))
    index = unknowns(loop.kind)  # the blocks of the unknowns (``_matrix``)
    VM, VS = index["V_m"], index["V_s"]
    rhs = np.zeros((s.size, A.shape[1], 2), dtype=complex)
    rhs[:, VM * n + i, 0] = s
    rhs[:, VS * n + i, 1] = -s
    if "F_h_hat" in index:  # the observers' rows: (s + L) F̂ = L F
        FHH, FEH = index["F_h_hat"], index["F_e_hat"]
        rhs[:, FHH * n + i, 0] = loop.L_h * s
        rhs[:, FEH * n + i, 1] = loop.L_e * s
    X = np.linalg.solve(A, rhs)
    vm, vs = X[:, VM * n:(VM + 1) * n, :], X[:, VS * n:(VS + 1) * n, :]
    return vm[..., 0], vs[..., 0], vm[..., 1], vs[..., 1]


def sampled_responses(loop: JointedLoop, dt: float, w: np.ndarray) -> np.ndarray:
    """(N, n_m + n, n_m + n) complex: ``[k, out, in]`` the velocity ``out`` ([v_m; v_s], at
    a tick's start) per unit torque ``in`` ([master joints' f_h; slave joints' f_e], held
    over the tick, as ``joint_experiment`` applies it) at z = e^{jω dt}, ω = ``w``:
    C (zI - A)^{-1} B for the sampled loop's map A and its torques' input B
    (``analysis.jointed``'s ``sampled_map``, ``sampled_input``: its state q, v, f̂, z of
    both arms and the delays' registers).

    Raises:
      ValueError: a loop in contact (``J_n`` given), or delays under one tick."""
    if loop.J_n is not None:
        raise ValueError("sampled_responses is written for the free loop (J_n None)")
    A, size = sampled_map(loop, dt)
    b = sampled_input(loop, dt)
    nn = loop.n_m + loop.n
    eye = np.eye(size)
    return np.stack([np.linalg.solve(np.exp(1j * wk * dt) * eye - A, b)[nn:2 * nn]
                     for wk in np.asarray(w, dtype=float)])


def joint_experiment(scene: Scene, f_h: np.ndarray | None = None,
                     f_e: np.ndarray | None = None, progress: Any = None
                     ) -> tuple[np.ndarray, np.ndarray, float]:
    """Run the scene's loop with joint torques in place of the operator's force: ``f_h``
    (ticks, n_m) on the master's joints (its coordinates, as ``run_jointed``'s f_h
    column), ``f_e`` (ticks, n) on the slave's (positive opposing +q, eq. (2)), None:
    none.

    The tick is ``run_jointed``'s, the one loop (compiled where the kind compiles), with
    the scene's controllers, channel and momentum observers (its ``hand_torque`` in place
    of the operator, its ``env_torque``).
    Returns ``(v_m, v_s, s_max)``: the joints' velocities at each tick's start (ticks,
    n; the scene keeps every tick; in task space the tools' along the axes, the master's
    its virtual tool's α ṗ_m), and max |s| of the laws' sliding variables.
    ``progress``: called as ``progress(ticks_done, ticks_total)`` now and then.

    Raises:
      DivergenceError: a state, command or torque non-finite or past its bound, or a
        MuJoCo warning (``run_jointed``'s).
    """
    from mj_teleop.scene.blocks import arm_model

    zero = np.zeros((scene.sim.n_steps, arm_model(scene).n_m))
    traj = run_jointed(scene, progress, hand_torque=zero if f_h is None else f_h,
                       env_torque=f_e)
    s_max = max(float(np.abs(traj["s_m"]).max(initial=0.0)),
                float(np.abs(traj["s_s"]).max(initial=0.0)))
    if scene.arms.task:  # the tools along the axes, the master's the virtual one's
        return scene.arms.scale * np.asarray(traj["pd_m"]), np.asarray(traj["pd_s"]), s_max
    return np.asarray(traj["v_m"]), np.asarray(traj["v_s"]), s_max


def identify_joints(scene: Scene, model: str | None = None, w_min: float = 0.05,
                    w_max: float = 5.0, n_lines: int = 20, periods: int = 3,
                    amplitude: float = 0.005, progress: Any = None) -> JointedIdentification:
    """Experiments A_i and B_i on every paired joint i, or in task space (``arms.coupling =
    "task"``) on every task axis, h_i at the multisine's lines, and the models (module
    docstring); arguments as ``identify``'s (``model``: the one-joint, or one-axis,
    model, default the architecture's ``identify_model``; ``amplitude`` N·m a line, N on
    a task axis).

    Raises:
      SceneError: a band, lines or size ``identify`` refuses.
      DivergenceError: an experiment blew up (``joint_experiment``).
    """
    # Long: the lines, the models, then two experiments an entry, each a few lines.
    dt = scene.sim.tick
    period, k = multisine_lines(w_min, w_max, n_lines, dt, scene.sim.tick_key)
    check_size(scene, period, periods, len(k))
    freqs_hz = k / period
    n_per = int(round(period / dt))
    w = 2 * np.pi * freqs_hz
    # The operator's multisine (its phases from sim.seed), as identify's; the run's
    # [human] is not applied (the torque is), so it is a zero force.
    human = experiment_scene(scene, period, periods,
                             dict(profile="multisine", frequencies=tuple(freqs_hz),
                                  amplitude=amplitude, offset=0.0)).human
    sc = experiment_scene(scene, period, periods, dict(profile="constant", value=0.0))
    torque = profile_values(human, np.arange(sc.sim.n_steps) * dt, seed=scene.sim.seed)
    if model is None:
        model = get_spec(scene.controller.kind).identify_model or NO_MODEL
    ent = _task_entries(sc) if scene.arms.task else _joint_entries(sc)
    N, count = len(k), len(ent.names)
    resp_a, resp_b = np.empty((2, count, N, 2, count), dtype=complex)
    h_coupled, h_sampled, samp_a, samp_b, growth = _n_joint_models(
        ent.loop, count, dt, w, min(scene.T1_ticks, scene.T2_ticks) >= 1, ent.io)
    refuse_growing_free_loop(scene, sc.sim.duration, growth)  # before any experiment
    entries = []
    for i in range(count):
        coh, sliding = [], 0.0
        for e, (resp, key) in enumerate(((resp_a, "f_h"), (resp_b, "f_e"))):
            tau = np.outer(torque, ent.inputs[e][:, i])  # the entry's unit, as joint torques
            v_m, v_s, s_max = joint_experiment(sc, **{key: tau}, progress=experiments(
                progress, 2 * i + e, 2 * count))
            sliding = max(sliding, s_max)
            h1, c = line_spectra(torque, [*v_m.T, *v_s.T], n_per, dt, k)
            resp[i] = np.stack(h1, axis=-1).reshape(N, 2, count)
            coh.append(c[:, [i, count + i]])  # (F, V_m,i), (F, V_s,i)
        h = hybrid_from_responses(resp_a[i, :, 0, i], resp_a[i, :, 1, i],
                                  resp_b[i, :, 0, i], resp_b[i, :, 1, i])
        tp = joint_twoport(sc, ent.params[i], *ent.arms, i)
        h_model = (np.full((N, 2, 2), np.nan + 0j) if model == NO_MODEL
                   else hybrid_matrix(1j * w, tp, model))
        entries.append(Identification(
            w=w, h_measured=h, h_model=h_model, coherence_a=coh[0], coherence_b=coh[1],
            model=model,
            max_sliding=sliding / scene.controller.phi if scene.controller.kind == "smc"
            else math.nan,
            params=tp, scene_name=f"{scene.name}, {ent.what} {i} ({ent.names[i]})"))
    return JointedIdentification(
        joints=tuple(entries), names=ent.names, h_coupled=h_coupled,
        h_sampled=h_sampled, response_a=resp_a, response_b=resp_b, sampled_a=samp_a,
        sampled_b=samp_b, growth=float(growth), scene_name=scene.name)


@dataclass(frozen=True)
class _Entries:
    """What ``identify_joints`` identifies, entry by entry: a paired joint, or a task axis.

    names: each entry's name (the slave's joint, or the axis); what: "joint" or "axis".
    inputs: (master's, slave's): (n_m, count) and (n, count), the joint torques of a unit
      input at each entry (the operator's on the master, the environment's on the slave).
    io: None (joint by joint), or (out (2 count, n_m + n), in (n_m + n, 2 count)): the
      entries' velocities of the joints' and the joints' torques of the entries' unit
      inputs, for the sampled loop's responses.
    params: each entry's ``ControllerParams``; arms: ``joint_twoport``'s (M_m, M_s, c_m,
      c_s), the entries' own arms; loop: the free loop (None: a kind without one).
    """

    names: tuple[str, ...]
    what: str
    inputs: tuple[np.ndarray, np.ndarray]
    io: tuple[np.ndarray, np.ndarray] | None
    params: list
    arms: tuple[np.ndarray, ...]
    loop: JointedLoop | None


def _joint_entries(sc: Scene) -> _Entries:
    """Each paired joint: a unit torque on it, its arm the diagonal of M at the start."""
    plant = arm_plant(sc)
    start = plant.begin()
    M_m, M_s = start[5].copy(), start[6].copy()
    c_m, c_s = plant.damping_m, plant.damping_s
    params = blocks.joint_controller_params(sc, (np.diag(M_m).copy(), np.diag(M_s).copy()),
                                            (c_m, c_s))
    # the model's observers see the arm's own M: none for observers that believe another
    loop = (free_loop(sc, params, M_m, M_s, c_m, c_s)
            if sc.controller.kind in JOINTED_KINDS and sc.controller.nominal is None
            else None)
    eye = np.eye(plant.n)
    return _Entries(tuple(plant.arms.slave_joints), "joint", (eye, eye), None, params,
                    (M_m, M_s, c_m, c_s), loop)


def _task_entries(sc: Scene) -> _Entries:
    """Each task axis (``arms.coupling = "task"``), in the slave's coordinates as the laws
    see it: on the master a unit force F̃_h along the axis at the virtual tool (F_h = κ
    at the master's tool, its joint torques κ J_mᵀ e_a at the start) against ẏ = α ṗ_m;
    on the slave a unit environment force along it (J_sᵀ e_a, opposing +a as F_e of
    eq. (2)) against ṗ_s.  The axis's arm is the tool's at the start, the diagonals of Λ
    and J⁺ᵀ C J⁺ (the master's its virtual arm's, over α κ); the free loop the task
    loop linearised at rest at the start (``jointed_analysis``' sampled map)."""
    from types import SimpleNamespace

    from mj_teleop.controllers.task import axes_index
    from mj_teleop.jointed_analysis import _linearised_task
    from mj_teleop.simulate_jointed import task_nominal

    a = sc.arms
    plant = arm_plant(sc)
    x_m, v_m, x_s, v_s, wall_x, _, _, h_m, h_s = plant.begin()
    axes = list(axes_index(a.task_axes))
    J_m, J_s = plant.tool_state(+1.0)[1][axes], plant.tool_state(-1.0)[1][axes]
    m_arm, c_arm = task_nominal(sc, plant, given=False)
    params = blocks.joint_controller_params(sc, *task_nominal(sc, plant))
    d, nm, n = len(axes), plant.n_m, plant.n
    alpha, kappa = a.scale, a.force_scale
    loop = None
    if sc.controller.kind in JOINTED_KINDS:
        g = (h_m, h_s) if a.compensate else (np.zeros(nm), np.zeros(n))
        rest = SimpleNamespace(
            x_m=x_m, x_s=x_s, wall_x=wall_x, F_m=np.zeros(d), F_s=np.zeros(d),
            f_h_hat=np.zeros(nm), f_e_hat=np.zeros(n), u_m=np.zeros(nm), u_s=np.zeros(n),
            h_m=g[0], h_s=g[1], f_h=np.zeros(nm), f_tip_h=np.zeros(3), f_tip_e=np.zeros(3),
            contact=False)
        loop = _linearised_task(sc, rest)[0]
    out = np.zeros((2 * d, nm + n))
    out[:d, :nm], out[d:, nm:] = alpha * J_m, J_s
    into = np.zeros((nm + n, 2 * d))
    into[:nm, :d], into[nm:, d:] = kappa * J_m.T, J_s.T
    return _Entries(tuple(a.task_axes), "axis", (into[:nm, :d], into[nm:, d:]),
                    (out, into), params, (np.diag(m_arm[0]), np.diag(m_arm[1]), *c_arm),
                    loop)


def _n_joint_models(loop: JointedLoop | None, nj: int, dt: float, w: np.ndarray,
                    sampled: bool, io: tuple[np.ndarray, np.ndarray] | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """``(h_coupled, h_sampled, sampled_a, sampled_b, growth)`` of
    ``JointedIdentification`` for the free loop ``loop`` of ``nj`` entries (None: a kind
    without one, every array NaN); ``sampled``: the delays are whole ticks of at least
    one (``sampled_map``'s), else the sampled arrays are NaN too; ``io``: the entries'
    velocities and inputs of the joints' (``_Entries.io``; None: the joints themselves),
    and then no continuous loop (it is written joint by joint)."""
    N = len(w)
    h_coupled = np.full((nj, N, 2, 2), np.nan + 0j)
    h_sampled = h_coupled.copy()
    samp_a, samp_b = np.full((2, nj, N, 2, nj), np.nan + 0j)
    growth = math.nan
    if loop is None:
        return h_coupled, h_sampled, samp_a, samp_b, growth
    if sampled:
        R = sampled_responses(loop, dt, w)  # (N, [v_m; v_s], [f_h; f_e])
        if io is not None:
            R = io[0] @ R @ io[1]
        samp_a[:] = R[:, :, :nj].reshape(N, 2, nj, nj).transpose(3, 0, 1, 2)
        samp_b[:] = R[:, :, nj:].reshape(N, 2, nj, nj).transpose(3, 0, 1, 2)
        growth = free_growth(loop, dt)
    for i in range(nj):
        if loop.kind in CONTINUOUS_KINDS and io is None:
            vm_a, vs_a, vm_b, vs_b = coupled_responses(loop, w, i)
            h_coupled[i] = hybrid_from_responses(vm_a[:, i], vs_a[:, i], vm_b[:, i],
                                                 vs_b[:, i])
        h_sampled[i] = hybrid_from_responses(samp_a[i, :, 0, i], samp_a[i, :, 1, i],
                                             samp_b[i, :, 0, i], samp_b[i, :, 1, i])
    return h_coupled, h_sampled, samp_a, samp_b, growth
