"""Physical parameters of the PHANToM Premium 1.5, its joint limits and their projection.

The parameters of :class:`lagless.systems.space.phantom.dynamics.PhantomDynamics` (the model of
Cavusoglu, Feygin and Tendick, Presence 11(6), 2002), each with its unit, range and source;
joint conventions as in :mod:`lagless.systems.space.phantom.robot`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.systems.space.phantom.kernels import clamp_joints

__all__ = ["PhantomParams"]

FloatArray = npt.NDArray[np.float64]
_DEG = math.pi / 180.0


def vec3(v: npt.ArrayLike, what: str) -> tuple[float, float, float]:
    """Three plain floats from ``v``, or :class:`ConfigError` naming ``what``."""
    if type(v) is np.ndarray and v.shape == (3,) and v.dtype == np.float64:  # the common case, fast
        a, b, c = v.tolist()
        return a, b, c
    if isinstance(v, tuple) and len(v) == 3:  # plain floats, fast
        a, b, c = v
        if type(a) is float and type(b) is float and type(c) is float:
            return a, b, c
    try:
        a, b, c = np.asarray(v, dtype=float).reshape(3).tolist()
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be 3 numbers, got {v!r}") from None
    return a, b, c


@dataclass(frozen=True)
class PhantomParams:
    """Physical parameters of the PHANToM Premium 1.5 (joint conventions: module docstring).

    Sources: lengths, masses and inertias (body axes: x along the joint-2/3 axes, y vertical
    and z along the arm in the home pose q = 0; inertias of be and df about the shoulder axis,
    of a and c about their centres of mass) are Cavusoglu et al. 2002's table, read from two
    public code transcriptions of it (one is github.com/mahilab/Phantom, matlab/cavusoglu.m;
    the paper itself could not be read here). Its lengths are l1 = 0.215 m, l2 = 0.170 m (the
    MAHI lab measured 0.2096 m and 0.1695 m on their Premium 1.5), not l1 = l2: they are kept
    with the inertias they belong to. Motor data: the Maxon RE 25 118743 datasheet. Capstan
    ratios and joint limits (same q2, q3 convention): measured on a Premium 1.5 by the MAHI
    lab (github.com/mahilab/Phantom, PhantomModel.hpp), not published in a paper. Friction is
    published in no source found: the Coulomb torque is estimated as the motor's no-load
    current x torque constant x capstan ratio (0.0263 A x 0.0234 N·m/A x ratio), the tanh
    speed is a choice, and viscous friction is 0 (current-driven motors, cable drive). The
    model has no gimbal or tool: ``tip_mass`` adds one as a point mass.
    """

    l1: float = param(0.215, "m", "upper-arm length, shoulder to elbow (Cavusoglu 2002)", low=0.05, high=1.0)
    l2: float = param(0.170, "m", "forearm length, elbow to tip (Cavusoglu 2002)", low=0.05, high=1.0)
    l3: float = param(0.0325, "m", "parallelogram drive-link length (Cavusoglu 2002)", low=0.0, high=0.2)
    l5: float = param(-0.0368, "m", "be centre of mass along the upper arm (Cavusoglu)", low=-0.2, high=0.2)
    l6: float = param(0.0527, "m", "df centre of mass behind the q3 axis (Cavusoglu)", low=-0.2, high=0.2)
    m_a: float = param(0.0202, "kg", "mass of body a, forearm (Cavusoglu 2002)", low=0.0, high=5.0)
    m_c: float = param(0.0249, "kg", "mass of body c, lower link (Cavusoglu 2002)", low=0.0, high=5.0)
    m_be: float = param(0.2359, "kg", "mass of body be, upper arm + drum (Cavusoglu 2002)", low=0.0, high=5.0)
    m_df: float = param(0.1906, "kg", "mass of body df, drive link + drum (Cavusoglu)", low=0.0, high=5.0)
    i_a_xx: float = param(0.4864e-4, "kg·m²", "inertia of a about x (Cavusoglu 2002)", low=0.0, high=0.1)
    i_a_yy: float = param(0.001843e-4, "kg·m²", "inertia of a about y (Cavusoglu 2002)", low=0.0, high=0.1)
    i_a_zz: float = param(0.4864e-4, "kg·m²", "inertia of a about z (Cavusoglu 2002)", low=0.0, high=0.1)
    i_c_xx: float = param(0.959e-4, "kg·m²", "inertia of c about x (Cavusoglu 2002)", low=0.0, high=0.1)
    i_c_yy: float = param(0.959e-4, "kg·m²", "inertia of c about y (Cavusoglu 2002)", low=0.0, high=0.1)
    i_c_zz: float = param(0.0051e-4, "kg·m²", "inertia of c about z (Cavusoglu 2002)", low=0.0, high=0.1)
    i_be_xx: float = param(11.09e-4, "kg·m²", "inertia of be about x (Cavusoglu 2002)", low=0.0, high=0.1)
    i_be_yy: float = param(10.06e-4, "kg·m²", "inertia of be about y (Cavusoglu 2002)", low=0.0, high=0.1)
    i_be_zz: float = param(0.591e-4, "kg·m²", "inertia of be about z (Cavusoglu 2002)", low=0.0, high=0.1)
    i_df_xx: float = param(7.11e-4, "kg·m²", "inertia of df about x (Cavusoglu 2002)", low=0.0, high=0.1)
    i_df_yy: float = param(0.629e-4, "kg·m²", "inertia of df about y (Cavusoglu 2002)", low=0.0, high=0.1)
    i_df_zz: float = param(6.246e-4, "kg·m²", "inertia of df about z (Cavusoglu 2002)", low=0.0, high=0.1)
    i_base_yy: float = param(
        11.87e-4, "kg·m²", "yaw inertia of the base (Cavusoglu 2002)", low=1e-7, high=0.1
    )
    tip_mass: float = param(0.0, "kg", "point mass at the end effector (tool, gripper)", low=0.0, high=2.0)
    gravity: float = param(9.81, "m/s^2", "gravitational acceleration, along -z", low=0.0, high=100.0)
    rotor_inertia: float = param(1.03e-6, "kg·m²", "motor rotor inertia (Maxon RE 25)", low=0.0, high=1e-3)
    ratio1: float = param(13.3, "-", "capstan ratio, joint 1 (MAHI lab)", low=1.0, high=100.0)
    ratio2: float = param(11.2, "-", "capstan ratio, joint 2 (MAHI lab)", low=1.0, high=100.0)
    ratio3: float = param(11.2, "-", "capstan ratio, joint 3 (MAHI lab)", low=1.0, high=100.0)
    coulomb1: float = param(0.0082, "N·m", "Coulomb friction, joint 1 (estimate)", low=0.0, high=1.0)
    coulomb2: float = param(0.0069, "N·m", "Coulomb friction, joint 2 (estimate)", low=0.0, high=1.0)
    coulomb3: float = param(0.0069, "N·m", "Coulomb friction, joint 3 (estimate)", low=0.0, high=1.0)
    coulomb_speed: float = param(0.01, "rad/s", "speed over which friction rises (tanh)", low=1e-4, high=1.0)
    viscous: float = param(
        0.0, "N·m·s/rad", "viscous friction, each joint (not published)", low=0.0, high=1.0
    )
    q1_limit: float = param(90 * _DEG, "rad", "base yaw hard stop, ±", low=0.0, high=math.pi)
    q2_min: float = param(-124 * _DEG, "rad", "upper-arm lower hard stop (MAHI lab)", low=-math.pi, high=0.0)
    q2_max: float = param(119 * _DEG, "rad", "upper-arm upper hard stop (MAHI lab)", low=0.0, high=math.pi)
    q3_min: float = param(-29 * _DEG, "rad", "forearm lower hard stop (MAHI lab)", low=-math.pi, high=0.0)
    q3_max: float = param(214 * _DEG, "rad", "forearm upper hard stop (MAHI lab)", low=0.0, high=4.0)
    q23_min: float = param(-55 * _DEG, "rad", "least q2 - q3, parallelogram (MAHI lab)", low=-1.5, high=0.0)
    q23_max: float = param(65 * _DEG, "rad", "most q2 - q3, parallelogram (MAHI lab)", low=0.0, high=1.5)

    def __post_init__(self) -> None:
        check(self)
        m22, m33, k = self.planar_inertia()
        if m22 * m33 - k * k <= 1e-14:
            raise ConfigError(
                "the masses and inertias give a mass matrix that is not positive definite: need "
                f"M22 M33 > (B/2)^2, got {m22:.4g} x {m33:.4g} <= {k:.4g}^2"
            )

    def planar_inertia(self) -> tuple[float, float, float]:
        """M22, M33 [kg·m²] (rotor inertia and tip mass included) and the M23 amplitude B / 2 [kg·m²]."""
        l1, l2, mt = self.l1, self.l2, self.tip_mass
        m22 = self.i_be_xx + self.i_c_xx + l1**2 * (self.m_a + self.m_c / 4 + mt) + self.rotor(2)
        m33 = self.i_a_xx + self.i_df_xx + l2**2 * (self.m_a / 4 + mt) + self.m_c * self.l3**2 + self.rotor(3)
        return m22, m33, l1 * (l2 * self.m_a + self.l3 * self.m_c) / 2 + mt * l1 * l2

    def clamp(self, q: npt.ArrayLike) -> FloatArray:
        """``q`` (3,) [rad] moved into the joint limits: each joint into its range, then q2 - q3
        into [q23_min, q23_max] by equal and opposite moves of q2 and q3 (what a joint cannot
        take within its range, the other takes). Always feasible for the declared ranges."""
        q1, q2, q3 = vec3(q, "q [rad]")
        return np.array(clamp_joints(self.packed_limits(), q1, q2, q3))

    def packed_limits(self) -> FloatArray:
        """The joint limits as the kernels read them (7,) [rad]: q1_limit, q2_min, q2_max,
        q3_min, q3_max, q23_min, q23_max."""
        return np.array(
            (self.q1_limit, self.q2_min, self.q2_max, self.q3_min, self.q3_max, self.q23_min, self.q23_max)
        )

    def joint_ranges(self) -> tuple[FloatArray, FloatArray]:
        """The lower and upper joint limits (3,) each [rad] (the parallelogram limit aside)."""
        return (
            np.array((-self.q1_limit, self.q2_min, self.q3_min)),
            np.array((self.q1_limit, self.q2_max, self.q3_max)),
        )

    def rotor(self, joint: int) -> float:
        """Rotor inertia reflected to ``joint`` (1, 2 or 3) through its capstan [kg·m²]."""
        ratio = (self.ratio1, self.ratio2, self.ratio3)[joint - 1]
        return self.rotor_inertia * ratio * ratio
