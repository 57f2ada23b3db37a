"""The report's plan: the two gain sets, the θ grid, the frequency bands, the task list.

Data, and the scenes a gain set gives; ``runs.py`` runs the experiments on them.
"""

from __future__ import annotations

from dataclasses import dataclass

from mj_teleop.scene import Scene, load_scene

__all__ = [
    "ANALYSIS_POINTS",
    "IDENTIFY",
    "IDENTIFY_QUICK",
    "PAPER_BAND",
    "SETS",
    "THETAS",
    "THETAS_QUICK",
    "WIDE_BAND",
    "GainSet",
    "identify_band",
    "plan",
    "theta_grid",
]

#: The paper's band of Fig. 6 (rad/s), and the wide band Fig. 5 is drawn over.
PAPER_BAND = (1e-3, 0.5)
WIDE_BAND = (1e-3, 1e3)


@dataclass(frozen=True)
class GainSet:
    """One gain set: a shipped scene, the overrides every experiment shares, and
    those of each experiment (full length; ``quick`` the shortening for CI)."""

    key: str
    title: str
    base: str
    common: tuple[str, ...]
    tracking: tuple[str, ...]
    tracking_quick: tuple[str, ...]
    push: tuple[str, ...]
    push_quick: tuple[str, ...]
    identify_amplitude: float
    #: Locate the roots of the identify experiment's own loop (free, torque-source
    #: operator)?  Not for Table 2, whose hundreds of near-axis roots leave it undetermined.
    free_loop_roots: bool = False

    def tracking_overrides(self, quick: bool) -> tuple[str, ...]:
        """The tracking experiment's overrides (Figs. 7, 8, 10, 11), on top of ``common``."""
        return self.tracking + (self.tracking_quick if quick else ())

    def push_overrides(self, quick: bool) -> tuple[str, ...]:
        """The held push's overrides (Fig. 9), on top of ``common``."""
        return self.push + (self.push_quick if quick else ())

    def scenes(self, quick: bool) -> tuple[Scene, Scene, Scene]:
        """(base, tracking, push): the base scene with ``common``, and the two experiments."""
        base = load_scene(self.base, self.common)
        tracking = base.with_overrides(self.tracking_overrides(quick))
        push = base.with_overrides(self.push_overrides(quick))
        return base, tracking, push


# The operator of Figs. 7, 8, 10, 11: an impedance whose intended angle rises past the
# wall, is held, and returns (free motion, contact, free motion).  Fig. 9: a force that
# rises slowly enough for the sliding condition (20) (|e_h| ~ rate/L < K1) and is held,
# against a stiff wall close by, so every θ reaches its steady state within the run.
SETS: tuple[GainSet, ...] = (
    GainSet(
        key="table2", title="Table 2 gains (paper_table2)", base="paper_table2",
        common=(),
        tracking=("human.profile=ramp", "human.value=0.25", "human.t_start=1.0",
                  "human.rise=4.0", "human.t_stop=11.0", "sim.duration=20.0"),
        tracking_quick=("human.rise=2.0", "human.t_stop=6.0", "sim.duration=10.0"),
        push=("human.kind=force", "human.profile=ramp", "human.value=60.0",
              "human.t_start=0.5", "human.rise=6.0", "human.t_stop=-1.0",
              "wall.angle=0.02", "wall.stiffness=1000000.0", "wall.damping=1000.0",
              "sim.duration=20.0"),
        push_quick=("sim.duration=15.0",),
        identify_amplitude=5.0),
    GainSet(
        key="scaled", title="scaled gains (contact_wall, K and B x 1e-3)", base="contact_wall",
        common=("channel.T1=0.5", "channel.T2=0.5"),
        tracking=("human.kind=impedance", "human.K_h=5.0", "human.B_h=0.1",
                  "human.profile=ramp", "human.value=0.5", "human.t_start=1.0",
                  "human.rise=4.0", "human.t_stop=11.0", "sim.duration=20.0"),
        tracking_quick=("human.rise=2.0", "human.t_stop=6.0", "sim.duration=10.0"),
        push=("human.kind=force", "human.profile=ramp", "human.value=0.3",
              "human.t_start=0.5", "human.rise=1.0", "human.t_stop=-1.0",
              "wall.angle=0.05", "wall.stiffness=1000.0", "wall.damping=10.0",
              "sim.duration=20.0"),
        push_quick=("sim.duration=10.0",),
        identify_amplitude=0.005, free_loop_roots=True),
)
THETAS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
THETAS_QUICK = (0.0, 0.4, 0.8)
#: identify's band for Fig. 6: (w_min, w_max, lines, periods), full and quick.
IDENTIFY = (0.05, 0.5, 10, 3)
IDENTIFY_QUICK = (0.5, 1.0, 2, 2)
ANALYSIS_POINTS = 400


def theta_grid(quick: bool) -> tuple[float, ...]:
    """The θ (θ_m = θ_s) of Fig. 9's sweep and of Llewellyn over θ."""
    return THETAS_QUICK if quick else THETAS


def identify_band(quick: bool) -> tuple[float, float, int, int]:
    """identify's (w_min, w_max, lines, periods) for Fig. 6."""
    return IDENTIFY_QUICK if quick else IDENTIFY


def plan(quick: bool) -> list[tuple[str, str]]:
    """The report's tasks, in order: (gain set, task); the progress bar counts them."""
    thetas = theta_grid(quick)
    tasks = []
    for gs in SETS:
        tasks += [(gs.key, "run pd"), (gs.key, "run smc"), (gs.key, "push pd")]
        tasks += [(gs.key, f"push smc theta={t:g}") for t in thetas]
        tasks += [(gs.key, "identify"), (gs.key, "analyze")]
    return tasks
