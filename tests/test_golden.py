"""A refactor changes no number; a new engine build changes none beyond its last bits.

``tests/golden/`` (``make_golden.py``) holds every column of a few seconds of
each case: bit for bit on the build it was made on, within ``TOLERANCE`` of
each column's scale on any other (the tolerance and the measurement behind it
are in ``make_golden``'s docstring).  The hybrid matrices agree to 1e-12.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("make_golden", GOLDEN / "make_golden.py")
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)

MANIFEST, SAVED = make_golden.load()


def test_every_case_has_a_golden_and_the_golden_names_its_build():
    assert sorted(MANIFEST["cases"]) == sorted(make_golden.cases())
    assert set(MANIFEST["build"]) >= {"mujoco", "numpy", "scipy", "python", "machine"}
    assert MANIFEST["tolerance"] == make_golden.TOLERANCE


@pytest.mark.parametrize("case", sorted(make_golden.cases()))
def test_trajectory_matches_its_golden(case):
    got = make_golden.run_case(case)
    why = make_golden.compare(case, got, MANIFEST, SAVED)
    assert why is None, why


def _other_build() -> dict[str, str]:
    here = dict(make_golden.build())
    here["mujoco"] = "0.0.0-other"
    return here


def test_the_comparison_catches_a_change_far_below_a_users_notice():
    # A gain off by 1 part in 10^7 fails on the golden's own build (bit for bit) and on
    # any other build (beyond the tolerance), naming the case and the worst column.
    case = "contact_wall[pd,T1=0.1]"
    scene_path, overrides = make_golden.cases()[case]
    import mj_teleop as mt

    scene = mt.load_scene(scene_path, overrides)
    K = scene.controller.K_s
    changed = mt.load_scene(scene_path, [*overrides, f"controller.K_s={K * (1 + 1e-7)!r}"])
    traj = mt.run(changed)
    got = {c: np.ascontiguousarray(traj[c]) for c in traj.columns}
    got.update({f"packets.{k}": v for k, v in traj.packets.items()})
    same = make_golden.compare(case, got, MANIFEST, SAVED, here=MANIFEST["build"])
    assert same is not None and case in same and "bit for bit" in same
    other = make_golden.compare(case, got, MANIFEST, SAVED, here=_other_build())
    assert other is not None and "0.0.0-other" in other and MANIFEST["build"]["mujoco"] in other
    assert "tolerance" in other


def test_the_tolerance_path_accepts_the_last_bits_and_refuses_a_missing_column(monkeypatch):
    case = "contact_wall"
    got = {name.split("/", 1)[1]: a for name, a in SAVED.items() if name.startswith(case + "/")}
    # The saved samples stand for the whole run here: compare sample to sample.
    monkeypatch.setattr(make_golden, "STRIDE", 1)
    manifest = MANIFEST
    nudged = {n: a * (1 + 1e-12) if a.dtype.kind == "f" else a for n, a in got.items()}
    assert make_golden.compare(case, nudged, manifest, SAVED, here=_other_build()) is None
    far = {n: a * (1 + 1e-8) if a.dtype.kind == "f" else a for n, a in got.items()}
    assert make_golden.compare(case, far, manifest, SAVED, here=_other_build())
    flipped = dict(got, contact=~got["contact"])
    assert "contact" in make_golden.compare(case, flipped, manifest, SAVED,
                                            here=_other_build())
    del nudged["f_e"]
    assert "f_e" in make_golden.compare(case, nudged, manifest, SAVED, here=_other_build())


def test_hybrid_matrices_unchanged():
    want = np.load(GOLDEN / "analysis.npz")
    got = make_golden.analysis_arrays()
    assert set(want.files) == set(got)
    for key in want.files:
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12, atol=0, err_msg=key)
