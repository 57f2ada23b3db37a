"""mj-teleop: a MuJoCo testbed for delayed bilateral teleoperation without force sensors.

The Python API for contact-scenario scripts::

    import mj_teleop as mt

    scene = mt.load_scene("contact_wall", ["wall.stiffness=1000"])
    traj = mt.run(scene)                 # a Trajectory: columns t, x_m, x_s, f_e, f_e_hat, ...
    print(mt.compute_metrics(traj))      # pos_err_rms_free, f_e_est_err_rms, ...
    traj.save("out/trajectory.npz")

``scene.replace(wall=dataclasses.replace(scene.wall, stiffness=1000.0))`` or
``scene.with_overrides(["wall.stiffness=1000"])`` make variants.
"""

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from mj_teleop.errors import (
    DependencyNotInstalled,
    DivergenceError,
    MjTeleopError,
    RenderError,
    RunFolderError,
    SceneError,
)
from mj_teleop.versions import VERSION as __version__  # noqa: F401 (the package version)

if TYPE_CHECKING:
    from mj_teleop.compare import Comparison, compare
    from mj_teleop.controllers import ControllerSpec, register
    from mj_teleop.metrics import compute as compute_metrics
    from mj_teleop.scene import Scene, load_scene, to_toml
    from mj_teleop.simulate import reference_run, run
    from mj_teleop.sweep import SweepResult, sweep
    from mj_teleop.trajectory import COLUMNS, Trajectory

#: Names loaded on first use (PEP 562): ``import mj_teleop`` (and so every
#: ``import mj_teleop.<module>``) imports the errors and nothing else, so a pure
#: module loads only what it needs (layers.toml, tests/test_layers.py).
_LAZY = {
    "COLUMNS": ("mj_teleop.trajectory", "COLUMNS"),
    "Comparison": ("mj_teleop.compare", "Comparison"),
    "ControllerSpec": ("mj_teleop.controllers", "ControllerSpec"),
    "Scene": ("mj_teleop.scene", "Scene"),
    "SweepResult": ("mj_teleop.sweep", "SweepResult"),
    "Trajectory": ("mj_teleop.trajectory", "Trajectory"),
    "compare": ("mj_teleop.compare", "compare"),
    "compute_metrics": ("mj_teleop.metrics", "compute"),
    "load_scene": ("mj_teleop.scene", "load_scene"),
    "reference_run": ("mj_teleop.simulate", "reference_run"),
    "register": ("mj_teleop.controllers", "register"),
    "run": ("mj_teleop.simulate", "run"),
    "sweep": ("mj_teleop.sweep", "sweep"),
    "to_toml": ("mj_teleop.scene", "to_toml"),
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'mj_teleop' has no attribute {name!r}")
    module, attr = _LAZY[name]
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


class _Package(types.ModuleType):
    """The root module's type: ``mt.sweep`` is the function even after the subpackage
    ``mj_teleop.sweep`` is imported (the import system binds a subpackage on its
    parent; here that binding is skipped for a name the root gives a function)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


__all__ = [
    "COLUMNS",
    "Comparison",
    "ControllerSpec",
    "DependencyNotInstalled",
    "DivergenceError",
    "MjTeleopError",
    "RenderError",
    "RunFolderError",
    "Scene",
    "SceneError",
    "SweepResult",
    "Trajectory",
    "compare",
    "compute_metrics",
    "load_scene",
    "reference_run",
    "register",
    "run",
    "sweep",
    "to_toml",
]
