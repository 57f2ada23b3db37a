"""Numbers that summarise a run, each one a user can recompute from ``trajectory.npz``::

    pos_err_rms_free          rms(x_m - x_s) over ticks without contact (rad)
    pos_err_rms_contact       rms(x_m - x_s) over ticks in contact (rad)
    f_h_est_err_rms           rms(f_h - f̂_h) over the run (N·m), eqs. (8), (13)
    f_e_est_err_rms           rms(f_e - f̂_e) over the run (N·m)
    force_reflection_err_rms  rms(f_h - f_e) over ticks in contact (N·m): the
                              desired models (21), (28) give f_e = f_h in steady contact
    contact_fraction          fraction of ticks in contact
    f_e_peak                  max |f_e| (N·m)
    x_s_max                   max x_s (rad)
    pos_err_final, f_h_final, f_e_final    the last tick's x_m - x_s, f_h, f_e
    contact_growth_rate       fitted growth rate σ (1/s) of the contact oscillation
                              over the last third of the run (below)
    contact_settles           true if that oscillation decays (σ < 0 beyond the fit's
                              uncertainty, or none is left above the floor), false if
                              it grows (σ > 0 beyond it), null if the fit cannot tell
                              (below: "The verdict") or the slave is not in contact
                              for most of the last third
    contact_growth_rate_err   the standard error of σ (1/s), below
    contact_verdict           "settles", "grows", "undetermined" (null out of contact)
    contact_verdict_why       why, in words: the rate ± its error, or what the fit
                              could not tell
    channel_energy_min        min over the run of the channel energy E_k (J), below;
                              E_0 = 0, so it is <= 0, and < 0 where the channel
                              (controllers + delayed link) gave out more than it took
    channel_energy_generated  -channel_energy_min (J): the most energy the channel
                              ever generated; 0 for a passive run
    channel_energy_final      E at the last tick (J)

What the channel did, per direction d: m2s (master→slave, T1), s2m (slave→master, T2)::

    received_fraction_<d>   packets not lost / packets sent during the run (a packet
                            stale or still in flight at the end counts as received)
    loss_burst_mean_<d>     mean length (packets) of the runs of consecutive lost
                            packets, in send order (``channel.loss_bursts``)
    loss_burst_max_<d>      the longest such run (0 and 0 when nothing is lost)
    stale_drops_<d>         packets that arrived within the run but were never the
                            newest the receiver held (overtaken: out of order)
    delay_mean_<d>, delay_p50_<d>, delay_p99_<d>, delay_max_<d>
                            the delay as experienced (s): of the column delay_<d>,
                            the age of the sample the receiver used, over the kept
                            ticks (every tick unless ``sim.log_every`` > 1); the
                            p-th percentile is the smallest value v with at least
                            p % of the ticks at or below v (numpy's ``inverted_cdf``)

The packet metrics come from ``Trajectory.packets`` (saved in trajectory.npz
beside the columns); they are ``None`` for a trajectory without them.

A metric over an empty set of ticks (no contact) is ``None`` (JSON null).

``contact_growth_rate``.  Take the window W of ticks with t >= t_end - T/3,
T the run's length (``settled_window``).  If the slave is in contact on fewer than half of them,
the rate is ``None``.  Otherwise let y = x_s on W less its least-squares
cubic in t (the slow creep of the held push, which can hide the oscillation's
turns), and t_0 < t_1 < ... the
ticks where y has a strict local extremum (the sign of the first difference
changes, zero differences skipped).  Each consecutive pair of extrema gives a
half swing a_j = |y(t_{j+1}) - y(t_j)| / 2 at time (t_j + t_{j+1}) / 2, and the
rate is the Theil-Sen slope of ln a_j against that time (the median, over all
pairs of swings, of the slope between the two), over the swings with
a_j >= ``GROWTH_FLOOR`` rad (at most ``GROWTH_MAX_SWINGS`` of them, evenly
strided).  The median, not least squares, because a second, faster mode adds
the odd pair of tiny wiggles whose swings are outliers on the log scale.
Fewer than ``GROWTH_MIN_SWINGS`` such swings (no oscillation left) give
``None`` and ``contact_settles = true``.

For y = c + A e^{σt} sin(ωt) (before the cubic is taken off) the extrema are
where tan(ωt) = -ω/σ, half a period π/ω apart, and
a_j = A e^{σ t_j} |sin(ωt_j)| (1 + e^{σπ/ω}) / 2 with |sin(ωt_j)| the same at
every extremum, so ln a_j is exactly linear in t_j with
slope σ: every pairwise slope is σ up to the sampling of the extrema, and the
offset c cancels in the swing.

The verdict.  σ is a fit, and on some loops (the passivity layer over a delayed
PD on a stiff, lightly damped wall: the envelope grows and collapses in bursts)
its sign is the side the last bit picked: runs nudged by 1e-9 give +0.18, +0.08,
-0.02 and +0.15 1/s.  So σ carries what the fit can tell, from the same swings::

    contact_growth_rate_err   s = |σ_1 - σ_2| / 2, σ_1, σ_2 the same fit over the
                              first and the second half of the swings (in time
                              order): the standard error of their mean
    scatter                   the median |r_j - median r| of the residuals
                              r_j = ln a_j - σ t_j of the fit

and the verdict is, in this order::

    undetermined  "the envelope is not exponential" where the scatter exceeds
                  ``ENVELOPE_MAX_SCATTER`` (0.1) of the change |σ| S the rate makes
                  over the swings' span S: the swings do not follow one exponential
                  (bursts, a sustained cycle at σ ≈ 0, modes beating);
    undetermined  "the sign is within ... the fit's uncertainty" where
                  |σ| <= ``VERDICT_ERRS`` s (2 s): the two halves disagree;
    settles       σ < 0 (or no oscillation left above the floor);  grows  σ > 0.

Calibration (single link, 4 runs each: nominal, wall stiffness x (1 ± 1e-9),
operator x (1 + 1e-9); ``tests/test_verdict_metric.py``): on the decaying and
growing loops whose nudged runs agree to many digits the ratio is at most 0.051
and |σ| / s at least 2.3 (the openarm arm's slowest joint, a transient in its first
half); on the bursts of the layer over PD it is 0.19 to 2.6 on every nudged run.

``channel_energy``.  The channel is the two-port between the two arms: both
controllers and the delayed link between them.  Its master port is the master
joint (velocity ẋ_m, the torque u_m the controller applies to it); its slave
port the slave joint (ẋ_s, u_s).  The energy that entered the channel at the
master port minus what left it at the slave port, up to tick k, is::

    E_k = -Σ_{j<k} [u_m,j (x_m,j+1 - x_m,j) + u_s,j (x_s,j+1 - x_s,j)]

the negated work the controller torques did on the arms (positive: the arms
did work on the channel).  The torque u is the whole control torque applied
over the step, every architecture alike: for position-forward architectures
(pd, smc, four_channel's velocity channels, wave's local PD) the port force is
thus the coupling torque the controller applies because of the remote signal
together with whatever local terms that controller adds (smc's -θ f̂ and
switching term, four_channel's local force feedback); those terms are inside
the two-port, so energy they generate counts as generated by the channel.
The loop sums it at every tick (the trajectory's ``channel_energy`` column,
kept at the logged ticks, so it is the same whatever ``log_every``), and it
is exact: MuJoCo's Euler step moves the joint by x_j+1 - x_j = dt ẋ_j+1
under the torque u_j, held over the step with its damping at the new
velocity, so each term is the work that torque did.  (With
``sim.control_dt`` > dt, u_j is the mean over the tick's physics steps: an
approximation of the work of a torque that varies between them.)
``channel_energy_from_rows`` recomputes it from the logged rows (equal with
``log_every = 1``; an approximation otherwise).  A passive channel keeps E_k >= 0;
``channel_energy_generated`` is the largest deficit.  Source: the passivity
observer of Hannaford & Ryu (2002), E_obs(k) = Σ f v Δt over both ports.

Arms with many joints (``arms.model`` other than ``single``; the per-joint columns
are (ticks, n), ``trajectory.JOINT_COLUMNS``).  Each port's work is summed over
its joints (E_k above with u·Δx the dot product over the joints).  The metrics
of the single-link pair that generalise keep their names, each taken over the
Euclidean norm across the joints, |e_k| = sqrt(Σ_i e_k,i²), so they reduce to
the single-link definitions for n = 1 and a comparison or a sweep reads them
alike::

    pos_err_rms_free, pos_err_rms_contact, f_h_est_err_rms, f_e_est_err_rms,
    force_reflection_err_rms      sqrt(mean_k |e_k|²) over the same ticks, e.g.
                                  e = x_m - x_s (rad), e = f_h - f_e (N·m)
    contact_fraction              as above
    f_e_peak                      max_k |f_e,k| (N·m)

Then joint by joint, i = 0 .. n-1 in the model's order (``arms.model``'s joints)::

    pos_err_rms_j<i>              rms(x_m,i - x_s,i) over the run (rad)
    pos_err_final_j<i>            the last tick's x_m,i - x_s,i (rad)
    f_h_est_err_rms_j<i>, f_e_est_err_rms_j<i>   rms(f_h,i - f̂_h,i), rms(f_e,i - f̂_e,i)
    f_e_peak_j<i>                 max |f_e,i| (N·m)
    x_s_max_j<i>                  max x_s,i (rad)
    f_h_final_j<i>, f_e_final_j<i>   the last tick's f_h,i, f_e,i (N·m)

and at the tips (N, world frame; ``f_tip_e`` is the slave's contact force on the
wall, ``f_tip_h`` the operator's force at the master's tip)::

    f_tip_e_peak, f_tip_e_final   max and last |f_tip_e| (N)
    f_tip_h_peak, f_tip_h_final   max and last |f_tip_h| (N)

The tips' distance is not a metric: the two arms stand on different bases.

Task space (``arms.coupling = "task"``, issue 32; ``trajectory.TASK_COLUMNS``): the
position errors are the tools', e = y_m - p_s (m, the master's tool in the slave's
coordinates minus the slave's), ``pos_err_final`` its norm at the last tick; the
force-estimate errors are the joints' (N·m, each side over its own joints) and the
tools' (``tool_f_h_est_err_rms``, ``tool_f_e_est_err_rms``: N, J⁺ᵀ τ̂ against the
operator's force and the wall's along the axes); ``force_reflection_err_rms`` is
rms |F_h - κ F_e| over the contact's ticks (N, κ the force scale);
``sigma_min_m``, ``sigma_min_s`` each tool Jacobian's least singular value over the
run (m/rad) and ``near_singular_fraction`` the share of ticks where either is below
``controllers.task.SINGULAR``; ``engaged_fraction`` the clutch's; ``v_s_max_last``
the largest slave joint speed over the last tenth (rad/s: the null space's drift).
The contact verdict and its rates are the slave's tool's, one an axis
(``contact_growth_rate_x``, ...): a redundant arm's joints also move in the null space of
its tool, a posture's slow return that is no oscillation of the contact.
``x_s_max``, ``pos_err_final``, ``f_h_final`` and ``f_e_final`` are per joint
only.  ``contact_growth_rate_j<i>`` is joint i's rate (as above, on x_s,i);
``contact_growth_rate`` is the largest of them (the least damped joint: a mode
of the coupled arms grows at one rate in every joint it moves), with its error
``contact_growth_rate_err`` (and each joint's, ``contact_growth_rate_err_j<i>``);
the arm grows if any joint's verdict is "grows", settles if every joint's is
"settles", and is undetermined otherwise; ``contact_verdict_why`` names the
joints that decided it.  The channel metrics and the energy are as above.

Pure numpy.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from mj_teleop import channel
from mj_teleop.channel import LOST, STALE, loss_bursts
from mj_teleop.controllers.task import SINGULAR
from mj_teleop.trajectory import Trajectory

__all__ = ["channel_energy", "channel_energy_from_rows", "channel_energy_scale",
           "channel_metrics", "compute", "DIRECTIONS", "GrowthFit", "oscillation_growth_fit",
           "oscillation_growth_rate", "TEXT_KEYS", "VERDICTS",
           "settled_window", "summary_table", "task_scene"]

def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def compute(traj: Trajectory) -> dict[str, float | bool | str | None]:
    """The metrics of a run (see the module docstring for definitions; a run of arms
    with many joints has the keys of "Arms with many joints" there)."""
    jointed = traj["x_m"].ndim == 2  # (ticks, n): arms with many joints
    task = "p_m" in traj.columns  # coupled in task space (issue 32)
    scene = task_scene(traj) if task else None  # its axes and force scale
    out: dict[str, float | bool | str | None] = {
        k: (v + 0.0 if v is not None else None)
        for k, v in (_compute_task(traj, scene) if task else _compute_joints(traj)
                     if jointed else _compute(traj)).items()}
    if task:  # the slave's tool along the axes (its joints also move in the null space)
        axes = (["xyz"[a] for a in scene[0]] if scene is not None
                else [f"a{i}" for i in range(traj["p_s"].shape[1])])
        out.update(_settling_joints(traj, "p_s", axes))
    else:
        out.update(_settling_joints(traj) if jointed else _settling(traj))
    out.update(_energy(traj))
    out.update(channel_metrics(traj))
    return out


def channel_energy(traj: Trajectory) -> np.ndarray:
    """E_k (J) at each logged tick: energy into the channel at both ports (module docstring).

    The trajectory's ``channel_energy`` column, summed by the loop at every tick.
    """
    return np.array(traj["channel_energy"], dtype=float)


def channel_energy_from_rows(traj: Trajectory) -> np.ndarray:
    """E_k (J) recomputed from the logged rows' u and x (module docstring): the
    column's value with ``log_every = 1``, an approximation with every N-th row."""
    x_m, x_s = traj["x_m"], traj["x_s"]
    if len(x_m) == 0:
        return np.zeros(0)
    if x_m.ndim == 2:  # arms with many joints: each port's work is the sum over its joints
        work = (np.sum(traj["u_m"][:-1] * np.diff(x_m, axis=0), axis=1)
                + np.sum(traj["u_s"][:-1] * np.diff(x_s, axis=0), axis=1))
    else:
        work = traj["u_m"][:-1] * np.diff(x_m) + traj["u_s"][:-1] * np.diff(x_s)
    return np.concatenate(([0.0], -np.cumsum(work)))


def channel_energy_scale(traj: Trajectory) -> float:
    """Σ |work| at both ports (J): the scale a margin near 0 is judged against (with many
    joints, each tick's work at a port is summed over its joints first)."""
    if len(traj) < 2:
        return 0.0
    if traj["x_m"].ndim == 2:
        return float(sum(np.sum(np.abs(np.sum(traj[u][:-1] * np.diff(traj[x], axis=0),
                                              axis=1)))
                         for u, x in (("u_m", "x_m"), ("u_s", "x_s"))))
    return float(np.sum(np.abs(traj["u_m"][:-1] * np.diff(traj["x_m"])))
                 + np.sum(np.abs(traj["u_s"][:-1] * np.diff(traj["x_s"]))))


def _energy(traj: Trajectory) -> dict[str, float | None]:
    e = channel_energy(traj)
    if e.size == 0:
        return {"channel_energy_min": None, "channel_energy_generated": None,
                "channel_energy_final": None}
    low = float(e.min())
    return {"channel_energy_min": low + 0.0, "channel_energy_generated": -low + 0.0,
            "channel_energy_final": float(e[-1]) + 0.0}


def _compute(traj: Trajectory) -> dict[str, float | None]:
    c = traj["contact"].astype(bool)
    err = traj["x_m"] - traj["x_s"]
    n = len(traj)
    return {
        "pos_err_rms_free": _rms(err[~c]),
        "pos_err_rms_contact": _rms(err[c]),
        "f_h_est_err_rms": _rms(traj["f_h"] - traj["f_h_hat"]),
        "f_e_est_err_rms": _rms(traj["f_e"] - traj["f_e_hat"]),
        "force_reflection_err_rms": _rms((traj["f_h"] - traj["f_e"])[c]),
        "contact_fraction": float(np.mean(c)) if n else 0.0,
        "f_e_peak": float(np.max(np.abs(traj["f_e"]))) if n else 0.0,
        "x_s_max": float(np.max(traj["x_s"])) if n else 0.0,
        "pos_err_final": float(err[-1]) if n else None,
        "f_h_final": float(traj["f_h"][-1]) if n else None,
        "f_e_final": float(traj["f_e"][-1]) if n else None,
    }


def _norm_rms(x: np.ndarray) -> float | None:
    """rms over the ticks of the Euclidean norm over the joints: sqrt(mean_k |x_k|²)."""
    return float(np.sqrt(np.mean(np.sum(np.square(x), axis=1)))) if len(x) else None


def _compute_joints(traj: Trajectory) -> dict[str, float | None]:
    """The metrics of a run of arms with many joints (module docstring, "Arms with many
    joints"): the single-link pair's, over the norm across joints, then joint by joint,
    then the forces at the tips."""
    c = traj["contact"].astype(bool)
    err = traj["x_m"] - traj["x_s"]
    f_h, f_e = traj["f_h"], traj["f_e"]
    e_h, e_e = f_h - traj["f_h_hat"], f_e - traj["f_e_hat"]
    n = len(traj)
    out: dict[str, float | None] = {
        "pos_err_rms_free": _norm_rms(err[~c]),
        "pos_err_rms_contact": _norm_rms(err[c]),
        "f_h_est_err_rms": _norm_rms(e_h),
        "f_e_est_err_rms": _norm_rms(e_e),
        "force_reflection_err_rms": _norm_rms((f_h - f_e)[c]),
        "contact_fraction": float(np.mean(c)) if n else 0.0,
        "f_e_peak": float(np.max(np.linalg.norm(f_e, axis=1))) if n else 0.0,
    }
    per_joint = (("pos_err_rms", lambda i: _rms(err[:, i])),
                 ("pos_err_final", lambda i: float(err[-1, i]) if n else None),
                 ("f_h_est_err_rms", lambda i: _rms(e_h[:, i])),
                 ("f_e_est_err_rms", lambda i: _rms(e_e[:, i])),
                 ("f_e_peak", lambda i: float(np.max(np.abs(f_e[:, i]))) if n else 0.0),
                 ("x_s_max", lambda i: float(np.max(traj["x_s"][:, i])) if n else 0.0),
                 ("f_h_final", lambda i: float(f_h[-1, i]) if n else None),
                 ("f_e_final", lambda i: float(f_e[-1, i]) if n else None))
    for key, value in per_joint:
        out.update({f"{key}_j{i}": value(i) for i in range(err.shape[1])})
    for col in ("f_tip_e", "f_tip_h"):
        size = np.linalg.norm(traj[col], axis=1) if col in traj.columns else np.zeros(0)
        out[f"{col}_peak"] = float(np.max(size)) if len(size) else None
        out[f"{col}_final"] = float(size[-1]) if len(size) else None
    return out


def task_scene(traj: Trajectory) -> tuple[list[int], float] | None:
    """A task-space run's axes (indices into x, y, z) and force scale, from the scene
    that made it (``scene_toml``; the metrics and ``compare``'s figure read them); None
    without one."""
    import tomllib

    if not traj.scene_toml:
        return None
    arms = tomllib.loads(traj.scene_toml).get("arms", {})
    return (["xyz".index(a) for a in arms.get("task_axes", "xyz")],
            float(arms.get("force_scale", 1.0)))


def _compute_task(traj: Trajectory, scene: tuple[list[int], float] | None
                  ) -> dict[str, float | None]:
    """The metrics of a run coupled in task space (module docstring, "Task space");
    ``scene``: its ``task_scene``."""
    c = traj["contact"].astype(bool)
    n = len(traj)
    err = traj["y_m"] - traj["p_s"]
    e_h, e_e = traj["f_h"] - traj["f_h_hat"], traj["f_e"] - traj["f_e_hat"]
    out: dict[str, float | None] = {
        "pos_err_rms_free": _norm_rms(err[~c]),
        "pos_err_rms_contact": _norm_rms(err[c]),
        "pos_err_final": float(np.linalg.norm(err[-1])) if n else None,
        "f_h_est_err_rms": _norm_rms(e_h),
        "f_e_est_err_rms": _norm_rms(e_e),
        "contact_fraction": float(np.mean(c)) if n else 0.0,
        "f_e_peak": float(np.max(np.linalg.norm(traj["f_e"], axis=1))) if n else 0.0,
        "sigma_min_m": float(np.min(traj["sigma_m"])) if n else None,
        "sigma_min_s": float(np.min(traj["sigma_s"])) if n else None,
        "near_singular_fraction": (float(np.mean(np.minimum(traj["sigma_m"], traj["sigma_s"])
                                                 < SINGULAR)) if n else 0.0),
        "engaged_fraction": float(np.mean(traj["engaged"])) if n else 0.0,
        # the last tenth of the run: how fast the slave's joints still move (rad/s)
        "v_s_max_last": (float(np.max(np.abs(traj["v_s"][-max(1, n // 10):])))
                         if n else None),
    }
    axes, kappa = scene if scene is not None else (None, 1.0)
    F_h = traj["f_tip_h"][:, axes] if axes else None
    F_e = traj["f_tip_e"][:, axes] if axes else None
    out["tool_f_h_est_err_rms"] = _norm_rms(F_h - traj["F_h_hat"]) if axes else None
    out["tool_f_e_est_err_rms"] = _norm_rms(F_e - traj["F_e_hat"]) if axes else None
    out["force_reflection_err_rms"] = _norm_rms((F_h - kappa * F_e)[c]) if axes else None
    for col in ("f_tip_e", "f_tip_h"):
        size = np.linalg.norm(traj[col], axis=1)
        out[f"{col}_peak"] = float(np.max(size)) if n else None
        out[f"{col}_final"] = float(size[-1]) if n else None
    return out


def _cell(v: float | bool | str | None) -> str:
    """One metric's value as ``summary_table`` prints it (None as a dash)."""
    if v is None:
        return "-"
    if isinstance(v, float) and (v == 0 or 1e-3 <= abs(v) < 1e4):
        return f"{v:.6f}"
    if isinstance(v, float) and math.isfinite(v):
        return f"{v:.4e}"
    return str(v)


def summary_table(metrics: dict[str, float | bool | str | None]) -> str:
    """A short aligned table for stdout: a metric a line; on arms with many joints the
    per-joint metrics (``<name>_j<i>``) after the rest, under a ``per joint`` line naming
    the joints, one line a name with a column a joint."""
    joint = re.compile(r"^(.+)_j(\d+)$")
    rows: dict[str, dict[int, str]] = {}
    scalars = []
    for k, v in metrics.items():
        match = joint.match(k)
        if match is None:
            scalars.append(k)
        else:
            rows.setdefault(match.group(1), {})[int(match.group(2))] = _cell(v)
    width = max([len(k) for k in scalars] + [len(n) for n in rows]
                + ([len("per joint")] if rows else []))
    lines = [f"  {k:<{width}}  {_cell(metrics[k])}" for k in scalars]
    if rows:
        joints = sorted({i for r in rows.values() for i in r})
        col = max(len(c) for r in rows.values() for c in r.values()) + 2
        lines.append(f"  {'per joint':<{width}}  "
                     + "".join(f"j{i}".ljust(col) for i in joints).rstrip())
        lines += [f"  {name:<{width}}  " + "".join(r.get(i, "").ljust(col)
                                                  for i in joints).rstrip()
                  for name, r in rows.items()]
    return "\n".join(lines)


#: Half swings below this (rad) are numerical floor, not oscillation.
GROWTH_FLOOR = 1e-10
#: Fewest half swings above the floor for a growth rate to be fitted.
GROWTH_MIN_SWINGS = 4
#: Most half swings the pairwise fit uses (O(n^2) pairs).
GROWTH_MAX_SWINGS = 1000
#: A rate within this many standard errors of 0 gives no verdict (module docstring).
VERDICT_ERRS = 2.0
#: The most scatter of ln(swing) about the fit, as a fraction of the change the rate
#: makes over the window, of an envelope that is exponential (module docstring).
ENVELOPE_MAX_SCATTER = 0.1
#: The metrics that hold text (a sweep's table keeps them as text).
TEXT_KEYS = ("contact_verdict", "contact_verdict_why")
#: What ``contact_verdict`` says (or null: out of contact).
VERDICTS = ("settles", "grows", "undetermined")


def oscillation_growth_rate(t: np.ndarray, y: np.ndarray) -> float | None:
    """The Theil-Sen slope (1/s) of ln(half swing) between consecutive extrema of y
    less its least-squares cubic.

    See the module docstring (``contact_growth_rate``); ``None`` if fewer than
    ``GROWTH_MIN_SWINGS`` half swings reach ``GROWTH_FLOOR``.
    """
    fit = oscillation_growth_fit(t, y)
    return None if fit is None else fit.rate


@dataclass(frozen=True)
class GrowthFit:
    """The fit of ``oscillation_growth_rate`` with what it can tell (module docstring,
    "The verdict").

    ``rate`` (1/s) the Theil-Sen slope over all the swings; ``err`` (1/s) its
    standard error from the window's two halves, |rate_1 - rate_2| / 2;
    ``scatter`` the median |residual| of ln(half swing) about the fit;
    ``span`` (s) the time from the first swing to the last; ``swings`` how many.
    """

    rate: float
    err: float
    scatter: float
    span: float
    swings: int

    @property
    def envelope_ratio(self) -> float:
        """``scatter`` over the change in ln(swing) the rate makes over ``span``."""
        change = abs(self.rate) * self.span
        return self.scatter / change if change > 0 else math.inf

    def verdict(self) -> tuple[str, str]:
        """``("settles" | "grows" | "undetermined", why)`` (module docstring)."""
        told = f"rate {self.rate:+.3g} ± {self.err:.2g} 1/s"
        if self.rate == 0:
            return "undetermined", f"{told}: the swings neither grow nor decay"
        if self.envelope_ratio > ENVELOPE_MAX_SCATTER:
            return "undetermined", (
                f"the envelope is not exponential: ln(swing) scatters {self.scatter:.2g} "
                f"about the fit, {self.envelope_ratio:.3g} of the change the {told} makes "
                f"over {self.span:.3g} s (at most {ENVELOPE_MAX_SCATTER:g} is exponential)")
        if abs(self.rate) <= VERDICT_ERRS * self.err:
            return "undetermined", (f"{told}: the sign is within {VERDICT_ERRS:g} times the "
                                    "fit's uncertainty (the halves' rates disagree)")
        return ("settles" if self.rate < 0 else "grows"), told


def _swings(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The times and ln of the half swings the rate is fitted to (module docstring)."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.size > 4:
        tn = (t - t.mean()) / max(float(np.ptp(t)), 1e-300)
        y = y - np.polyval(np.polyfit(tn, y, 3), tn)
    sign = np.sign(np.diff(y))
    moving = np.nonzero(sign)[0]
    turns = np.nonzero(sign[moving][1:] != sign[moving][:-1])[0]
    ext = moving[turns + 1]  # first tick after each turn = the extremum's index
    if ext.size < 2:
        return None
    swing = np.abs(np.diff(y[ext])) / 2.0
    when = (t[ext[1:]] + t[ext[:-1]]) / 2.0
    keep = swing >= GROWTH_FLOOR
    n = int(np.count_nonzero(keep))
    if n < GROWTH_MIN_SWINGS:
        return None
    stride = -(-n // GROWTH_MAX_SWINGS)
    return when[keep][::stride], np.log(swing[keep][::stride])


def _theil_sen(x: np.ndarray, ly: np.ndarray) -> float:
    i, j = np.triu_indices(x.size, 1)
    return float(np.median((ly[j] - ly[i]) / (x[j] - x[i])))


def oscillation_growth_fit(t: np.ndarray, y: np.ndarray) -> GrowthFit | None:
    """``oscillation_growth_rate`` (the same ``rate``, bit for bit) with its standard
    error and the scatter of the swings about it (``GrowthFit``); ``None`` where the
    rate is."""
    got = _swings(t, y)
    if got is None:
        return None
    x, ly = got
    rate = _theil_sen(x, ly)
    halves = [_theil_sen(a, b) for a, b in zip(np.array_split(x, 2), np.array_split(ly, 2),
                                                strict=True)]
    resid = ly - rate * x
    scatter = float(np.median(np.abs(resid - np.median(resid))))
    return GrowthFit(rate=rate, err=abs(halves[0] - halves[1]) / 2.0, scatter=scatter,
                     span=float(x[-1] - x[0]), swings=int(x.size))


def settled_window(t: np.ndarray) -> np.ndarray:
    """The settled window of a run: the boolean mask of its last third in time,
    t >= t_end - T/3 with T = t_end - t_0 the run's length.

    Where ``contact_growth_rate`` is fitted (module docstring), and where the paper
    report takes a run's settled contact (Fig. 9 and the held-push claims,
    ``mj_teleop.paper.measure.settled_mask``).  ``t``: the run's ``t`` column,
    increasing, at least one tick.
    """
    return t >= t[-1] - (t[-1] - t[0]) / 3.0


def _in_contact_window(traj: Trajectory) -> np.ndarray | None:
    """The settled window's mask where the slave is in contact on at least half of it,
    else ``None`` (no contact verdict)."""
    if len(traj) < 3:
        return None
    w = settled_window(traj["t"])
    return w if np.mean(traj["contact"][w].astype(bool)) >= 0.5 else None


#: The verdict of a run not in contact over the last third.
_NO_CONTACT = {"contact_growth_rate": None, "contact_settles": None,
               "contact_growth_rate_err": None, "contact_verdict": None,
               "contact_verdict_why": "the slave is not in contact for most of the last third"}


def _joint_verdict(fit: GrowthFit | None, unit: str = "rad") -> tuple[str, str]:
    if fit is None:
        return "settles", (f"no oscillation left: fewer than {GROWTH_MIN_SWINGS} half swings "
                           f"of at least {GROWTH_FLOOR:g} {unit}")
    return fit.verdict()


_SETTLES = dict(zip(VERDICTS, (True, False, None), strict=True))


def _settling(traj: Trajectory) -> dict[str, float | bool | str | None]:
    """``contact_growth_rate``, ``contact_settles`` and the verdict (module docstring)."""
    w = _in_contact_window(traj)
    if w is None:
        return dict(_NO_CONTACT)
    fit = oscillation_growth_fit(traj["t"][w], traj["x_s"][w])
    verdict, why = _joint_verdict(fit)
    return {"contact_growth_rate": None if fit is None else fit.rate,
            "contact_settles": _SETTLES[verdict],
            "contact_growth_rate_err": None if fit is None else fit.err,
            "contact_verdict": verdict, "contact_verdict_why": why}


def _settling_joints(traj: Trajectory, column: str = "x_s", names: list[str] | None = None
                     ) -> dict[str, float | bool | str | None]:
    """``contact_growth_rate`` and ``contact_settles`` of a run of arms with many joints:
    each joint's (``contact_growth_rate_j<i>``, ``contact_growth_rate_err_j<i>``), and over
    the arm the fastest-growing joint's rate; the arm settles when every joint does, grows
    when any joint does, and is undetermined otherwise (module docstring).  ``column``,
    ``names``: what is fitted and its entries' names (a task-space run's slave tool,
    ``p_s``, one an axis: ``x``, ``z``; default each slave joint's angle, ``j<i>``)."""
    joints = traj[column].shape[1]
    names = names or [f"j{i}" for i in range(joints)]
    w = _in_contact_window(traj)
    fits: list[GrowthFit | None] = [None] * joints
    if w is None:
        out: dict[str, float | bool | str | None] = dict(_NO_CONTACT)
    else:
        fits = [oscillation_growth_fit(traj["t"][w], traj[column][w, i])
                for i in range(joints)]
        verdicts = [_joint_verdict(f, "rad" if column == "x_s" else "m") for f in fits]
        fitted = [i for i, f in enumerate(fits) if f is not None]
        top = max(fitted, key=lambda i: fits[i].rate) if fitted else None
        decided = ([i for i, (v, _) in enumerate(verdicts) if v == "grows"]
                   or [i for i, (v, _) in enumerate(verdicts) if v == "undetermined"])
        each = "joint" if column == "x_s" else "axis"
        if decided:
            verdict = verdicts[decided[0]][0]
            why = "; ".join(f"{names[i]}: {verdicts[i][1]}" for i in decided)
        else:
            verdict = "settles"
            why = (f"every {each} settles ({names[top]}, the slowest: {verdicts[top][1]})"
                   if top is not None else f"every {each}: {verdicts[0][1]}")
        out = {"contact_growth_rate": fits[top].rate if top is not None else None,
               "contact_settles": _SETTLES[verdict],
               "contact_growth_rate_err": fits[top].err if top is not None else None,
               "contact_verdict": verdict, "contact_verdict_why": why}
    out.update({f"contact_growth_rate_{names[i]}": None if f is None else f.rate
                for i, f in enumerate(fits)})
    out.update({f"contact_growth_rate_err_{names[i]}": None if f is None else f.err
                for i, f in enumerate(fits)})
    return out


#: The channel's directions, as the trajectory names them (master→slave, slave→master).
DIRECTIONS = tuple(channel.DIRECTIONS.values())


def channel_metrics(traj: Trajectory) -> dict[str, float | None]:
    """The channel's metrics per direction (module docstring: received_fraction_<d>, ...)."""
    out: dict[str, float | None] = {}
    for d in DIRECTIONS:
        fate = traj.packets.get(f"packet_fate_{d}")
        if fate is None or len(fate) == 0:
            out.update({f"received_fraction_{d}": None, f"loss_burst_mean_{d}": None,
                        f"loss_burst_max_{d}": None, f"stale_drops_{d}": None})
        else:
            lost = np.asarray(fate) == LOST
            bursts = loss_bursts(lost)
            out[f"received_fraction_{d}"] = float(1.0 - np.mean(lost))
            out[f"loss_burst_mean_{d}"] = float(np.mean(bursts)) if len(bursts) else 0.0
            out[f"loss_burst_max_{d}"] = float(np.max(bursts)) if len(bursts) else 0.0
            out[f"stale_drops_{d}"] = float(np.count_nonzero(np.asarray(fate) == STALE))
        delay = np.asarray(traj[f"delay_{d}"], dtype=float)
        have = len(delay) > 0
        out[f"delay_mean_{d}"] = float(np.mean(delay)) if have else None
        for p in (50, 99):
            out[f"delay_p{p}_{d}"] = (float(np.percentile(delay, p, method="inverted_cdf"))
                                      if have else None)
        out[f"delay_max_{d}"] = float(np.max(delay)) if have else None
    return out
