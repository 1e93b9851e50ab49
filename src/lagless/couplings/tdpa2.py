"""The two-port time-domain passivity approach: energy exchanged across the link, a passivity
controller at each end.

J. Artigas, J.-H. Ryu and C. Preusche, "Time domain passivity control for position-position
teleoperation architectures", Presence 19(5), 2010, and J.-H. Ryu, J. Artigas and C.
Preusche, "A passive bilateral control scheme for a teleoperator with time-varying
communication delay", Mechatronics 20(7), 2010. The link, with whatever delay, loss and
jitter it has, is a two-port between the operator's port (master, m) and the robot's port
(slave, s). At each port the energy that flows *into* the two-port and the energy that flows
*out of* it are summed separately, each never decreasing,

    E_in(n) = ΔT Σ_{k≤n} max(P(k), 0),   E_out(n) = ΔT Σ_{k≤n} max(−P(k), 0),       (E)

with ``P`` the power into the two-port at that port. Each side sends its ``E_in`` to the
other (an :class:`~lagless.messages.EnergyReport`). The two-port is passive while neither
port gives out more than the other port has put in, as far as it is known there:

    W_m(n) = E_in,s(n − T_bw) − E_out,m(n) ≥ 0,   W_s(n) = E_in,m(n − T_fw) − E_out,s(n) ≥ 0,   (W)

where ``E_in(n − T)`` is the newest report received (an older one only underestimates the
other side's input, so a late or lost report keeps (W) on the safe side). Where (W) would go
below zero, that port's passivity controller dissipates the excess:

* the master port has admittance causality (the handle's velocity in, a force out): the
  controller is a damper on the displayed force, ``f ← f − α v`` with
  ``α = −W'_m / (ΔT |v|²)``, as in the one-port controller (:mod:`lagless.couplings.tdpa`);
* the slave port has impedance causality (the measured force in, a motion command out):
  the controller is a series resistor on the commanded velocity,
  ``v_c ← v_c + β f`` with ``β = −W'_s / (ΔT |f|²)``, ``f`` the force the environment
  exerts on the tool: the command gives way along the force. Integrated, the correction is
  the known drift of the TDPA: the robot's command no longer follows the handle's position.

``W'`` is the observer with this sample's output before the correction. As in the one-port
controller, each sample's energy is settled with the input it led to (the next velocity at
the master, the next force at the slave); the decision uses the current one.

Our additions (each with a switch back to the published rule): the master's damper is at
most the moving mass per sample (``stable_damper``, see :mod:`lagless.couplings.tdpa`) and
the slave's correction is at most ``max_correction`` [m/s] (0: unbounded); a force under
``min_force`` gets no correction (the deficit is carried): a tiny deficit over the force
sensor's noise would otherwise ask for a huge velocity correction (seen in ``direct``: the
robot's command ran off 0.17 m in free space); a speed too small to dissipate with counts as
rest at the master. The robot's port follows the received position at most at
``max_command_speed`` [m/s] (:class:`~lagless.couplings.position_sides.TwoPortRemoteSide`): a
position that jumps after an outage, followed in one tick, stretches the robot's servo by
energy the port never observes (found by a property test: 0.01 J generated at the
operator's port after a 0.3 s outage with no delay); there is no switch back, since the
published scheme assumes a position and a velocity that agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.couplings.tdpa import AT_REST

__all__ = ["EnergyFlow", "MasterPC", "SlavePC", "TwoPortParams"]

FloatArray = npt.NDArray[np.float64]

_NO_FORCE = 1e-12  # [N²]: a force under 1 µN cannot carry a correction


@dataclass(frozen=True)
class TwoPortParams:
    """The two-port controllers' bounds and the energy reports' rate (see the module notes)."""

    report_rate: float = param(
        100.0, "Hz", "rate of each side's energy reports (1000/n Hz)", low=1.0, high=1000.0
    )
    stable_damper: bool = param(
        True, "-", "bound the master's damper at the moving mass per sample (false: unbounded)"
    )
    max_correction: float = param(
        0.1, "m/s", "largest velocity correction at the robot's port (0: unbounded)", low=0.0, high=100.0
    )
    force_cutoff: float = param(
        20.0,
        "Hz",
        "cutoff of the low-pass filter of the robot's measured force at its port",
        low=0.1,
        high=500.0,
    )
    min_force: float = param(
        0.2,
        "N",
        "force under which the robot's port is not corrected (sensor noise; 0: the published rule)",
        low=0.0,
        high=100.0,
    )
    max_command_speed: float = param(
        0.25,
        "m/s",
        "fastest the robot's port follows the received position (a jump after a gap is spread out)",
        low=0.001,
        high=100.0,
    )

    def __post_init__(self) -> None:
        check(self)


class EnergyFlow:
    """The energy into and out of a port, eq. (E), each summed on its own [J]."""

    def __init__(self) -> None:
        self.into = 0.0  # E_in [J]
        self.out = 0.0  # E_out [J]

    def add(self, power: float, period: float) -> None:
        """Count ``power`` [W] into the port for ``period`` [s]."""
        if power > 0.0:
            self.into += power * period
        else:
            self.out -= power * period


def _clamped(force: FloatArray, limit: float) -> FloatArray:
    norm = float(np.linalg.norm(force))
    return force * (limit / norm) if norm > limit else force


class MasterPC:
    """The operator's port: its energy flow and the damper of eq. (W) on the displayed force.

    period: the sample period ΔT [s]; mass: the moving mass at the handle [kg], for
    ``stable_damper``; params: the bounds. The power into the two-port is ``−f·v`` (the
    handle pushes the hand with the displayed force ``f``).
    """

    def __init__(self, period: float, mass: float = 0.0, params: TwoPortParams | None = None) -> None:
        self.period = float(period)
        self.params = params or TwoPortParams()
        self.max_damping = mass / period if self.params.stable_damper and mass > 0 else math.inf
        self.flow = EnergyFlow()
        self.supply = 0.0  # E_in,s: the robot's port's input, as last reported [J]
        self.dissipated = 0.0  # the damper's energy so far [J]
        self._last = np.zeros(3)  # the last sample's displayed force [N]

    @property
    def observed(self) -> float:
        """W_m, eq. (W) [J], with the samples settled."""
        return self.supply - self.flow.out

    def step(self, force: npt.ArrayLike, velocity: npt.ArrayLike, limit: float = math.inf) -> FloatArray:
        """The force to display [N] for this sample's ``force`` [N] at the handle's
        ``velocity`` [m/s], within the device's ``limit`` [N]."""
        f = _clamped(np.asarray(force, dtype=float), limit)
        v = np.asarray(velocity, dtype=float)
        dt = self.period
        self.flow.add(-float(self._last @ v), dt)  # the last sample's, with the velocity it led to
        given = float(f @ v)  # > 0: the two-port gives energy to the hand
        speed2 = float(v @ v)
        if given > 0.0 and speed2 > AT_REST:
            deficit = self.supply - self.flow.out - dt * given  # W'_m
            if deficit < 0.0:
                alpha = min(-deficit / (dt * speed2), self.max_damping)
                corrected = _clamped(f - alpha * v, limit)
                self.dissipated += dt * float((f - corrected) @ v)
                f = corrected
        self._last = f.copy()
        return f


class SlavePC:
    """The robot's port: its energy flow and the series resistor of eq. (W) on the velocity
    command.

    period: ΔT [s]; params: the bounds. The power into the two-port is ``f·v_c``, ``f`` the
    force the environment exerts on the tool (the force sensor's reading) and ``v_c`` the
    velocity commanded (the robot pushing into a wall, ``f·v_c < 0``, takes energy out).
    """

    def __init__(self, period: float, params: TwoPortParams | None = None) -> None:
        self.period = float(period)
        self.params = params or TwoPortParams()
        self.flow = EnergyFlow()
        self.supply = 0.0  # E_in,m: the operator's port's input, as last reported [J]
        self.dissipated = 0.0  # the resistor's energy so far [J]
        self._last = np.zeros(3)  # the last sample's commanded velocity [m/s]

    @property
    def observed(self) -> float:
        """W_s, eq. (W) [J], with the samples settled."""
        return self.supply - self.flow.out

    def step(self, velocity: npt.ArrayLike, force: npt.ArrayLike) -> FloatArray:
        """The velocity to command [m/s] for the channel's ``velocity`` [m/s], with the
        environment's ``force`` on the tool [N]."""
        v = np.asarray(velocity, dtype=float)
        f = np.asarray(force, dtype=float)
        dt = self.period
        self.flow.add(float(f @ self._last), dt)  # the last command's, with the force it met
        taken = -float(f @ v)  # > 0: the two-port gives energy to the environment
        force2 = float(f @ f)
        if taken > 0.0 and force2 > max(self.params.min_force**2, _NO_FORCE):
            deficit = self.supply - self.flow.out - dt * taken  # W'_s
            if deficit < 0.0:
                beta = -deficit / (dt * force2)
                if self.params.max_correction > 0.0:
                    beta = min(beta, self.params.max_correction / math.sqrt(force2))
                corrected = v + beta * f
                self.dissipated += dt * float(f @ (corrected - v))
                v = corrected
        self._last = v.copy()
        return v
