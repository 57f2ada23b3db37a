"""Measure the hybrid matrix (29) from MuJoCo runs and compare it with the analysis.

The point of a physics testbed: does the simulated loop behave as section 4
says?  Two experiments on the scene with the slave free (wall disabled, so
Z_e = 0 but for what we apply ourselves):

A. a periodic multisine human torque F_h on the master, F_e = 0:
       F_h = h11 V_m,  -V_s = h21 V_m   →   h11 = F_h/V_m,  h21 = -V_s/V_m
B. the same multisine as an environment torque F_e on the slave, F_h = 0:
       0 = h11 V_m + h12 F_e,  -V_s = h21 V_m + h22 F_e
       →   h12 = -h11 V_m/F_e,  h22 = -(V_s + h21 V_m)/F_e

The multisine's lines are harmonics of one period T_p (a whole number of
ticks), so after one settling period each later period is one segment of
scipy's Welch estimators (boxcar window, no overlap): no leakage, and the
coherence over the segments shows how periodic and linear the response is.
Transfer functions are H1 estimates, S_xy/S_xx, with the applied torque as
x.  Amplitudes are kept small so the switching term stays in its boundary
layer (the loop stays linear); the report says whether it did.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import signal

from mj_teleop import simulate
from mj_teleop.analysis import TwoPortParams, hybrid_matrix
from mj_teleop.analysis.twoport import nyquist_rate
from mj_teleop.budget import memory_budget
from mj_teleop.controllers import get_spec
from mj_teleop.errors import SceneError
from mj_teleop.operator import profile_values
from mj_teleop.scene import Scene, trajectory_bytes
from mj_teleop.scene.blocks import twoport_params

if TYPE_CHECKING:
    from mj_teleop.identify_jointed import JointedIdentification

__all__ = ["check_size", "hybrid_from_responses", "Identification", "identify", "line_spectra",
           "multisine_lines"]

#: ``Identification.model`` of an architecture that has no linear model.
NO_MODEL = "none"


@dataclass(frozen=True)
class Identification:
    """Measured and analytic hybrid parameters at the multisine's lines (frozen).

    Attributes:
      w: line frequencies (rad/s).
      h_measured, h_model: complex (N, 2, 2), ``[k, i, j] = h_{i+1, j+1}(j w_k)``.
      coherence_a: (N, 2) coherence of (F_h, V_m) and (F_h, V_s) in experiment A.
      coherence_b: (N, 2) coherence of (F_e, V_m) and (F_e, V_s) in experiment B.
      model: the analytic model compared with (``analysis.LINEAR_MODELS``).
      max_sliding: max |s|/φ over both runs (< 1: the switching stayed linear);
        NaN for a kind other than ``smc``, whose ``s`` columns are not eq. (25)'s
        sliding variable (tdpa logs its added damping there, wave's PD x_d).
      params: the two-port the model was evaluated with (for ``plot``'s curves).
      scene_name: the scene's name, for titles.
    """

    w: np.ndarray
    h_measured: np.ndarray
    h_model: np.ndarray
    coherence_a: np.ndarray
    coherence_b: np.ndarray
    model: str
    max_sliding: float
    params: TwoPortParams | None = None
    scene_name: str = "scene"

    def errors(self, i: int, j: int, min_coherence: float = 0.99) -> tuple[np.ndarray, ...]:
        """(mask, dB error, degree error) of h_ij at the lines whose coherence is high enough.

        h11 and h21 come from experiment A alone; h12 and h22 use A and B.
        """
        mask = np.all(self.coherence_a >= min_coherence, axis=1)
        if j == 1:
            mask &= np.all(self.coherence_b >= min_coherence, axis=1)
        if self.model == NO_MODEL:  # nothing to compare with
            mask = np.zeros_like(mask)
        ratio = self.h_measured[:, i, j] / self.h_model[:, i, j]
        return mask, 20 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))

    def summary(self, min_coherence: float = 0.99) -> dict:
        """``identify.json``: the model, band and max |s|/φ (None if NaN), and for each h_ij
        the lines above ``min_coherence`` with the max |error| there (dB, deg; None if none)."""
        out: dict = {"model": self.model, "lines": len(self.w),
                     "band": [float(self.w[0]), float(self.w[-1])],
                     "min_coherence": min_coherence,
                     "max_sliding_over_phi": (self.max_sliding
                                              if math.isfinite(self.max_sliding) else None)}
        for i, j in ((0, 0), (1, 0), (0, 1), (1, 1)):
            mask, db, deg = self.errors(i, j, min_coherence)
            key = f"h{i + 1}{j + 1}"
            out[key] = {
                "lines_used": int(mask.sum()),
                "max_abs_db_error": float(np.abs(db[mask]).max()) if mask.any() else None,
                "max_abs_deg_error": float(np.abs(deg[mask]).max()) if mask.any() else None,
            }
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        """``identify.npz``."""
        return {"w": self.w, "h_measured": self.h_measured, "h_model": self.h_model,
                "coherence_a": self.coherence_a, "coherence_b": self.coherence_b}

    def save(self, folder: str | Path) -> list[Path]:
        """Write identify.npz, identify.json (``summary``) and identify.png (``plot``)
        into ``folder``, each atomically; return their paths."""
        from mj_teleop.analysis._io import output_folder
        from mj_teleop.files import atomic_write_bytes, atomic_write_text, npz_bytes, png_bytes

        out = output_folder(folder)
        paths = [out / "identify.npz", out / "identify.json", out / "identify.png"]
        atomic_write_bytes(paths[0], npz_bytes(self.arrays()))
        atomic_write_text(paths[1], json.dumps(self.summary(), indent=2) + "\n")
        atomic_write_bytes(paths[2], png_bytes(self.plot(), dpi=90))
        return paths

    def plot(self, fig: Any = None) -> Any:
        """|h|, ∠h and coherence of the four hybrid parameters, measured (dots) against
        the model (curves, when ``params`` is known), on a ``matplotlib.figure.Figure``
        (default: a new one, made without pyplot); returns the figure."""
        from mj_teleop.analysis._io import new_figure

        fig = new_figure((15, 9)) if fig is None else fig
        axes = fig.subplots(3, 4, sharex=True)
        wf = np.geomspace(self.w[0], self.w[-1], 400)
        hf = (None if self.params is None or self.model == NO_MODEL
              else hybrid_matrix(1j * wf, self.params, self.model))
        for col, (i, j) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
            ph_model = np.degrees(np.angle(self.h_model[:, i, j]))
            if hf is not None:
                axes[0, col].loglog(wf, np.abs(hf[:, i, j]), "-",
                                    label=f"analysis ({self.model})")
                ph_curve = np.degrees(np.unwrap(np.angle(hf[:, i, j])))
                axes[1, col].semilogx(wf, ph_curve, "-")
                # Put the measured phase on the analytic curve's branch.
                ph_ref = np.interp(self.w, wf, ph_curve)
            elif self.model == NO_MODEL:  # measured only: its own unwrapped phase
                ph_model = ph_ref = np.degrees(np.unwrap(np.angle(self.h_measured[:, i, j])))
            else:
                axes[0, col].loglog(self.w, np.abs(self.h_model[:, i, j]), "-",
                                    label=f"analysis ({self.model})")
                ph_ref = ph_model
            axes[0, col].loglog(self.w, np.abs(self.h_measured[:, i, j]), "o", ms=4,
                                label="MuJoCo")
            axes[0, col].set_title(f"h{i + 1}{j + 1}")
            ph_meas = np.degrees(np.angle(self.h_measured[:, i, j]))
            ph_meas = ph_ref + (ph_meas - ph_model + 180) % 360 - 180
            axes[1, col].semilogx(self.w, ph_meas, "o", ms=4)
            coh = self.coherence_a if j == 0 else self.coherence_b
            axes[2, col].semilogx(self.w, coh.min(axis=1), "o-", ms=3)
            axes[2, col].set_ylim(min(0.9, coh.min() - 0.01), 1.001)
            axes[2, col].axhline(0.99, color="gray", lw=0.8, ls="--")
            axes[2, col].set_xlabel("ω (rad/s)")
        axes[0, 0].legend()
        axes[0, 0].set_ylabel("|h|")
        axes[1, 0].set_ylabel("∠h (deg)")
        axes[2, 0].set_ylabel("coherence")
        fig.suptitle(f"{self.scene_name}: hybrid parameters measured in MuJoCo vs analysis")
        fig.tight_layout()
        return fig

    def to_frd(self, which: str = "measured") -> Any:
        """The measured (or, ``which="model"``, the analytic) hybrid matrix at the
        lines as python-control ``FrequencyResponseData`` (2x2).

        Inputs (V_m, F_e), outputs (F_h, -V_s), as eq. (29) defines them:
        ``frd.frdata[i, j, k] = h[k, i, j]`` (``fresp`` before python-control
        0.10.2) at ``frd.omega = w`` (rad/s); V are
        joint velocities (rad/s), F torques (N·m), F_e the environment's
        reaction on the slave (positive opposing +x), and the second output
        is the *negated* slave velocity.

        Raises:
          DependencyNotInstalled: python-control is missing
            (``pip install 'mj-teleop[export]'``).
          ValueError: ``which`` is neither "measured" nor "model".
        """
        from mj_teleop.analysis.export import hybrid_frd

        if which not in ("measured", "model"):
            raise ValueError(f"which = {which!r}: 'measured' or 'model'")
        h = self.h_measured if which == "measured" else self.h_model
        return hybrid_frd(h, self.w, name=f"identified_{which}")


def multisine_lines(w_min: float, w_max: float, n_lines: int,
                    dt: float, dt_name: str = "sim.dt") -> tuple[float, np.ndarray]:
    """The period T_p (s, whole ticks) with fundamental ≈ w_min, and log-spread harmonic numbers.

    Raises:
      SceneError: naming the parameter (``w_min``, ``w_max``, ``n_lines``), its
        value and the accepted range: 0 < w_min < w_max, finite, and the top
        line below the Nyquist rate π/dt that the runs' sampling resolves
        (``dt`` the control tick, ``dt_name`` the key it comes from, for the message).
    """
    top = nyquist_rate(dt)
    accepted = (f"accepted: 0 < w_min < w_max < {top:g} rad/s (the Nyquist rate "
                f"pi/{dt_name}, {dt_name} = {dt:g} s)")
    if not (isinstance(w_min, (int, float)) and math.isfinite(w_min) and w_min > 0):
        raise SceneError(f"w_min = {w_min!r}: must be finite and > 0 rad/s; {accepted}")
    if not (isinstance(w_max, (int, float)) and math.isfinite(w_max) and w_max > w_min):
        raise SceneError(f"w_max = {w_max!r}: must be finite and > w_min = {w_min!r}; "
                         f"{accepted}")
    if isinstance(n_lines, bool) or not (isinstance(n_lines, int) and n_lines >= 2):
        raise SceneError(f"n_lines = {n_lines!r}: need a whole number >= 2")
    if not w_max < top:
        raise SceneError(f"w_max = {w_max!r}: above what {dt_name} resolves; {accepted}")
    period = round(2 * math.pi / w_min / dt) * dt
    w0 = 2 * math.pi / period
    if n_lines > round(period / dt) // 2:
        raise SceneError(f"n_lines = {n_lines}: more than the {round(period / dt) // 2} "
                         f"harmonics of the period 2 pi/w_min below the Nyquist rate")
    k = np.unique(np.round(np.geomspace(1, w_max / w0, n_lines)).astype(int))
    if not 2 * k[-1] < round(period / dt):  # w_max just below Nyquist can round up to it
        raise SceneError(f"w_max = {w_max!r}: the top multisine line, {k[-1] * w0:g} rad/s, "
                         f"is not below the Nyquist rate; {accepted}")
    return period, k


def check_size(scene: Scene, period: float, periods: int, lines: int) -> None:
    """Refuse experiments whose runs would not fit in ``budget.memory_budget()``.

    A run keeps its trajectory (``scene.trajectory_bytes``) and the multisine is
    synthesised as a ticks x lines array (and its sine), 16 bytes a tick and line.

    Raises:
      SceneError: naming ``w_min`` (the period is 2π/w_min), ``periods`` and
        ``n_lines``, with the estimate.
    """
    sim = dataclasses.replace(scene.sim, duration=experiment_duration(period, periods))
    need = trajectory_bytes(sim) + sim.n_steps * lines * 16
    budget = memory_budget()
    if need > budget:
        raise SceneError(
            f"w_min = {2 * math.pi / period:g} rad/s, periods = {periods}: each run lasts "
            f"{sim.duration:g} s ({periods} + 1 cycles of the fundamental) with {lines} "
            f"multisine lines and would take about {need / 2**30:.3g} GiB, more than the "
            f"{budget / 2**30:.3g} GiB budget (half this machine's memory); raise w_min or "
            "lower periods or n_lines")


def line_spectra(x: np.ndarray, ys, n_per: int, dt: float, k: np.ndarray
                 ) -> tuple[list[np.ndarray], np.ndarray]:
    """H1 estimates S_xy/S_xx of each ``y`` over the applied torque ``x`` at the lines ``k``
    (harmonic numbers of the period, ``n_per`` ticks of ``dt``), and their coherence
    (N, len(ys)): the first period dropped (settling), each later one a segment of
    scipy's Welch estimators (boxcar window, no overlap: the lines are exact bins)."""
    x = x[n_per:]
    kw = dict(fs=1 / dt, window="boxcar", nperseg=n_per, noverlap=0, detrend=False)
    _, pxx = signal.welch(x, **kw)
    out, coh = [], []
    for y in ys:
        _, pxy = signal.csd(x, y[n_per:], **kw)
        with np.errstate(invalid="ignore", divide="ignore"):  # unexcited bins are 0/0
            _, c = signal.coherence(x, y[n_per:], **kw)
        out.append(pxy[k] / pxx[k])  # H1 estimate of y/x at the lines
        coh.append(c[k])
    return out, np.column_stack(coh)


def hybrid_from_responses(vm_a: np.ndarray, vs_a: np.ndarray, vm_b: np.ndarray,
                          vs_b: np.ndarray) -> np.ndarray:
    """h (N, 2, 2) of eq. (29) from the two experiments' velocity responses: V_m, V_s per
    unit F_h in A (F_e = 0) and per unit F_e in B (F_h = 0), the module docstring's
    algebra."""
    h = np.empty((len(vm_a), 2, 2), dtype=complex)
    h[:, 0, 0] = 1 / vm_a
    h[:, 1, 0] = -vs_a / vm_a
    h[:, 0, 1] = -h[:, 0, 0] * vm_b
    h[:, 1, 1] = -(vs_b + h[:, 1, 0] * vm_b)
    return h


def experiment_scene(scene: Scene, period: float, periods: int, human: dict) -> Scene:
    """The scene with the wall off, the run long enough, every tick kept (the spectra are
    at the tick's rate) and the given human section."""
    return scene.replace(
        wall=dataclasses.replace(scene.wall, enabled=False),
        sim=dataclasses.replace(scene.sim, duration=experiment_duration(period, periods),
                                log_every=1),
        human=dataclasses.replace(scene.human, kind="force", **human),
    )


def experiments(progress: Any, i: int, count: int) -> Any:
    """Experiment ``i`` of ``count`` (each as long) as a part of one progress bar: its
    ``progress(done, total)`` calls as the whole's, or None without a bar."""
    if progress is None:
        return None

    def part(done: int, total: int) -> None:
        progress(i * total + done, count * total)

    return part


#: The multisine's default lowest line (rad/s): the paper's band from 0.05 rad/s on the
#: single-link pair; from 0.5 rad/s on arms with many joints, which run two experiments a
#: joint (a tenth as long: OpenArm's 14 took 6 min 41 s from 0.05 rad/s, and take 28 s
#: from 0.5 rad/s in the compiled tick).
W_MIN = {"single": 0.05, "jointed": 0.5}


def default_w_min(scene: Scene) -> float:
    """``W_MIN`` for the scene's arms."""
    return W_MIN["jointed" if scene.arms.jointed else "single"]


def experiment_duration(period: float, periods: int) -> float:
    """An experiment's length (s): one settling period and ``periods`` analysed ones of
    the multisine's ``period`` (``multisine_lines``')."""
    return round((periods + 1) * period, 9)


def experiment_plan(scene: Scene, period: float, periods: int) -> tuple[int, float]:
    """How many experiments ``identify`` runs on ``scene`` and how long each is (s of
    simulated time, ``experiment_duration``): two, or two a paired joint on arms with
    many joints (a task axis in task space)."""
    joints = 1
    if scene.arms.task:
        joints = len(scene.arms.task_axes)
    elif scene.arms.jointed:
        from mj_teleop.scene.blocks import arm_model

        joints = arm_model(scene).n
    return 2 * joints, experiment_duration(period, periods)


def identify(scene: Scene, model: str | None = None, w_min: float | None = None,
             w_max: float = 5.0,
             n_lines: int = 20, periods: int = 3, amplitude: float = 0.005,
             progress: Any = None) -> Identification | JointedIdentification:
    """Run experiments A and B and estimate h(jω) at the multisine's lines.

    Args:
      scene: the scene (its wall is disabled for the experiments).
      model: analytic model to compare with; default the architecture's
        exact linear model (``ControllerSpec.identify_model``: ``smc_boundary``
        for ``smc``, the loop the simulator runs inside the boundary layer;
        ``pd`` for ``pd``).  An architecture with none is measured only
        (``model`` is then ``"none"`` and the errors are empty).
      w_min, w_max: band (rad/s); ``w_min`` None: ``default_w_min(scene)`` (0.05, or
        0.5 on arms with many joints). n_lines: about how many lines.
      periods: analysed periods (segments) after one settling period.
      amplitude: torque per line (N·m).
      progress: called as ``progress(ticks_done, ticks_total)`` over every experiment
        together (two, or two a joint), now and then.

    Returns:
      An ``Identification``; for a scene of arms with many joints (``arms.model`` other
      than ``single``) a ``JointedIdentification``, one ``Identification`` a paired
      joint (``identify_jointed.identify_joints``, with the same arguments).
    """
    if w_min is None:
        w_min = default_w_min(scene)
    if scene.arms.jointed:
        from mj_teleop.identify_jointed import identify_joints

        return identify_joints(scene, model, w_min, w_max, n_lines, periods, amplitude,
                               progress)
    from mj_teleop.jointed_analysis import refuse_growing_free_loop

    dt = scene.sim.tick
    period, k = multisine_lines(w_min, w_max, n_lines, dt, scene.sim.tick_key)
    check_size(scene, period, periods, len(k))
    freqs_hz = k / period
    n_per = int(round(period / dt))

    # Experiment A: the multisine is the human torque.
    sc_a = experiment_scene(scene, period, periods,
                            dict(profile="multisine", frequencies=tuple(freqs_hz),
                                 amplitude=amplitude, offset=0.0))
    refuse_growing_free_loop(scene, sc_a.sim.duration)  # before any run
    tr_a = simulate.run(sc_a, progress=experiments(progress, 0, 2))
    # Experiment B: the same multisine (the operator's, same phases) on the slave,
    # no human torque.
    sc_b = experiment_scene(scene, period, periods, dict(profile="constant", value=0.0))
    t = np.arange(sc_b.sim.n_steps) * dt
    env = profile_values(sc_a.human, t, seed=scene.sim.seed)
    tr_b = simulate.run(sc_b, env_torque=env, progress=experiments(progress, 1, 2))

    (vm_a, vs_a), coh_a = line_spectra(tr_a.f_h, (tr_a.v_m, tr_a.v_s), n_per, dt, k)
    (vm_b, vs_b), coh_b = line_spectra(tr_b.f_e, (tr_b.v_m, tr_b.v_s), n_per, dt, k)
    h = hybrid_from_responses(vm_a, vs_a, vm_b, vs_b)

    w = 2 * np.pi * freqs_hz
    if model is None:
        model = get_spec(scene.controller.kind).identify_model or NO_MODEL
    params = twoport_params(scene)
    h_model = (np.full((len(w), 2, 2), np.nan + 0j) if model == NO_MODEL
               else hybrid_matrix(1j * w, params, model))
    sliding = math.nan
    if scene.controller.kind == "smc":
        sliding = max(np.abs(tr[col]).max() for tr in (tr_a, tr_b) for col in ("s_m", "s_s"))
        sliding /= scene.controller.phi
    return Identification(w=w, h_measured=h, h_model=h_model, coherence_a=coh_a,
                          coherence_b=coh_b, model=model, max_sliding=float(sliding),
                          params=params, scene_name=scene.name)
