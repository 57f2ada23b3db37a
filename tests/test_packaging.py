"""The supported builds: pyproject.toml's bounds, the oldest build CI installs, and this one.

``.ci/run`` runs the suite on the newest releases the bounds admit and on
``.ci/constraints-oldest.txt``; these tests keep the two files saying the same
thing, so a bound cannot move without the build that tests it.
"""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
#: The dependencies whose numerics reach a trajectory or an analysis: bounded above too.
NUMERIC = ("mujoco", "numpy", "scipy")


def _requirements() -> dict[str, Requirement]:
    project = PYPROJECT["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in project["optional-dependencies"].values():
        reqs += [Requirement(r) for r in extra if not r.startswith("mj-teleop")]
    out: dict[str, Requirement] = {}
    for r in reqs:
        out.setdefault(r.name, r)
        assert str(out[r.name].specifier) == str(r.specifier), f"{r.name} bounded twice"
    return out


def _oldest() -> dict[str, Version]:
    pins = {}
    for line in (ROOT / ".ci" / "constraints-oldest.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = re.fullmatch(r"([A-Za-z0-9_.-]+)==(\S+)", line).groups()
            pins[name.lower()] = Version(version)
    return pins


REQS, OLDEST = _requirements(), _oldest()


@pytest.mark.parametrize("name", sorted(REQS))
def test_every_lower_bound_is_the_oldest_build_ci_tests(name):
    lower = [s for s in REQS[name].specifier if s.operator == ">="]
    assert len(lower) == 1, f"{name}: needs one lower bound (>=)"
    if name in ("pytest", "ruff"):  # test tools: no numbers of ours depend on them
        return
    assert name in OLDEST, f"{name}: not pinned in .ci/constraints-oldest.txt"
    assert Version(lower[0].version) == OLDEST[name], \
        f"{name}: pyproject says >={lower[0].version}, the oldest build pins {OLDEST[name]}"


@pytest.mark.parametrize("name", NUMERIC)
def test_the_numeric_dependencies_are_bounded_above(name):
    upper = [s for s in REQS[name].specifier if s.operator == "<"]
    assert len(upper) == 1, f"{name}: needs an upper bound (<), the newest release CI tested"
    assert OLDEST[name] in REQS[name].specifier


@pytest.mark.parametrize("name", sorted(REQS))
def test_this_build_is_inside_the_bounds(name):
    try:
        installed = importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        pytest.skip(f"{name} is not installed")
    assert REQS[name].specifier.contains(installed, prereleases=True), \
        f"{name} {installed} is outside pyproject.toml's {REQS[name].specifier}"
