"""Shared fixtures: where the shipped scenes are, a writer of scene files, the
check that an identification agrees with its linear model, and a linear model
registered for one test.

``shipped_scene`` is parametrized over ``scenes/*.toml`` (STYLE.md §10): a test
that takes it runs once per shipped scene.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

#: The repository's scenes/ folder, found from this file (not from the package
#: under test, so a packaging mistake cannot hide a scene).
SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"


def console_script(name: str) -> str | None:
    """The path of an installed console script: beside this Python first (a venv's
    ``bin/``, whether or not it is activated), else on PATH."""
    beside = Path(sys.executable).with_name(name)
    return str(beside) if beside.is_file() else shutil.which(name)


def zoh_lowpass(f: np.ndarray, L: float, dt: float) -> np.ndarray:
    """Eq. (34), L/(s+L), discretised by scipy with a zero-order hold, f̂(0) = 0, along
    the first axis (a joint a column).

    The filter's output at t_k depends on inputs up to t_{k-1}: it is the
    estimate available at tick k.
    """
    from scipy import signal

    num, den, _ = signal.cont2discrete(([L], [1.0, L]), dt, method="zoh")
    return signal.lfilter(num.ravel(), den, f, axis=0)


def free_pulse(name: str, kind: str, value: float, extra: tuple[str, ...] = ()
               ) -> tuple[Any, list[float], float]:
    """The arms of shipped scene ``name`` at rest in free motion (the wall off), a 40 ms
    push of ``value`` N at the leader's tool at 1 s: MuJoCo's response (the run with the
    pulse less the run without) against the sampled map linearised just before it and
    driven by the same joint torques (the run's f_h), every joint of both arms.  Returns
    ``(loop, errors, layer)``: the linearised loop, each window's (1-1.5, 1.5-2.5,
    2.5-5 s) largest error as a fraction of that window's peak, and the sliding
    variables' largest |s| / φ over the run."""
    import mj_teleop as mt
    from mj_teleop.analysis.jointed import _sampled_step
    from mj_teleop.jointed_analysis import linearised_loop

    base = ["wall.enabled=false", f'controller.kind="{kind}"', 'human.profile="ramp"',
            "human.t_start=1.0", "human.rise=0.01", "human.t_stop=1.04", "sim.duration=5.0",
            *extra]
    still = mt.load_scene(name).with_overrides([*base, "human.value=0.0"])
    pushed = still.with_overrides([f"human.value={value}"])
    tr0, tr = mt.run(still), mt.run(pushed)
    assert still.sim.log_every == 1
    dv = np.concatenate([tr.v_m - tr0.v_m, tr.v_s - tr0.v_s], axis=1)
    loop = linearised_loop(still, tr0, int(np.searchsorted(tr0.t, 0.98)))
    n = loop.n
    step, size = _sampled_step(loop, still.sim.tick)
    X, f, pred = np.zeros(size), np.zeros((2, n)), [np.zeros(2 * n)]
    for k in range(len(tr) - 1):  # the velocity at tick k + 1 from the torques of tick k
        f[0] = tr.f_h[k]
        X = step(X, f)
        pred.append(X[2 * n:4 * n].copy())
    pred = np.array(pred)
    errors = []
    for a, b in ((1.0, 1.5), (1.5, 2.5), (2.5, 5.0)):
        w = (tr.t >= a) & (tr.t < b)
        peak = np.abs(dv[w]).max()
        assert peak > 0, (a, b)
        errors.append(float(np.abs(pred[w] - dv[w]).max() / peak))
    layer = max(np.abs(tr.s_m).max(), np.abs(tr.s_s).max()) / still.controller.phi
    return loop, errors, float(layer)


def map_pulses(loop: Any, dt: float, ticks: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """``(f_in, mapped)``: the sampled map of ``loop`` stepped ``ticks`` ticks from rest
    under an operator's torque pulse (ticks 5-25) and then an environment's (150-160)
    on two joints, and its velocities after each tick (ticks, 2n)."""
    from mj_teleop.analysis.jointed import _sampled_step

    n = loop.n
    step, size = _sampled_step(loop, dt)
    f_in = np.zeros((ticks, 2, n))
    f_in[5:25, 0] = [0.02, -0.01]
    f_in[150:160, 1] = [-0.01, 0.015]
    X = np.zeros(size)
    mapped = []
    for k in range(ticks):
        X = step(X, f_in[k])
        mapped.append(X[2 * n:4 * n].copy())
    return f_in, np.array(mapped)


def assert_names_its_build(status: dict) -> None:
    """A folder's ``status.json`` names the versions and platform that made it."""
    import platform

    import mujoco

    from mj_teleop.versions import versions

    v = status["versions"]
    assert v == versions()
    assert v["mujoco"] == mujoco.__version__ and v["numpy"] == np.__version__
    assert v["python"] == platform.python_version() and v["platform"] == platform.platform()
    assert set(v) == {"mj-teleop", "mujoco", "numpy", "scipy", "python", "platform"}


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``mj-teleop ARGV`` in this process: (exit code, stdout, stderr)."""
    import contextlib
    import io

    from mj_teleop.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "shipped_scene" in metafunc.fixturenames:
        paths = sorted(SCENES_DIR.glob("*.toml"))
        metafunc.parametrize("shipped_scene", paths, ids=[p.stem for p in paths])


@pytest.fixture(scope="session")
def rerun_env(tmp_path_factory) -> dict[str, str]:
    """An environment whose rerun config has analytics disabled (XDG folders in a temp dir)."""
    root = tmp_path_factory.mktemp("rerun_home")
    cfg = root / "config" / "rerun"
    cfg.mkdir(parents=True)
    (cfg / "analytics.json").write_text(json.dumps({
        "analytics_enabled": False, "analytics_id": "0" * 32, "metadata": {},
        "config_file_path": str(cfg / "analytics.json"),
        "data_dir_path": str(root / "data" / "rerun" / "analytics")}))
    return {**os.environ, "XDG_CONFIG_HOME": str(root / "config"),
            "XDG_DATA_HOME": str(root / "data")}


@pytest.fixture
def scenes_dir() -> Path:
    return SCENES_DIR


@pytest.fixture
def write_scene(tmp_path: Path) -> Callable[..., Path]:
    """``write_scene(text, name="scene.toml")``: write a (dedented) scene TOML into tmp_path."""

    def write(text: str, name: str = "scene.toml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text), encoding="utf-8")
        return path

    return write


def _assert_agrees_with_model(result, db: float = 1.0, deg: float = 5.0) -> None:
    """Every line coherent (> 0.99) and within db / deg of the linear model, for h11, h21
    (experiment A) and h12, h22 (A and B): one good line cannot carry the check."""
    for i, j in ((0, 0), (1, 0), (0, 1), (1, 1)):
        mask, e_db, e_deg = result.errors(i, j)
        assert mask.all(), (i, j, result.coherence_a.min(), result.coherence_b.min())
        assert np.abs(e_db).max() < db, (i, j, e_db)
        assert np.abs(e_deg).max() < deg, (i, j, e_deg)


@pytest.fixture
def agrees_with_model() -> Callable[..., None]:
    """``agrees_with_model(result, db=1.0, deg=5.0)``: an ``identify`` result against
    its model (``IdentificationResult.errors``), every entry at every line."""
    return _assert_agrees_with_model


@pytest.fixture
def linear_model_named() -> Iterator[Callable[..., None]]:
    """``linear_model_named(name, rows, kind=None)``: make ``rows`` the linear model
    ``name`` for this test, the one way there is (an architecture, pd's laws, that
    declares it; its kind is ``test_<name>`` unless given)."""
    from mj_teleop import controllers
    from mj_teleop.controllers import pd

    kinds: list[str] = []

    def add(name: str, rows: Callable[..., Any], kind: str | None = None) -> None:
        kind = kind or f"test_{name}"
        controllers.register(controllers.ControllerSpec(kind, pd.SPEC.make,
                                                        linear_models={name: rows}))
        kinds.append(kind)

    yield add
    for kind in kinds:
        controllers.unregister(kind)


def tutorials_damped() -> type:
    """The class ``Damped`` as docs/tutorials/own-controller.md defines it: the page's
    python blocks run in order until one has defined it."""
    import re

    text = (SCENES_DIR.parent / "docs" / "tutorials" / "own-controller.md").read_text(
        encoding="utf-8")
    namespace: dict = {"__name__": "__docs__"}
    for body in re.findall(r"^```python\n(.*?)^```", text, re.M | re.S):
        exec(compile(body, "own-controller.md", "exec"), namespace)
        if "Damped" in namespace:
            return namespace["Damped"]
    raise AssertionError("own-controller.md defines no class Damped")


def wait_until_bound(port: int, seconds: float = 60.0) -> None:
    """Wait until something has bound UDP ``port`` on loopback (a served side, once its
    start-up is done): until binding it here fails."""
    import socket
    import time

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return
        finally:
            probe.close()
        time.sleep(0.05)
    raise AssertionError(f"nothing bound port {port} in {seconds} s")
