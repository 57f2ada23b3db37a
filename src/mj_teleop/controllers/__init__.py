"""Teleoperation architectures, one a file, behind one interface (``base.py``).

Built in: ``smc`` (the paper's eqs. (14)-(28)), ``pd`` (Fig. 7's
comparison) and the field's baselines ``four_channel``, ``wave`` and
``tdpa`` (a passivity layer over any of the others, ``controller.base``).
A package adds its own architecture by declaring an entry point in the
group ``mj_teleop.controllers`` whose value is a ``ControllerSpec``::

    [project.entry-points."mj_teleop.controllers"]
    pos_force = "my_package.pos_force:SPEC"

after which ``controller.kind = "pos_force"`` works in any scene, with the
spec's own config dataclass validating its extra ``[controller]`` keys.
``register(spec)`` does the same at run time (for scripts and tests).

Pure Python: importing this package does not import MuJoCo.
"""

from __future__ import annotations

from importlib import metadata

from mj_teleop.controllers import four_channel, pd, smc, tdpa, wave
from mj_teleop.controllers.base import (
    MASTER,
    SLAVE,
    Controller,
    ControllerParams,
    ControllerSpec,
    ImpedanceCommand,
    SideParams,
    StatePacket,
    sat,
)

ENTRY_POINT_GROUP = "mj_teleop.controllers"

BUILTIN: dict[str, ControllerSpec] = {"smc": smc.SPEC, "pd": pd.SPEC,
                                      "four_channel": four_channel.SPEC, "wave": wave.SPEC,
                                      "tdpa": tdpa.SPEC}
_registered: dict[str, ControllerSpec] = {}
_plugins: dict[str, ControllerSpec] | None = None


def register(spec: ControllerSpec) -> ControllerSpec:
    """Make ``spec.kind`` usable in scenes in this process, and its linear models
    ``analysis`` models (returns ``spec``).

    Raises:
      TypeError: not a ``ControllerSpec``.
      ValueError: the kind is built in, or one of its linear models' names is another
        architecture's (the one registry of linear models: a name means one model).
    """
    if not isinstance(spec, ControllerSpec):
        raise TypeError(f"register() takes a ControllerSpec, got {type(spec).__name__}")
    if spec.kind in BUILTIN:
        raise ValueError(f"controller kind {spec.kind!r} is built in and cannot be replaced")
    for other in specs().values():
        taken = sorted(set(spec.linear_models) & set(other.linear_models))
        if taken and other.kind != spec.kind:
            raise ValueError(f"controller kind {spec.kind!r}: linear model "
                             f"{', '.join(map(repr, taken))} is already {other.kind!r}'s")
    _registered[spec.kind] = spec
    return spec


def unregister(kind: str) -> None:
    """Undo ``register`` (tests)."""
    _registered.pop(kind, None)


def _entry_point_specs() -> dict[str, ControllerSpec]:
    global _plugins
    if _plugins is None:
        found: dict[str, ControllerSpec] = {}
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            spec = ep.load()
            if not isinstance(spec, ControllerSpec):
                raise TypeError(f"entry point {ep.name} = {ep.value!r} in group "
                                f"{ENTRY_POINT_GROUP} is not a ControllerSpec")
            found[ep.name] = spec
        _plugins = found
    return _plugins


def specs() -> dict[str, ControllerSpec]:
    """Every kind usable now: built in, then installed entry points, then ``register``'d."""
    return {**BUILTIN, **_entry_point_specs(), **_registered}


def get_spec(kind: str) -> ControllerSpec:
    """The spec of ``kind``.

    Raises:
      KeyError: with the kinds that exist.
    """
    try:
        return specs()[kind]
    except KeyError:
        raise KeyError(f"no controller kind {kind!r} (kinds: {', '.join(specs())})") from None


def make_controllers(kind: str, params: ControllerParams) -> tuple[Controller, Controller]:
    """The (master, slave) controllers of architecture ``kind``, built from ``params``
    (``mj_teleop.scene.blocks.controllers_for(scene)`` does this for a scene)."""
    return get_spec(kind).make(params)


__all__ = [
    "BUILTIN", "ENTRY_POINT_GROUP", "MASTER", "SLAVE", "Controller", "ControllerParams",
    "ControllerSpec", "SideParams",
    "ImpedanceCommand", "StatePacket", "get_spec", "make_controllers", "register", "sat",
    "specs", "unregister",
]
