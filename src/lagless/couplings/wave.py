"""Wave variables: the scattering transformation that keeps a delayed teleoperation loop passive.

Niemeyer & Slotine ("Stable adaptive teleoperation", IEEE J. Oceanic Eng. 16(1), 1991;
"Telemanipulation with time delays", Int. J. Robotics Research 23(9), 2004) replace the
velocity ẋ [m/s] and force F [N] of a port by the wave variables [√W = √(N·m/s)]::

    u = (b ẋ + F) / √(2b)        (the wave that leaves the port into the channel)
    v = (b ẋ - F) / √(2b)        (the wave that returns from the channel)

with the wave impedance b [N·s/m], a free parameter. The power into the channel at a port is
``ẋ·F = (u·u - v·v) / 2``. A channel that only delays the waves stores exactly the energy of
the waves in transit, ``∫ (u·u + v·v)/2 dt`` over the last delay, and never generates any,
whatever the delay: the loop stays passive. At low frequencies a channel of one-way delay T
feels like a spring of stiffness b/T (and a mass b T): a large b makes contact stiff and
free motion viscous, a small b the reverse.

A diagonal impedance (one b per axis) is as passive as a scalar one: each axis is its own
channel. Every function here takes ``b`` as one number or as one per axis.

Sign conventions (per axis; the same for 3-vectors, component by component):

* master port: ẋ_m is the master's velocity and F_m the force the master exerts *on* the
  channel (the channel pushes the master with ``-F_m``). The master sends u_m, receives v_m.
* slave port: ẋ_s is the slave's commanded velocity and F_s the force the slave exerts on the
  channel, the force it pushes its environment with (a slave pressing into a surface along -z
  has F_s < 0 along z). The slave receives u_s, sends v_s. The power leaving the channel
  into the slave is ``ẋ_s·F_s = (u_s·u_s - v_s·v_s) / 2``.

Each port has the causality of its side: the master gets a velocity and returns a force
(:func:`master_port`), the slave gets a force and returns a velocity command
(:func:`slave_port`, and :func:`slave_pd_port` for a PD-controlled slave).

Impedance matching at the slave (Niemeyer & Slotine): a damper of the wave impedance b in
parallel at the slave's port absorbs the incoming wave where the slave moves freely, so that
it is not reflected back to the master (with a 1 s round trip, a reflected wave comes back a
second later and the slave overshoots and rings with a period of twice the round trip).
With it the returning wave is the slave's force only, ``v_s = -F_s/√(2b)``; the operator
feels the damping b plus the delayed force. ``matching`` is that damper's value [N·s/m]
(0: none, b: matched).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError

__all__ = [
    "Impedance",
    "WaveFilter",
    "check_impedance",
    "master_port",
    "slave_pd_port",
    "slave_port",
    "wave_decode",
    "wave_encode",
    "wave_power",
]

FloatArray = npt.NDArray[np.float64]
Signal = float | FloatArray
Impedance = float | FloatArray
"""A wave impedance [N·s/m]: one for every axis, or one per axis (a diagonal matrix)."""


def check_impedance(b: Impedance) -> Impedance:
    """``b`` [N·s/m], one number or one per axis (a diagonal impedance), refused with
    :class:`ConfigError` unless every entry is finite and > 0. Returns a float or an array."""
    if isinstance(b, int | float) and not isinstance(b, bool):
        if math.isfinite(b) and b > 0:
            return float(b)
    else:
        values = np.array(b, dtype=float)  # a copy: the caller's array is not shared
        if values.ndim == 1 and values.size and np.isfinite(values).all() and (values > 0).all():
            values.flags.writeable = False
            return values
    raise ConfigError(f"wave impedance b must be finite numbers > 0 N·s/m, got {b!r}")


def _root(b: Impedance) -> Impedance:
    """√(2b), per axis."""
    if isinstance(b, float):
        return math.sqrt(2.0 * b)
    return np.sqrt(2.0 * b)


def wave_encode(b: Impedance, velocity: Signal, force: Signal) -> tuple[Signal, Signal]:
    """The waves (u, v) [√W] of a port with velocity [m/s] and force [N] (eq. (1) of the
    2004 paper): ``u = (b ẋ + F)/√(2b)``, ``v = (b ẋ - F)/√(2b)``."""
    b = check_impedance(b)
    r = _root(b)
    return (b * velocity + force) / r, (b * velocity - force) / r


def wave_decode(b: Impedance, u: Signal, v: Signal) -> tuple[Signal, Signal]:
    """The inverse of :func:`wave_encode`: velocity ``(u + v)/√(2b)`` [m/s] and force
    ``√(b/2) (u - v)`` [N]."""
    b = check_impedance(b)
    r = _root(b)
    return (u + v) / r, 0.5 * r * (u - v)


def wave_power(u: Signal, v: Signal) -> float:
    """The power into the channel at a port, ``(u·u - v·v)/2`` [W] (equal to ``ẋ·F``)."""
    uu = float(np.sum(np.multiply(u, u)))
    vv = float(np.sum(np.multiply(v, v)))
    return 0.5 * (uu - vv)


def master_port(b: Impedance, velocity: Signal, v_in: Signal) -> tuple[Signal, Signal]:
    """The master's port: force and outgoing wave from its velocity and the incoming wave.

    velocity: ẋ_m [m/s]; v_in: the wave received from the slave, v_m [√W].
    Returns (F_m [N], u_m [√W]): ``F_m = b ẋ_m - √(2b) v_m`` (the force the master exerts on
    the channel; display ``-F_m``) and ``u_m = √(2b) ẋ_m - v_m`` (eq. (1) solved for the
    master's causality).
    """
    b = check_impedance(b)
    r = _root(b)
    return b * velocity - r * v_in, r * velocity - v_in


def slave_port(b: Impedance, u_in: Signal, force: Signal, matching: Impedance = 0.0) -> tuple[Signal, Signal]:
    """The slave's port: velocity command and returning wave from the incoming wave and the
    slave's force.

    u_in: the wave received from the master, u_s [√W]; force: F_s [N] (the force the slave
    exerts on the channel, see the module docstring); matching: the parallel damper b_m
    [N·s/m] (0 or b, see the module docstring). With the port force ``F_s + b_m ẋ_s``, eq. (1)
    gives ``ẋ_s = (√(2b) u_s - F_s) / (b + b_m)`` [m/s] and
    ``v_s = (b ẋ_s - F_s - b_m ẋ_s) / √(2b)`` [√W].
    """
    b = check_impedance(b)
    r = _root(b)
    velocity = (r * u_in - force) / (b + matching)
    return velocity, ((b - matching) * velocity - force) / r


def slave_pd_port(
    b: Impedance,
    u_in: Signal,
    stiffness: float,
    damping: float,
    position_error: Signal,
    velocity: Signal,
    matching: Impedance = 0.0,
) -> tuple[Signal, Signal, Signal]:
    """:func:`slave_port` for a slave whose force is its PD controller's,
    ``F_s = K e + B (ẋ_sd - ẋ)``, which itself depends on the velocity command ẋ_sd.

    u_in: u_s [√W]; stiffness K [N/m], damping B [N·s/m]; position_error: e = x_sd - x [m]
    (command minus measured); velocity: the measured velocity ẋ [m/s]; matching: b_m [N·s/m].
    Solving the two equations together (no one-tick algebraic-loop delay)::

        ẋ_sd = (√(2b) u_s - K e + B ẋ) / (b + b_m + B)

    Returns (ẋ_sd [m/s], F_s [N], v_s [√W]).
    """
    b = check_impedance(b)
    r = _root(b)
    command = (r * u_in - stiffness * position_error + damping * velocity) / (b + matching + damping)
    force = stiffness * position_error + damping * (command - velocity)
    return command, force, ((b - matching) * command - force) / r


class WaveFilter:
    """A first-order low-pass filter of a received wave variable (changes its state in place).

    Niemeyer & Slotine (2004) filter the waves, not the forces or velocities: a filter whose
    gain never exceeds 1 (``|H(e^{jωh})| <= 1``) cannot add energy to a wave, so the channel
    stays passive, while it stops high-frequency waves (reflections, a slave's inertia echoed
    back) from bouncing between the sides. Here ``y[n] = y[n-1] + α (x[n] - y[n-1])`` with
    ``α = 1 - exp(-2π f_c h)``, whose gain is at most 1 at every frequency.

    cutoff: f_c [Hz] (0 or less: no filtering, y = x); dt: the sample interval h [s];
    size: the wave's length.
    """

    def __init__(self, cutoff: float, dt: float, size: int = 3) -> None:
        if not (math.isfinite(cutoff) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"cutoff [Hz] and dt [s] must be finite, dt > 0; got {cutoff!r}, {dt!r}")
        self.alpha = 1.0 if cutoff <= 0 else 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
        self.value = np.zeros(size)

    def step_inplace(self, x: Signal) -> FloatArray:
        """Filter the next sample ``x``; return the output (the new state)."""
        self.value = self.value + self.alpha * (np.asarray(x, dtype=np.float64) - self.value)
        return self.value
