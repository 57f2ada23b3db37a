"""Every dynamic claim of the project, checked on runs nudged far below physical meaning.

A claim that a loop settles, grows, stays passive or stays bounded must hold
on the build the test runs on *and* under perturbations of 10⁻⁹ (STYLE.md §18):
otherwise it is a property of one realisation and the engine's last bits, not
of the system (the stiff wall below showed why).  Each ``Claim`` here is one
scene (and, for the passivity layer, the PD it is compared with), measured by
``measure`` into named numbers, each held to a threshold by ``checks``.  It
is run nominal and nudged (``NUDGES``): the wall's stiffness x (1 ± 1e-9) (the
slave's inertia where there is no wall) and the operator's command x (1 + 1e-9).

``tests/test_verdicts.py`` asserts every check on every nudge; CI runs it on
the newest and the oldest supported build.  ``python tests/verdicts.py``
prints the table the README quotes, each check's range over the nudges
(``--json FILE`` keeps the numbers, ``--merge A B`` prints the table of two
builds' files side by side).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import operator
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

#: A nudge: a label and what it does to a scene's overrides.
NUDGES = ("nominal", "stiffness+1e-9", "stiffness-1e-9", "operator+1e-9")
_OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
        "is": operator.is_}

#: Delayed PD that generates energy in contact: light damping B = 0.05, a stiff operator
#: (impedance K_h = 3 toward 0.6 rad, past the wall at 0.3) and a 300 N/m wall with little
#: damping; T = 0.1 s.  Without the wall the same loop is stable; with it the slave
#: bounces ever harder (|f_e| past 30 N*m) and the channel energy goes far below 0.
STIFF_WALL_PD = ["controller.kind=pd", "channel.T1=0.1", "channel.T2=0.1",
                 "controller.K_m=2", "controller.K_s=2", "controller.B_m=0.05",
                 "controller.B_s=0.05", "wall.stiffness=300", "wall.damping=0.1",
                 "human.kind=impedance", "human.K_h=3", "human.B_h=0", "human.value=0.6",
                 "human.t_stop=100"]
#: The push held to the end, a 0.25 s delay and a 1 N*s/m wall: where smc's contact grows.
HARD = ["channel.T1=0.25", "channel.T2=0.25", "wall.damping=1", "human.t_stop=-1"]


def walls(T: float, K: float, B: float, K_h: float, k_w: float, *more: str) -> list[str]:
    """tdpa over STIFF_WALL_PD's PD with another delay, gains, operator and wall."""
    return [*STIFF_WALL_PD, "controller.kind=tdpa", f"channel.T1={T}", f"channel.T2={T}",
            f"controller.K_m={K}", f"controller.K_s={K}", f"controller.B_m={B}",
            f"controller.B_s={B}", f"human.K_h={K_h}", f"wall.stiffness={k_w}", *more]


@dataclass(frozen=True)
class Claim:
    """One dynamic claim: where it is made, the scene, and what must hold of it.

    ``measure(traj, pd)`` returns named numbers (``pd``: the same scene under
    ``controller.kind=pd`` and ``pd_overrides``, run only when ``compare_pd``);
    ``checks`` are ``(name, op, threshold)`` with ``op`` one of ``<``, ``<=``, ``>``,
    ``>=``, ``is``.
    """

    name: str
    where: str
    scene: str
    overrides: tuple[str, ...]
    measure: Callable[[Any, Any], dict[str, Any]]
    checks: tuple[tuple[str, str, Any], ...]
    compare_pd: bool = False
    pd_overrides: tuple[str, ...] = ()


def nudged(scene: str, overrides: tuple[str, ...], nudge: str):
    """The claim's scene with ``nudge`` applied on top of its overrides."""
    import mj_teleop as mt

    base = mt.load_scene(scene, list(overrides))
    if nudge == "nominal":
        return base
    if nudge.startswith("stiffness"):
        factor = 1 + (1e-9 if "+" in nudge else -1e-9)
        if base.wall.enabled:
            return base.with_overrides([f"wall.stiffness={base.wall.stiffness * factor!r}"])
        return base.with_overrides([f"plant.m_s={base.plant.m_s * factor!r}"])
    key = "amplitude" if base.human.profile in ("sine", "multisine", "chirp") else "value"
    return base.with_overrides([f"human.{key}={getattr(base.human, key) * (1 + 1e-9)!r}"])


@functools.lru_cache(maxsize=8)
def _run(scene: str, overrides: tuple[str, ...], nudge: str):
    """The run (or, diverged, the part kept) of a nudged scene."""
    from mj_teleop import simulate
    from mj_teleop.errors import DivergenceError

    try:
        return simulate.run(nudged(scene, overrides, nudge))
    except DivergenceError as exc:
        return exc.trajectory


def evaluate(claim: Claim, nudge: str) -> dict[str, Any]:
    """The claim's numbers on one nudged run."""
    traj = _run(claim.scene, claim.overrides, nudge)
    pd = (_run(claim.scene, (*claim.overrides, "controller.kind=pd", *claim.pd_overrides),
               nudge) if claim.compare_pd else None)
    return claim.measure(traj, pd)


def holds(op: str, value: Any, threshold: Any) -> bool:
    if op == "is":
        return value is threshold
    return value is not None and bool(_OPS[op](value, threshold))


# -- measurements ------------------------------------------------------------------


def energy_margin(traj) -> float:
    """min channel energy / port work (metrics.py): >= -1e-9 is passive at every tick."""
    from mj_teleop import metrics

    return float(metrics.channel_energy(traj).min() / metrics.channel_energy_scale(traj)) + 0.0


def swing(traj, col: str, t0: float, t1: float) -> float:
    """Peak-to-peak of a column over [t0, t1)."""
    w = (traj.t >= t0) & (traj.t < t1)
    return float(np.ptp(traj[col][w])) if w.any() else 0.0


def largest_swing(traj, col: str, t0: float, t1: float, width: float = 1.0) -> float:
    """The largest peak-to-peak of ``col`` over windows of ``width`` s in [t0, t1)."""
    return max(swing(traj, col, a, a + width)
               for a in np.arange(t0, t1 - width + 1e-9, width))


def settle_metrics(traj) -> dict[str, Any]:
    from mj_teleop import metrics

    m = metrics.compute(traj)
    rate = m["contact_growth_rate"]
    return {"settles": m["contact_settles"],  # None: undetermined (or not in contact)
            # no oscillation left to fit (rate None) counts as decaying
            "growth_rate": -math.inf if rate is None and m["contact_settles"] else rate}


def _tdpa(traj, pd, *, end: float, bound: float | None = None, residual: str = "",
          residual_limit: float = 0.0, verdict: bool = False) -> dict[str, Any]:
    out = {"pd_energy_margin": energy_margin(pd), "energy_margin": energy_margin(traj)}
    if verdict:
        out["settles"] = settle_metrics(traj)["settles"]
    if bound is not None:
        out["max_abs_f_e_after_10s"] = float(np.abs(traj.f_e[traj.t > 10]).max())
    if residual:
        out["last_third_largest_1s_swing_f_e"] = largest_swing(traj, "f_e", 2 * end / 3, end)
    return out


def _pd_and_tdpa_36s(traj, pd) -> dict[str, Any]:
    from mj_teleop import metrics

    peak = max(swing(traj, "x_s", a, a + 1.0) for a in range(3, 33))
    return {"pd_energy_margin": energy_margin(pd),
            "pd_swing_growth_9_11_over_5_7": swing(pd, "x_s", 9, 11) / swing(pd, "x_s", 5, 7),
            "energy_margin": energy_margin(traj),
            "in_contact_after_3s": bool(traj.contact[traj.t > 3.0].all()),
            "added_damping_max": float(traj.s_m.max()),  # tdpa logs it in s_m
            **settle_metrics(traj),
            "end_swing_over_peak": swing(traj, "x_s", 33.0, 36.0) / peak,
            "f_e_peak_over_pd": metrics.compute(traj)["f_e_peak"]
            / metrics.compute(pd)["f_e_peak"]}


def _growth(traj, pd) -> dict[str, Any]:
    return settle_metrics(traj)


CLAIMS: tuple[Claim, ...] = (
    Claim("tdpa stiff wall, 36 s",
          "test_architectures: tdpa keeps the channel passive where delayed PD generates "
          "energy; README tdpa", "contact_wall",
          (*STIFF_WALL_PD, "controller.kind=tdpa", "sim.duration=36"),
          _pd_and_tdpa_36s,
          (("pd_energy_margin", "<", -0.1), ("pd_swing_growth_9_11_over_5_7", ">", 3.0),
           ("energy_margin", ">=", -1e-9), ("in_contact_after_3s", "is", True),
           # the envelope's bursts scatter 35-41 % of the rate's change: no verdict
           ("added_damping_max", ">", 0.0), ("settles", "is", None), ("growth_rate", "<", 0.0),
           ("end_swing_over_peak", "<", 0.25), ("f_e_peak_over_pd", "<", 0.05)),
          compare_pd=True, pd_overrides=("sim.duration=12",)),
    Claim("tdpa, 1000 N/m wall with little damping, 40 s",
          "test_architectures: passive and bounded, not settled (chaotic bursts); the "
          "contact verdict undetermined (metrics.py)",
          "contact_wall", (*walls(0.1, 3, 0.01, 3, 1000), "sim.duration=40"),
          functools.partial(_tdpa, end=40.0, bound=2.0, residual="f_e", verdict=True),
          (("pd_energy_margin", "<", -0.1), ("energy_margin", ">=", -1e-9),
           ("max_abs_f_e_after_10s", "<", 2.0),
           ("last_third_largest_1s_swing_f_e", ">", 0.05), ("settles", "is", None)),
          compare_pd=True),
    Claim("tdpa, 1000 N/m wall, 3 N*s/m, 40 s",
          "test_architectures: passive and settles (the wall's damper takes the bounce)",
          "contact_wall", (*walls(0.1, 3, 0.01, 3, 1000, "wall.damping=3"),
                           "sim.duration=40"),
          lambda traj, pd: {"pd_energy_margin": energy_margin(pd),
                            "energy_margin": energy_margin(traj), **settle_metrics(traj)},
          (("pd_energy_margin", "<", -0.1), ("energy_margin", ">=", -1e-9),
           ("settles", "is", True), ("growth_rate", "<", 0.0)),
          compare_pd=True),
    Claim("tdpa, 300 N/m wall, T = 0.5 s, 40 s",
          "test_architectures: passive and bounded (not settled within 40 s)",
          "contact_wall", (*walls(0.5, 2, 0.05, 3, 300), "sim.duration=40"),
          functools.partial(_tdpa, end=40.0, bound=1.2),
          (("pd_energy_margin", "<", -0.1), ("energy_margin", ">=", -1e-9),
           ("max_abs_f_e_after_10s", "<", 1.2)),
          compare_pd=True),
    Claim("tdpa, 300 N/m wall, soft operator, 40 s",
          "test_architectures: passive, the contact force's swing small by the end",
          "contact_wall", (*walls(0.1, 2, 0.05, 0.3, 300), "sim.duration=40"),
          functools.partial(_tdpa, end=40.0, bound=0.5, residual="f_e"),
          (("pd_energy_margin", "<", -0.1), ("energy_margin", ">=", -1e-9),
           ("max_abs_f_e_after_10s", "<", 0.5),
           ("last_third_largest_1s_swing_f_e", "<", 0.1)),
          compare_pd=True),
    Claim("smc, shipped contact_wall, push held 60 s",
          "README: every theta settles on the shipped scene; test_analysis (a)",
          "contact_wall", ("human.t_stop=-1", "sim.duration=60"), _growth,
          (("settles", "is", True), ("growth_rate", "<", 0.0))),
    *(Claim(f"smc, T = 0.25 s, 1 N*s/m, theta = {th}, 60 s",
            "README: smc's contact grows (table); test_analysis (b), test_metrics",
            "contact_wall", (*HARD, f"controller.theta_m={th}", f"controller.theta_s={th}",
                             "sim.duration=60"), _growth,
            (("settles", "is", False), ("growth_rate", ">", 0.0)))
      for th in (0.0, 0.3, 0.6)),
    Claim("pd, T = 0.25 s, 1 N*s/m, 50 s",
          "README: pd, which feels the true wall, settles; test_analysis pd settles",
          "contact_wall", (*HARD, "controller.kind=pd", "sim.duration=50"), _growth,
          (("settles", "is", True), ("growth_rate", "<", 0.0))),
    Claim("four_channel, T = 0.1 s, 1 N*s/m, 60 s",
          "test_analysis_generic: four_channel decays as its roots say",
          "contact_wall", ("controller.kind=four_channel", "wall.damping=1",
                           "human.t_stop=-1", "sim.duration=60"), _growth,
          (("settles", "is", True), ("growth_rate", "<", 0.0))),
    Claim("four_channel, T = 0.2 s, 1 N*s/m, 60 s",
          "test_analysis_generic: four_channel grows as its roots say",
          "contact_wall", ("controller.kind=four_channel", "channel.T1=0.2", "channel.T2=0.2",
                           "wall.damping=1", "human.t_stop=-1", "sim.duration=60"), _growth,
          (("settles", "is", False), ("growth_rate", ">", 0.0))),
    Claim("wave, filter 20 rad/s, local pd, 30 s",
          "test_analysis_generic: wave over a PD loop decays",
          "contact_wall", ("controller.kind=wave", "controller.filter_cutoff=20",
                           "controller.local=pd", "human.t_stop=-1", "sim.duration=30"),
          _growth, (("settles", "is", True), ("growth_rate", "<", 0.0))),
)


def table(results: dict[str, dict[str, dict[str, Any]]], builds: list[str]) -> str:
    """Markdown: a row per check; per build the range of its values over the nudges (the
    value itself where they agree); whether every value holds."""
    head = ["claim", "check", "threshold", *builds, "holds"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for claim in CLAIMS:
        for name, op, threshold in claim.checks:
            per_build = [[results[b][claim.name][n][name] for n in NUDGES] for b in builds]
            ok = all(holds(op, v, threshold) for vs in per_build for v in vs)
            lines.append("| " + " | ".join([
                claim.name, f"`{name}`", f"{op} {threshold}",
                *(_span(vs) for vs in per_build), "yes" if ok else "**no**"]) + " |")
    return "\n".join(lines) + "\n"


def _span(values: list[Any]) -> str:
    if all(isinstance(v, bool) or v is None for v in values) or len(set(values)) == 1:
        return ", ".join(dict.fromkeys(_fmt(v) for v in values))
    lo, hi = _fmt(min(values)), _fmt(max(values))
    return lo if lo == hi else f"{lo} … {hi}"


def _fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if v == -math.inf:
        return "none left"
    return f"{v:.3g}"


def _jsonable(v: Any) -> Any:
    return "-inf" if v == -math.inf else v


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Run every claim on every nudge; print the table.")
    p.add_argument("--json", help="also write the numbers to this file")
    p.add_argument("--merge", nargs="+", metavar="FILE",
                   help="print the table of these --json files (one per build) instead")
    args = p.parse_args(argv)
    if args.merge:
        loaded = [json.loads(open(f).read()) for f in args.merge]
        results = {d["build"]: {c: {n: {k: -math.inf if v == "-inf" else v
                                        for k, v in vals.items()}
                                    for n, vals in nudges.items()}
                                for c, nudges in d["claims"].items()} for d in loaded}
        print(table(results, list(results)), end="")
        return 0
    import mujoco

    build = f"mujoco {mujoco.__version__}, numpy {np.__version__}"
    res = {c.name: {n: evaluate(c, n) for n in NUDGES} for c in CLAIMS}
    print(f"build: {build}\n")
    print(table({build: res}, [build]), end="")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"build": build, "claims": {
                c: {n: {k: _jsonable(v) for k, v in vals.items()} for n, vals in nudges.items()}
                for c, nudges in res.items()}}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
