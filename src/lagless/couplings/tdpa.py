"""The time-domain passivity approach at the operator's port: the one-port passivity observer
and controller of Ryu and Hannaford.

J.-H. Ryu, D.-S. Kwon and B. Hannaford, "Stable teleoperation with time-domain passivity
control", IEEE Trans. Robotics and Automation 20(2), 2004, and B. Hannaford and J.-H. Ryu,
"Time-domain passivity control of haptic interfaces", IEEE Trans. Robotics and Automation
18(1), 2002. Seen from the operator, everything behind the handle (the device's feedback,
the link, the robot, the environment) is a one-port with the handle's velocity ``v`` as its
input and the displayed force ``f`` as its output; the power flowing into it is ``−f·v``
(the handle pushes on the hand with ``f``). The **passivity observer** sums that power over
the samples,

    E(n) = −ΔT Σ_{k≤n} f(k)·v(k),                                         (PO)

and the one-port is passive while ``E(n) ≥ 0``: it never gave the operator more energy than
it took. When the observer, with this sample's force, goes below zero, the **passivity
controller** adds a damper to the displayed force just large enough to bring it back to
zero,

    α(n) = −E'(n) / (ΔT |v(n)|²)  if E'(n) < 0, else 0,   f_out(n) = f(n) − α(n) v(n),   (PC)

where ``E'(n) = E(n−1) − ΔT f(n)·v(n)`` is the observer before the correction; the
correction's own power ``α |v|²`` is then counted in ``E(n)``, which comes out zero.

The force of sample n acts while the handle moves from ``v(n)`` to ``v(n+1)``, which the
controller cannot know when it chooses the force. So the observer settles each sample's
energy with the velocity it led to, ``−ΔT f(n)·v(n+1)``, at the next sample, and decides
with the prediction ``v(n+1) ≈ v(n)``; a prediction's error is dissipated on the following
samples. (With the current velocity only, as a first sketch did, a stiff contact's
oscillation left 0.18 J generated in ``direct`` at 0.5 s, against a 0.05 J tolerance.)

Our additions: ``max_force`` (when > 0) bounds the correction's magnitude (a handle nearly
at rest would need an unbounded damper; what the bound leaves undissipated stays in the
observer and is dissipated on the next samples that move); velocities below ``min_speed``
are treated as rest (no correction); and with ``stable_damper`` the damper is at most the
moving mass over the sample period, ``α ≤ m / ΔT``: a larger one reverses the handle's
velocity within one sample of a 1 ms device, the next sample's energy goes negative again,
and the controller chatters at the device's peak force (seen in ``direct``: the handle
pinned, the wall never touched). With ``max_force = 0``, ``min_speed = 0`` and
``stable_damper`` false the rule is the published one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.local import Feedback
from lagless.messages import Message, Packet
from lagless.operators import HapticDevice

__all__ = ["AT_REST", "OnePortPC", "PassiveFeedback", "TdpaParams"]

FloatArray = npt.NDArray[np.float64]

AT_REST = 1e-12  # [m²/s²]: a handle slower than 1 µm/s is at rest (no damper: it could not dissipate)


@dataclass(frozen=True)
class TdpaParams:
    """The passivity controller's bounds (see the module notes)."""

    max_force: float = param(
        0.0, "N", "largest force the controller adds (0: unbounded, the published rule)", low=0.0, high=1e4
    )
    min_speed: float = param(
        0.0, "m/s", "handle speed below which no damper is added (0: the published rule)", low=0.0, high=1.0
    )
    stable_damper: bool = param(
        True, "-", "bound the damper at the moving mass per sample (false: the published, unbounded one)"
    )

    def __post_init__(self) -> None:
        check(self)


class OnePortPC:
    """The passivity observer and controller of one port (module notes).

    period: the sample period ΔT [s]
    params: the controller's bounds
    mass: the moving mass at the port [kg], for ``stable_damper``
    """

    def __init__(self, period: float, params: TdpaParams | None = None, mass: float = 0.0) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a finite number of seconds > 0, got {period!r}")
        self.period = float(period)
        self.params = params or TdpaParams()
        self.max_damping = mass / period if self.params.stable_damper and mass > 0 else math.inf
        self.energy = 0.0  # E, the observed energy into the one-port, the samples settled [J]
        self.predicted = 0.0  # E with this sample's force at this sample's velocity [J]
        self._last = np.zeros(3)  # the last sample's displayed force [N]
        self.dissipated = 0.0  # the controller's energy so far [J]
        self.damping = 0.0  # α of the last sample [N·s/m]

    def step(self, force: npt.ArrayLike, velocity: npt.ArrayLike, limit: float = math.inf) -> FloatArray:
        """The displayed force [N] for this sample's ``force`` [N] and the handle's
        ``velocity`` [m/s], eqs. (PO) and (PC), clamped in magnitude to the device's
        ``limit`` [N]: the observer counts the force the device can display, so that what a
        saturated motor cannot dissipate is carried over, not forgotten."""
        f = np.asarray(force, dtype=float)
        v = np.asarray(velocity, dtype=float)
        dt = self.period
        self.energy -= dt * float(self._last @ v)  # the last sample's, with the velocity it led to
        f = _clamped(f, limit)
        before = self.energy - dt * float(f @ v)  # E'(n)
        speed2 = float(v @ v)
        self.damping = 0.0
        if before < 0.0 and speed2 > max(self.params.min_speed**2, AT_REST):
            alpha = min(-before / (dt * speed2), self.max_damping)
            if self.params.max_force > 0.0:
                alpha = min(alpha, self.params.max_force / math.sqrt(speed2))
            corrected = _clamped(f - alpha * v, limit)
            self.damping = alpha
            self.dissipated += dt * float((f - corrected) @ v)
            f = corrected
        self.predicted = self.energy - dt * float(f @ v)
        self._last = f.copy()
        return f


def _clamped(force: FloatArray, limit: float) -> FloatArray:
    norm = float(np.linalg.norm(force))
    return force * (limit / norm) if norm > limit else force


class PassiveFeedback:
    """A local side's feedback with the one-port controller on its displayed force: the inner
    feedback's packets, commands and model flag, its force made passive at the handle.

    inner: the feedback it wraps (direct force feedback, for ``coupling=tdpa1``)
    period: the haptic tick [s]
    params: the controller's bounds
    max_force: the device's peak force [N], which the observer counts the force within
    mass: the moving mass at the handle (the device's and the hand's) [kg]
    """

    def __init__(
        self,
        inner: Feedback,
        period: float,
        params: TdpaParams | None = None,
        max_force: float = math.inf,
        mass: float = 0.0,
    ) -> None:
        self.inner = inner
        self.pc = OnePortPC(period, params, mass)
        self.max_force = max_force
        self.renders_model = inner.renders_model

    def on_packet(self, packet: Packet) -> None:
        self.inner.on_packet(packet)

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        return self.pc.step(self.inner.force(t, position, velocity), velocity, self.max_force)

    def command(self, device: HapticDevice) -> Message:
        return self.inner.command(device)
