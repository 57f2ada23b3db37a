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
