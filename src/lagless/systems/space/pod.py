"""The air-bearing pod of the space paper (Sec. III-C.3): its parameters and the planar
nonlinear model of eq. (1).

State ``x = (x, y, θ, v_x', v_y', ω_z)`` (6,), SI: the pod's position in the world frame
[m], its yaw θ about the world's vertical axis [rad] (counter-clockwise, θ = 0 when the
body frame x'y' is aligned with the world frame xy), its velocity in the body frame
[m/s] and its yaw rate [rad/s]. Inputs: the force (F_x', F_y') in the body frame [N] and
the moment M_z about the vertical axis [N·m].

Reading of eq. (1). As printed, the position rate is ``R(θ)ᵀ v'`` and the floor-tilt term
``− R(θ) a`` with ``R(θ) = [[cos θ, −sin θ], [sin θ, cos θ]]``, while the body-frame
acceleration carries ``(v_y' ω_z, −v_x' ω_z)`` and θ̇ = ω_z. Those two rotations are
consistent with each other (a body frame at −θ), but not with the Coriolis terms and
θ̇ = ω_z: with them a force-free spinning pod's world velocity turns at −2 ω_z, so it
circles instead of moving on a straight line. The physically right model of a rigid body
in the plane, with the Coriolis terms and θ̇ = ω_z as printed, is

    ṗ = R(θ) v',   v̇' = F'/m + (v_y' ω_z, −v_x' ω_z) + R(θ)ᵀ a,   ω̇_z = M_z / I_zz,

where ``a = (a_x, a_y)`` is the constant world-frame acceleration the uneven floor gives
the pod ("an uneven floor caused the pod to accelerate. The acceleration was modeled as
a_x, a_y"), seen in the body frame. Both rotations are transposed, and the sign of the
tilt term is + (the printed − would accelerate the pod against (a_x, a_y) even at θ = 0).
That reading is the default (``convention="physical"``); ``convention="printed"`` keeps
eq. (1) literally as printed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError

__all__ = ["POD_CONVENTIONS", "POD_STATE", "PodParams", "free_pod_dynamics", "pod_dynamics"]

FloatArray = npt.NDArray[np.float64]

POD_STATE = ("x", "y", "theta", "vx_body", "vy_body", "omega_z")
"""The pod state's components, in order [m, m, rad, m/s, m/s, rad/s]."""
POD_CONVENTIONS = ("physical", "printed")
"""The readings of eq. (1)'s rotations: see the module docstring."""

_CM_S2 = 1e-2  # [m/s²] per [cm/s²]: the paper gives the tilt in cm/s², converted to SI here, once


@dataclasses.dataclass(frozen=True)
class PodParams:
    """The pod's parameters, Sec. III-C.3 of the space paper (defaults as there)."""

    mass: float = param(1.3, "kg", "pod mass m, eq. (1)", low=1e-3, high=1e4)
    izz: float = param(0.0026, "kg·m²", "moment of inertia I_zz about the vertical axis", low=1e-7, high=1e4)
    ax: float = param(
        -0.035 * _CM_S2,
        "m/s²",
        "floor-tilt acceleration a_x, world frame (-0.035 cm/s²)",
        low=-10.0,
        high=10.0,
    )
    ay: float = param(
        0.06 * _CM_S2, "m/s²", "floor-tilt acceleration a_y, world frame (0.06 cm/s²)", low=-10.0, high=10.0
    )
    convention: str = param(
        "physical",
        "-",
        "reading of eq. (1)'s rotations: physical (R(θ)v', R(θ)ᵀa) or printed (R(θ)ᵀv', −R(θ)a)",
        choices=POD_CONVENTIONS,
    )

    def __post_init__(self) -> None:
        check(self)


def _force(force: npt.ArrayLike | None) -> tuple[float, float]:
    if force is None:
        return 0.0, 0.0
    values = np.asarray(force, dtype=np.float64)
    if values.shape != (2,):
        raise ConfigError(
            f"force must be the 2 body-frame components (F_x', F_y') [N], got shape {values.shape}"
        )
    fx, fy = values.tolist()
    return fx, fy


def pod_dynamics(
    x: npt.ArrayLike, params: PodParams, force: npt.ArrayLike | None = None, moment: float = 0.0
) -> FloatArray:
    """The state's time derivative dx/dt (6,) of eq. (1), space paper.

    x: the state (x, y, θ, v_x', v_y', ω_z) [m, m, rad, m/s, m/s, rad/s]
    force: (F_x', F_y') in the body frame [N]; None is no force
    moment: M_z about the vertical axis [N·m]
    Returns (ẋ, ẏ, θ̇, v̇_x', v̇_y', ω̇_z) [m/s, m/s, rad/s, m/s², m/s², rad/s²], with the
    rotations read as ``params.convention`` says (module docstring).
    """
    values = np.asarray(x, dtype=np.float64)
    if values.shape != (6,):
        raise ConfigError(f"pod state must be (x, y, θ, v_x', v_y', ω_z), 6 values, got shape {values.shape}")
    _, _, theta, vx, vy, wz = values.tolist()
    fx, fy = _force(force)
    c, s = math.cos(theta), math.sin(theta)
    ax, ay = params.ax, params.ay
    if params.convention == "printed":
        # eq. (1), space paper, literally: position rate R(θ)ᵀ v', tilt term − R(θ) a
        xdot, ydot = c * vx + s * vy, -s * vx + c * vy
        tilt_x, tilt_y = -(c * ax - s * ay), -(s * ax + c * ay)
    else:
        # eq. (1), space paper, physical reading: position rate R(θ) v', tilt term + R(θ)ᵀ a
        xdot, ydot = c * vx - s * vy, s * vx + c * vy
        tilt_x, tilt_y = c * ax + s * ay, -s * ax + c * ay
    return np.array(
        (
            xdot,
            ydot,
            wz,  # θ̇_z = ω_z
            fx / params.mass + vy * wz + tilt_x,  # v̇_x' = F_x'/m + v_y' ω_z + tilt
            fy / params.mass - vx * wz + tilt_y,  # v̇_y' = F_y'/m − v_x' ω_z + tilt
            moment / params.izz,  # ω̇_z = M_z / I_zz
        )
    )


def free_pod_dynamics(states: FloatArray, params: PodParams) -> FloatArray:
    """:func:`pod_dynamics` with no force and no moment for many states at once: ``states``
    (N, 6) as there, the derivatives (N, 6) in the same units.

    The same terms in the same order as :func:`pod_dynamics`, on columns (numpy's sine and
    cosine may differ from :mod:`math`'s in the last bit); the unscented Kalman filter
    propagates its sigma points with it, all in one pass.
    """
    theta, vx, vy, wz = states[:, 2], states[:, 3], states[:, 4], states[:, 5]
    c, s = np.cos(theta), np.sin(theta)
    ax, ay = params.ax, params.ay
    out = np.empty_like(states)
    if params.convention == "printed":
        out[:, 0] = c * vx + s * vy
        out[:, 1] = -s * vx + c * vy
        tilt_x, tilt_y = -(c * ax - s * ay), -(s * ax + c * ay)
    else:
        out[:, 0] = c * vx - s * vy
        out[:, 1] = s * vx + c * vy
        tilt_x, tilt_y = c * ax + s * ay, -s * ax + c * ay
    out[:, 2] = wz
    out[:, 3] = vy * wz + tilt_x
    out[:, 4] = -vx * wz + tilt_y
    out[:, 5] = 0.0
    return out
