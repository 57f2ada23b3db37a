"""Which build made a result: the versions whose numerics reach a trajectory, and the platform.

"Same scene, same seed, same bytes" holds on the same versions: a new mujoco or
numpy may move a trajectory's last bits (docs/reference/supported-builds.md), so every
folder the package writes records them (``status.json``, ``REPORT.md``,
``sweep.toml``).  Read from the installed packages' metadata, so asking imports
none of them.
"""

from __future__ import annotations

import functools
import importlib.metadata
import platform

__all__ = ["PACKAGES", "VERSION", "describe", "versions"]

#: mj-teleop's own version (``mj_teleop.__version__``; pyproject.toml says the same).
VERSION = "0.1.0"

#: The packages named, in order (distribution names).
PACKAGES: tuple[str, ...] = ("mj-teleop", "mujoco", "numpy", "scipy")


@functools.cache
def versions() -> dict[str, str]:
    """``{"mj-teleop": ..., "mujoco": ..., "numpy": ..., "scipy": ..., "python": ...,
    "platform": ...}``; a package that is not installed is ``"not installed"``."""
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = platform.python_version()
    out["platform"] = platform.platform()
    return out


def describe() -> str:
    """One line: ``mj-teleop 0.1.0, mujoco 4.1.0, numpy 2.4.6, scipy 1.17.1, Python
    3.11.7, Linux-...``."""
    v = versions()
    return ", ".join([*(f"{p} {v[p]}" for p in PACKAGES), f"Python {v['python']}",
                      v["platform"]])
