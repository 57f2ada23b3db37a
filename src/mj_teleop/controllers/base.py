"""The controller interface: what every teleoperation architecture implements.

A controller runs one side (master or slave) of the loop.  Each control tick
the runner (``simulate.py``; DESIGN.md, "One control tick") calls, per side:

1. ``send(x, v, f_hat)``: the packet this side puts on the channel now.  Each
   architecture declares its ``Packet``, a ``NamedTuple`` whose field names
   say what crosses the channel (position, velocity and force estimate for
   ``smc`` and ``pd``; wave variables or forces for other architectures; the
   channel carries any object).  ``send`` returns those fields in that order:
   a ``Packet(...)``, or, on a hot path, a plain tuple of the same fields
   (a named tuple costs about a microsecond more to build, per tick and side);
   the other side's ``command`` receives exactly what was sent;
2. ``command(x, v, received, f_hat)``: the *impedance command*
   ``(K, B, x_ref, v_ref, tau_ff)`` from this side's state, the packet that
   arrived over the channel and this side's observer estimate.  The joint
   then receives ``u = K (x_ref - x) + B (v_ref - v) + tau_ff``: the form
   joint-impedance drives accept on real arms.  The runner puts ``-K x - B v``
   in the actuator's affine bias, which MuJoCo integrates implicitly (so the
   paper's stiff gains stay stable at 1 kHz), and ``K x_ref + B v_ref + tau_ff``
   in ``ctrl``; K and B are re-set only when they change, so a controller may
   vary them (added damping, passivity controllers);
3. after MuJoCo's step, ``update(v_new, u_applied, f_hat)`` with the new
   velocity and the torque actually applied over the step, for the
   controller's internal state (a sliding variable, an energy, ...).

``s`` is the controller's logged internal variable (the sliding variable of
eq. (25) for ``smc``; 0 where there is none).

On an arm with n joints (``[arms]``, ``simulate_jointed``) the same calls carry
arrays, one entry a paired joint.  A *law over arrays* declares it with the class
attribute ``joint_arrays = True`` (``ARRAYS``; ``is_array_law``) and then
receives x, v, f_hat (and v_new, u_applied in ``update``) as arrays (n,); its
packet is one tuple of its ``Packet``'s fields, each an array (n,) (the channel
carries all joints at once, as one network packet would); ``command`` returns
the five arrays K, B, x_ref, v_ref, tau_ff, each (n,); ``s`` is an array (n,).
The built-in ones declare it: ``controllers.jointwise.JointwiseController`` (any
kind per joint) and ``controllers.vector``'s smc and pd.  An object that does not
declare it is a *one-joint law* over floats, as on the single-link pair: on an
arm with n joints the runner makes n independent copies of it
(``copy.deepcopy``), one a joint, and drives them through a
``JointwiseController`` (``jointwise.per_joint``), so the same class runs on
every arm.  On the single-link pair every law gets floats, as it always did.

Blocks take numbers: a pair is made from a ``ControllerParams`` (each side's
gains, observer gain, θ, switching gain and nominal arm, the boundary layer,
the control tick and the kind's own keys), never from a scene file;
``mj_teleop.scene.blocks.controller_params(scene)`` makes one from a scene.

An architecture is registered as a ``ControllerSpec``: its kind name, a
factory making the (master, slave) pair from a ``ControllerParams``, optionally the
dataclass of its own ``[controller]`` keys, and optionally its linear model
for the hybrid-matrix analysis.  Built-in specs live in this package, one
architecture a file; a package adds its own through the entry-point group
``mj_teleop.controllers`` (see ``mj_teleop.controllers.registry``).

Pure Python: no MuJoCo, no I/O.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

__all__ = ["ARRAYS", "check_controllers", "Controller", "ControllerParams", "ControllerSpec",
           "ImpedanceCommand", "is_array_law", "sat", "SideParams", "StatePacket"]

#: The master's flag is +1, the slave's -1: the sign with which each side's
#: estimated force enters its law and its observer (eqs. (3), (2), (22), (26)).
MASTER, SLAVE = +1.0, -1.0


#: The attribute by which a law declares that it takes and returns arrays over the
#: joints (set it to True on the class); without it a law is a one-joint law over floats.
ARRAYS = "joint_arrays"


class ImpedanceCommand(NamedTuple):
    """``u = K (x_ref - x) + B (v_ref - v) + tau_ff`` (N·m/rad, N·m·s/rad, rad, rad/s, N·m);
    from a law over arrays, each an array over the joints."""

    K: float
    B: float
    x_ref: float
    v_ref: float
    tau_ff: float


class StatePacket(NamedTuple):
    """What ``smc`` and ``pd`` send (Fig. 1): position, velocity, force estimate."""

    x: float
    v: float
    f_hat: float


@dataclass(frozen=True)
class SideParams:
    """One side's numbers: PD gains K (N·m/rad), B (N·m·s/rad) of eqs. (14)/(26), the
    observer gain L (1/s) of eqs. (5)-(7), θ of the estimated force, the switching gain
    K_sw (N·m, K1 or K2) and the nominal arm m̂ (kg·m²), ĉ (N·m·s/rad) it believes."""

    K: float
    B: float
    L: float = 12.0
    theta: float = 0.0
    K_sw: float = 0.0
    m_nom: float = 1.0
    c_nom: float = 0.0


@dataclass(frozen=True)
class ControllerParams:
    """What a ``ControllerSpec.make`` builds the (master, slave) pair from.

    ``phi``: the boundary layer (N·m·s, Remark 1); ``dt``: the control tick (s);
    ``options``: the kind's own keys (its ``ControllerSpec.config`` instance, or None).
    """

    master: SideParams
    slave: SideParams
    phi: float = 0.01
    dt: float = 0.001
    options: Any = None


class Controller(Protocol):
    """One side of an architecture (see the module docstring for the call order).

    Written here for one joint (floats); a law over arrays (``joint_arrays = True``)
    takes and returns arrays (n,) in their place (the module docstring)."""

    Packet: type
    s: float

    def initial_packet(self, x: float, v: float) -> Any:
        """What the other side receives before this side's first packet has arrived."""

    def send(self, x: float, v: float, f_hat: float) -> Any:
        """The packet this side sends at this tick."""

    def command(self, x: float, v: float, received: Any, f_hat: float) -> tuple:
        """The impedance command ``(K, B, x_ref, v_ref, tau_ff)`` for this tick."""

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        """Advance internal state over the step just taken."""


@dataclass(frozen=True)
class ControllerSpec:
    """A registered architecture.

    Attributes:
      kind: the name used as ``controller.kind`` in a scene.
      make: ``make(params: ControllerParams) -> (master, slave)`` controllers.
      config: the frozen dataclass of the architecture's own ``[controller]``
        keys beyond the shared ones (observer gains, nominal model, K, B),
        or None.  Its fields' defaults are the defaults; unknown keys are refused.
      linear_models: name -> the rows of its closed-loop equations for the
        hybrid matrix (``controllers.linear``; ``mj_teleop.analysis``).  The
        first is what ``analyze`` uses by default.  Empty: ``analyze`` says
        the architecture has no linear model; ``identify`` still measures it.
      exact_model: the one of them the simulated loop is exactly (what
        ``identify`` compares with); default the first.
      description: one line for listings.
    """

    kind: str
    make: Callable[[ControllerParams], tuple[Controller, Controller]]
    config: type | None = None
    linear_models: Mapping[str, Callable[..., Any]] = field(default_factory=dict)
    exact_model: str | None = None
    description: str = ""

    @property
    def identify_model(self) -> str | None:
        """The linear model ``identify`` compares the simulation with, or None."""
        return self.exact_model or next(iter(self.linear_models), None)


#: What the runner calls on each side, and what it reads.
_METHODS = ("initial_packet", "send", "command", "update")


def is_array_law(c: Any) -> bool:
    """Whether ``c`` declares itself a law over arrays of joints (``joint_arrays = True``)."""
    return getattr(c, ARRAYS, False) is True


def check_controllers(pair: Any, where: str) -> tuple[Controller, Controller]:
    """``pair`` as the runner needs it: two objects, each with the interface's methods, a
    ``Packet`` NamedTuple class whose fields include ``x``, ``v`` and ``f_hat`` (logged as
    the received x_m^T, ...), ``s``, and ``joint_arrays`` absent or a bool (a one-joint
    law over floats, or a law over arrays of joints).

    Raises:
      ArgumentError: ``where`` (``run: controllers``, a kind's ``make``), naming what is
        missing.
    """
    from mj_teleop.errors import ArgumentError

    if not isinstance(pair, (tuple, list)) or len(pair) != 2:
        raise ArgumentError(f"{where} = {pair!r}: expected (master, slave), two objects "
                            "implementing mj_teleop.controllers.base.Controller")
    for side, c in zip(("master", "slave"), pair, strict=True):
        missing = [m for m in _METHODS if not callable(getattr(c, m, None))]
        if missing:
            raise ArgumentError(f"{where}: the {side} ({type(c).__name__}) has no method "
                                f"{', '.join(missing)} (the controller interface: "
                                f"{', '.join(_METHODS)})")
        fields = getattr(getattr(c, "Packet", None), "_fields", None)
        if not isinstance(fields, tuple) or not {"x", "v", "f_hat"} <= set(fields):
            raise ArgumentError(f"{where}: the {side} ({type(c).__name__}).Packet has fields "
                                f"{fields}; the runner logs the received x, v and f_hat, so "
                                "it needs a NamedTuple with them")
        if not hasattr(c, "s"):
            raise ArgumentError(f"{where}: the {side} ({type(c).__name__}) has no attribute "
                                "s (its logged internal variable; 0.0 if it has none)")
        marker = getattr(c, ARRAYS, False)
        if not isinstance(marker, bool):
            raise ArgumentError(f"{where}: the {side} ({type(c).__name__}).{ARRAYS} = "
                                f"{marker!r}: expected True (a law over arrays of joints) "
                                "or False/absent (a one-joint law over floats)")
    return pair[0], pair[1]


def sat(y: float) -> float:
    """The saturation of Remark 1: sat(y) = y for -1 <= y <= 1, sgn(y) beyond.

    >>> sat(0.5), sat(3.0), sat(-2.0)
    (0.5, 1.0, -1.0)
    """
    return 1.0 if y > 1.0 else -1.0 if y < -1.0 else y
