"""Time-domain passivity (Hannaford & Ryu 2002; the two-port form of Ryu, Artigas & Preusche
2010, "A passive bilateral control scheme for a teleoperator with time-varying
communication delay"): passivity observers and variable-damping passivity
controllers on top of any architecture (``base``): position-position PD
(``pd``, the default), the paper's ``smc``, ``wave``, ``four_channel`` or a
user's kind.

Ports and energies (the same as ``metrics.channel_energy``).  Each side's port
is its joint; the power into the channel there is p = -u ẋ.  Each side splits
its port's energy, step by step, into what entered and what left,

    E_in += max(p, 0) dt,    E_out += max(-p, 0) dt,    p dt = -u_k (x_k+1 - x_k),

and sends E_in with its packet (the base's packet with one more field,
``e_in``).  The two-port is passive if energy leaving at each port never
exceeds what entered at the other (Artigas's split of the two-port into two
one-ports, one per direction):

    W_m = E_in,s(t - T2) - E_out,m >= 0,    W_s = E_in,m(t - T1) - E_out,s >= 0

since E_in is non-decreasing, the delayed value is a lower bound of the true
one; the two inequalities sum to E_m + E_s = channel energy >= 0, for any
delay, constant or varying, and with lost packets (a held packet carries an
older, smaller E_in).  The "channel" here is everything between the two
joints: the base's laws as well as the network.

Passivity controller.  The base's impedance command (K, B, x_ref, v_ref, τ_ff)
gives u = A - B ẋ_k+1 with A = K (x_ref - x_k) + B v_ref + τ_ff, the damping
acting at the step's new velocity (MuJoCo integrates it implicitly).  The
passivity controller adds damping: u = A - B_tot ẋ_k+1, B_tot >= B, through
the impedance command's B (so it stays implicit) with B v_ref moved into
τ_ff.  Before the step it predicts the step's output with the velocity it
has, o = (A - B ẋ_k) ẋ_k dt; if o > W it raises the damping to the value that
makes the predicted output exactly W,

    B_tot = (A ẋ_k dt - W) / (ẋ_k² dt)          (capped at ``max_damping``)

(with W < 0 this also dissipates the deficit: Ryu's α = -W/(ẋ² dt), applied
before the step instead of after it).  The prediction is off only by the
step's change of velocity, so W stays >= 0 to within that; the tests measure
the channel energy at every tick against -1e-9 of the port work.  ``s`` logs
the added damping B_tot - B.  (A bound that holds for any ẋ_k+1,
A² dt / (4 B_tot) <= W, was tried first: at W = 0 it locks the master before
any energy has come back from the slave.)  The base's own state advances
with the torque its law commanded, u + (B_tot - B) ẋ_k+1 (for ``smc`` the
sliding variable of eq. (25) integrates its own PD part, not the added
damping); the energies use the torque applied.

Keys: ``base`` (the architecture underneath; its own keys are written
beside ``max_damping`` in ``[controller]``) and ``max_damping``.

No linear model: the damping varies with the observed energy, so ``analyze``
has none; ``identify`` still measures the loop.

Pure Python.
"""

from __future__ import annotations

import dataclasses
import math
from collections import namedtuple
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mj_teleop.controllers.base import ControllerParams, ControllerSpec

if TYPE_CHECKING:
    from mj_teleop.controllers.base import Controller


__all__ = ["make", "SPEC", "TDPAConfig", "TDPASide"]


@dataclass(frozen=True)
class TDPAConfig:
    """``tdpa``'s own ``[controller]`` keys.

    base: the architecture the passivity layer wraps (a controller kind, not
      ``tdpa``); its own keys, if it has any, sit beside these in
      ``[controller]`` and are kept here as ``base_options`` (an instance of
      its config dataclass; filled with its defaults when not given).
    max_damping: the passivity controller's cap on B_tot (N·m·s/rad).
    mode: ``"predict"`` (the step's output predicted with the velocity at
      hand; passive up to the one-step prediction error) or ``"bound"`` (the
      output bounded for any velocity the step ends with; passive at every
      tick, more conservative).  Module docstring.
    """

    base: str = "pd"
    max_damping: float = 100.0
    mode: str = "predict"
    base_options: Any = None

    def __post_init__(self):
        from mj_teleop.controllers import specs

        kinds = specs()
        if not isinstance(self.base, str) or self.base not in kinds or self.base == "tdpa":
            names = ", ".join(k for k in kinds if k != "tdpa")
            raise ValueError(f"base = {self.base!r}: must be one of {names} (the architecture "
                             "the passivity layer wraps)")
        if not (math.isfinite(self.max_damping) and 0.0 < self.max_damping <= 1e9):
            raise ValueError(f"max_damping = {self.max_damping!r}: must be in (0, 1e+09] "
                             "N*m*s/rad")
        if self.mode not in MODES:
            raise ValueError(f"mode = {self.mode!r}: must be one of {', '.join(MODES)}")
        config = kinds[self.base].config
        if config is None:
            if self.base_options is not None:
                raise ValueError(f"base = {self.base!r} takes no keys of its own, got "
                                 f"{self.base_options!r}")
        elif self.base_options is None:
            object.__setattr__(self, "base_options", config())
        elif not isinstance(self.base_options, config):
            raise ValueError(f"base_options = {self.base_options!r}: must be a "
                             f"{config.__name__} for base = {self.base!r}")


#: The passivity controller's rules (module docstring).
MODES = ("predict", "bound")

_PACKETS: dict[tuple[str, ...], type] = {}


def _packet_class(base_packet: type) -> type:
    """The base's packet with ``e_in`` appended (one class per field list)."""
    fields = (*base_packet._fields, "e_in")
    if fields not in _PACKETS:
        _PACKETS[fields] = namedtuple("TDPAPacket", fields)
    return _PACKETS[fields]


class TDPASide:
    """The base's law, a passivity observer W and variable damping (module docstring).

    Args:
      base: this side's controller of the wrapped architecture.
      dt: control sample time (s).
      max_damping: cap on the damping (N·m·s/rad).
      mode: one of ``MODES``.
    """

    __slots__ = ("base", "Packet", "dt", "b_max", "bound", "e_in", "e_out", "s", "_shed", "_n",
                 "_base_packet")

    def __init__(self, base: Controller, dt: float, max_damping: float,
                 mode: str = "predict"):
        self.base, self.dt, self.b_max = base, dt, max_damping
        self.bound = mode == "bound"
        self.Packet = _packet_class(base.Packet)
        self._n = len(base.Packet._fields)  # where e_in sits in the packet
        self._base_packet = base.Packet._make
        self.e_in = self.e_out = 0.0
        self.s = 0.0  # B_tot - B of the step being taken (the added damping, logged)
        self._shed = 0.0   # (1 - g) A: the base's torque the step did not apply

    def initial_packet(self, x: float, v: float) -> tuple:
        """The base's initial packet with ``e_in`` = 0 appended."""
        return tuple(self.base.initial_packet(x, v)) + (0.0,)

    def send(self, x: float, v: float, f_hat: float) -> tuple:
        """The base's packet with this port's energy in so far, ``e_in`` (J), appended."""
        return tuple(self.base.send(x, v, f_hat)) + (self.e_in,)

    def command(self, x: float, v: float, received: tuple, f_hat: float) -> tuple:
        """The base's command, its damping raised (to ``max_damping`` at most; in ``"bound"``
        mode its drive also scaled) when the step's output would exceed the passivity
        observer's W = E_in,remote^T - E_out."""
        n = self._n
        # The base receives its own Packet, as the interface promises (a user's kind reads
        # received.f_hat): the fields the other side's base sent, without e_in.
        K, B, x_ref, v_ref, tau_ff = self.base.command(x, v, self._base_packet(received[:n]),
                                                       f_hat)
        a = K * (x_ref - x) + B * v_ref + tau_ff
        w = received[n] - self.e_out  # the passivity observer: W = E_in,remote^T - E_out
        dt = self.dt
        b_tot, g = B, 1.0
        if self.bound:
            # Any ẋ_k+1: (g a - B_tot v') v' dt <= (g a)² dt / (4 B_tot) <= W.
            aa = a * a * dt
            if w <= 0.0:
                g = 0.0  # nothing to give: damping only, output -B v'² dt <= 0
            elif aa > 4.0 * B * w:
                b_tot = min(aa / (4.0 * w), max(self.b_max, B))
                if aa > 4.0 * b_tot * w:
                    g = math.sqrt(4.0 * b_tot * w / aa)
        else:
            # The step's output (a - B_tot v') v' dt, predicted with v' = v; the damping
            # that makes it W (or dissipates a deficit W < 0), capped.
            vv = v * v * dt
            if (a - B * v) * v * dt > w and vv > 0.0:
                b_tot = min((a * v * dt - w) / vv, max(self.b_max, B))
        self.s = b_tot - B
        if b_tot == B and g == 1.0:  # the passivity controller idle: the base's own command
            self._shed = 0.0
            return (K, B, x_ref, v_ref, tau_ff)
        self._shed = (1.0 - g) * a
        # u = g (K (x_ref - x) + B v_ref + τ_ff) - B_tot ẋ_k+1: B v_ref joins the feed-forward.
        return (g * K, b_tot, x_ref, 0.0, g * (tau_ff + B * v_ref))

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        """Add the step's port energy to ``e_in`` or ``e_out``; advance the base with the
        torque its own law commanded (module docstring)."""
        p = -u_applied * v_new * self.dt  # energy into the channel at this port over the step
        if p > 0.0:
            self.e_in += p
        else:
            self.e_out -= p
        # The base advances with the torque its own law commanded (module docstring).
        self.base.update(v_new, u_applied + self.s * v_new + self._shed, f_hat)


def _config(options) -> TDPAConfig:
    return options if options is not None else TDPAConfig()


def make(p: ControllerParams) -> tuple[TDPASide, TDPASide]:
    """The (master, slave) ``TDPASide`` pair wrapping ``base``'s own pair (made from ``p``
    with ``base_options``), with ``max_damping`` and ``mode`` from ``p.options`` (a
    ``TDPAConfig``, or the defaults)."""
    from mj_teleop.controllers import get_spec

    o = _config(p.options)
    master, slave = get_spec(o.base).make(dataclasses.replace(p, options=o.base_options))
    return (TDPASide(master, p.dt, o.max_damping, o.mode),
            TDPASide(slave, p.dt, o.max_damping, o.mode))


SPEC = ControllerSpec("tdpa", make, config=TDPAConfig,
                      description="time-domain passivity (observer + variable damping) "
                                  "on PD or any other architecture (controller.base)")
