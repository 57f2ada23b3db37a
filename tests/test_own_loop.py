"""The own-loop verdict in contact is MuJoCo's, on the paper's pair too (issue 30).

``analyze`` linearises the scene's own loop where its run rests
(``jointed_analysis.own_loop``: the control tick's sampled map with MuJoCo's contact
rows; on the paper's pair through its n = 1 case, ``paper_pair.as_mjcf_pair``).  Its
rightmost oscillation's rate is checked here against the rate the single-link run itself
shows (``metrics``' ``contact_growth_rate``: the Theil-Sen fit of the swings' envelope
over the run's last third, an independent measurement), the push held to the run's end,
for every law with a linearised loop: within ``RATE`` of it, the same sign, and the run's
own verdict the same.

Measured (mujoco 4.1.0; rates in 1/s, predicted / the run's / the paper's continuous
closed form of section 4): smc -0.0989 / -0.0989 / -0.0515; smc θ = 0 -0.1099 / -0.1099 /
-0.0756; smc T = 0.2 s, 1 N·s/m +0.0311 / +0.0319 / +0.0476; smc T = 0.15 s, 1 N·s/m
(60 s: a faster mode decays over the first 30) +0.00647 / +0.00647 / +0.0380; pd
T = 0.15 s -0.0679 / -0.0681 / -0.0776; four_channel T = 0.2 s +0.0335 / +0.0335 /
+0.0253; wave 1 N·s/m -0.118 / -0.115 / none (neutral); wave 1000 N/m -0.0540 / -0.0535 /
none.  The worst is 2.7 % (wave 1 N·s/m); the closed form misses by 14 % (pd) to 490 %.
(Linearised at the run's last tick rather than its rest point, and with the contact's
force held at a point fixed in the link, the worst had been 4.9 %.)
"""

from __future__ import annotations

import pytest

import mj_teleop as mt
from mj_teleop.jointed_analysis import own_loop
from mj_teleop.metrics import compute

#: The predicted rate within this fraction of the run's (the issue's acceptance).
RATE = 0.15

HELD = ["human.t_stop=1000", "sim.duration=30"]  # the push held to the end
SLOW_T = ["channel.T1=0.2", "channel.T2=0.2", "wall.damping=1.0"]
CASES = {
    "smc": [],
    "smc[theta=0]": ["controller.theta_m=0", "controller.theta_s=0"],
    "smc[T=0.2,b=1]": SLOW_T,
    "smc[T=0.15,b=1,60 s]": ["channel.T1=0.15", "channel.T2=0.15", "wall.damping=1.0",
                             "sim.duration=60"],
    "pd[T=0.15,b=1]": ["controller.kind=pd", "channel.T1=0.15", "channel.T2=0.15",
                       "wall.damping=1.0"],
    "four_channel[T=0.2,b=1]": ["controller.kind=four_channel", *SLOW_T],
    "wave[b=1]": ["controller.kind=wave", "wall.damping=1.0"],
    "wave[k=1000,b=1]": ["controller.kind=wave", "wall.stiffness=1000", "wall.damping=1.0"],
}


def _rates(case: str) -> tuple[complex, dict, mt.Scene]:
    scene = mt.load_scene("contact_wall", HELD + CASES[case])
    own = own_loop(scene)
    assert own.contact is True and own.at == pytest.approx(scene.sim.duration - scene.sim.dt)
    assert own.verdict.oscillation is not None, own.verdict.reason
    return own.verdict.oscillation, compute(mt.run(scene)), scene


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_the_own_loop_rate_in_contact_is_the_runs(case):
    root, metrics, _ = _rates(case)
    rate = metrics["contact_growth_rate"]
    assert rate is not None and metrics["contact_verdict"] in ("settles", "grows")
    assert (root.real > 0) == (rate > 0) == (metrics["contact_verdict"] == "grows")
    assert abs(root.real - rate) <= RATE * abs(rate), (root, rate)


@pytest.mark.slow
def test_the_closed_form_alone_would_miss_the_runs_rate():
    # the check above can fail: the paper's idealised loop (section 4's closed form, the
    # wall a spring-damper on the joint) misses contact_wall's rate by 48 %
    from mj_teleop.analysis import frequency_grid
    from mj_teleop.scene.analysis import analyze_scene

    _, metrics, scene = _rates("smc")
    w = frequency_grid(1e-3, 1e3, 50, dt=scene.sim.tick, dt_name="sim.dt")
    closed = analyze_scene(scene, w).terminated["contact"].growth_rate
    rate = metrics["contact_growth_rate"]
    assert abs(closed - rate) > 3 * RATE * abs(rate), (closed, rate)


@pytest.mark.parametrize("scene", ["contact_wall", "planar2_wall"])
def test_the_own_loops_run_reports_its_progress(scene):
    # analyze's run (issue 30: analyze openarm_table was silent for 88 s) reports its
    # progress to the end, on the paper's pair through its n = 1 case too
    s = mt.load_scene(scene, ["sim.duration=2.0"])
    calls = []
    own_loop(s, progress=lambda d, t: calls.append((d, t)))
    assert calls and calls[-1] == (s.sim.n_steps, s.sim.n_steps)
    assert all(a < b for (a, _), (b, _) in zip(calls, calls[1:], strict=False))
