"""Where the shipped models and scenes live.

In a wheel they are package data (``mj_teleop/models``, ``mj_teleop/scenes``);
in a source checkout or an editable install they are the repository's
top-level ``models/`` and ``scenes/`` folders.
"""

from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def _find(name: str) -> Path:
    for candidate in (_PKG / name, _PKG.parent.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"mj-teleop's {name}/ folder is missing from {_PKG}; reinstall the package")


def models_dir() -> Path:
    return _find("models")


def scenes_dir() -> Path:
    return _find("scenes")


def model_path() -> Path:
    """The MJCF of the two arms and the wall."""
    return models_dir() / "teleop.xml"
