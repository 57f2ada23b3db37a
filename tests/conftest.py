"""Shared fixtures: where the shipped scenes are, and a writer of scene files.

``shipped_scene`` is parametrized over ``scenes/*.toml`` (STYLE.md §10): a test
that takes it runs once per shipped scene.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

#: The repository's scenes/ folder, found from this file (not from the package
#: under test, so a packaging mistake cannot hide a scene).
SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "shipped_scene" in metafunc.fixturenames:
        paths = sorted(SCENES_DIR.glob("*.toml"))
        metafunc.parametrize("shipped_scene", paths, ids=[p.stem for p in paths])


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
