"""A haptic device model: a point mass with damping, force saturation and a workspace.

The device's handle moves under the operator's hand force and the device's motor force.
The motor force is saturated in magnitude (the device's peak force); the workspace is a
box whose walls are mechanical stops. Integration is semi-implicit Euler at the haptic
tick.

Presets (approximate figures from the vendors' data sheets; apparent masses and damping
are typical values, not measured):

============  =========  ===========  ================  =========================
preset        peak [N]   mass [kg]    workspace [m]     max stiffness [N/m]
============  =========  ===========  ================  =========================
``omni``      3.3        0.045        0.16 x 0.12 x 0.07  1260
``omega6``    12.0       0.20         0.16 x 0.16 x 0.11  14500
============  =========  ===========  ================  =========================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.jit import array3, kernel
from lagless.link.capabilities import Capabilities

__all__ = ["DEVICE_PRESETS", "DeviceParams", "HapticDevice", "device_preset", "device_step", "saturated"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DeviceParams:
    """A haptic device's physical limits.

    name: a readable name
    mass: apparent moving mass at the handle [kg]
    damping: viscous damping of the mechanism [N·s/m]
    max_force: peak force; the motor force is scaled down to this magnitude [N]
    workspace: half-extents of the box-shaped workspace around the device origin [m]
    max_stiffness: the highest stable virtual stiffness the device renders [N/m]
    """

    name: str
    mass: float
    damping: float
    max_force: float
    workspace: tuple[float, float, float]
    max_stiffness: float

    def __post_init__(self) -> None:
        if not self.mass > 0:
            raise ConfigError(f"device mass must be > 0 kg, got {self.mass}")
        if not self.damping >= 0:
            raise ConfigError(f"device damping must be >= 0 N·s/m, got {self.damping}")
        if not self.max_force > 0:
            raise ConfigError(f"device max_force must be > 0 N, got {self.max_force}")
        if len(self.workspace) != 3 or not all(w > 0 for w in self.workspace):
            raise ConfigError(f"device workspace must be three half-extents > 0 m, got {self.workspace}")
        if not self.max_stiffness > 0:
            raise ConfigError(f"device max_stiffness must be > 0 N/m, got {self.max_stiffness}")

    def capabilities(self, dof: int = 3) -> Capabilities:
        """What this device announces in a live session's Hello, with ``dof`` degrees of
        freedom (the device model is a translational point: 3)."""
        return Capabilities(dof, self.workspace, self.max_force, self.max_stiffness)


DEVICE_PRESETS: dict[str, DeviceParams] = {
    "omni": DeviceParams("PHANToM Omni", 0.045, 0.5, 3.3, (0.08, 0.06, 0.035), 1260.0),
    "omega6": DeviceParams("Omega.6", 0.20, 1.0, 12.0, (0.08, 0.08, 0.055), 14500.0),
}


def device_preset(name: str) -> DeviceParams:
    """The preset called ``name``; an unknown name is refused with the list of presets."""
    try:
        return DEVICE_PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown device {name!r}; presets: {', '.join(DEVICE_PRESETS)}") from None


class HapticDevice:
    """The state of a haptic device handle, integrated in place.

    position: handle position in the device frame [m]
    velocity: handle velocity [m/s]
    force: the motor force last applied to the handle, after saturation [N]
    enabled: the operator's deadman (a simulated operator always holds it; a person's
        device releases it, :class:`lagless.console.person.PersonLoop`)
    """

    def __init__(self, params: DeviceParams) -> None:
        self.params = params
        self.position = np.zeros(3)
        self.velocity = np.zeros(3)
        self.force = np.zeros(3)
        self.enabled = True
        self._constants = np.array((*params.workspace, params.damping, params.max_force), dtype=float)
        # the kernel's first call loads (or compiles) it: here, not on a paced loop's first tick
        device_step(self._constants, self.position, self.velocity, self.force, self.force, 1.0, 0.001)

    def saturate(self, force: np.ndarray) -> np.ndarray:
        """``force`` scaled down to the device's peak force; a non-finite force gives zero."""
        f0, f1, f2 = array3(force).tolist()
        return np.array(saturated(self.params.max_force, f0, f1, f2))

    def step_inplace(
        self, dt: float, hand_force: np.ndarray, motor_force: np.ndarray, hand_mass: float = 0.0
    ) -> None:
        """Advance the handle by ``dt`` [s].

        hand_force: force of the operator's hand on the handle [N]
        motor_force: the force the device is asked to display [N]; it is saturated
        hand_mass: mass of the hand moving rigidly with the handle [kg]
        """
        state = device_step(
            self._constants,
            array3(self.position),
            array3(self.velocity),
            array3(hand_force),
            array3(motor_force),
            self.params.mass + hand_mass,
            dt,
        )
        self.position, self.velocity, self.force = state[0:3], state[3:6], state[6:9]


@kernel
def saturated(peak: float, f0: float, f1: float, f2: float) -> tuple[float, float, float]:
    """The force (f0, f1, f2) [N] scaled down to magnitude ``peak`` [N] if it is larger, the
    direction kept; zero if it is not finite."""
    norm = math.hypot(math.hypot(f0, f1), f2)
    if not math.isfinite(norm):
        return 0.0, 0.0, 0.0
    if norm > peak:
        scale = peak / norm
        return f0 * scale, f1 * scale, f2 * scale
    return f0, f1, f2


@kernel
def device_step(
    constants: FloatArray,
    position: FloatArray,
    velocity: FloatArray,
    hand: FloatArray,
    motor: FloatArray,
    mass: float,
    dt: float,
) -> FloatArray:
    """One step of the handle [m, m/s] of ``mass`` [kg] (hand included) under the hand force
    and the motor force (3,) each [N], the latter saturated to the peak force (zero if not
    finite): semi-implicit Euler, v' = v (1 - dt b / m) + dt (F_hand + F_motor) / m,
    x' = x + dt v', then the workspace walls as hard stops (clamp, and the velocity into the
    wall killed). ``constants``: the workspace's half-extents (3) [m], the damping b [N·s/m]
    and the peak force [N]. Returns (x', v', the motor force applied) as one array (9,)."""
    out = np.empty(9)
    out[6], out[7], out[8] = saturated(constants[4], motor[0], motor[1], motor[2])
    gain = dt / mass
    keep = 1.0 - gain * constants[3]
    for axis in range(3):
        v = keep * velocity[axis] + gain * (hand[axis] + out[6 + axis])
        x = position[axis] + dt * v
        limit = constants[axis]
        if abs(x) > limit:
            x = math.copysign(limit, x)
            v = 0.0
        out[axis], out[3 + axis] = x, v
    return out
