"""Joint-space dynamics of the PHANToM Premium 1.5: ``M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ``.

The model is the closed form of Cavusoglu, Feygin and Tendick, "A critical study of the
mechanical and electrical properties of the PHANToM haptic interface and improvements for
high performance control", Presence 11(6), 2002 (the model the space-pod paper takes from
Abbott's thesis, its ref. [16]). Joint angles follow that paper (see
:mod:`lagless.systems.space.phantom.robot`): q1 base yaw, q2 upper-arm elevation, q3 forearm angle from
the downward vertical. The arm is five rigid bodies: a (forearm, length l2), c (the
parallelogram's lower link, parallel to the upper arm, hung at l3 below the shoulder), be
(upper arm with its drum), df (the q3 drive link with its drum and counterweight) and the
base (yaw only). From the published M(q):

    M11 = A0 + A2 cos 2q2 + A3 cos 2q3 + B cos q2 sin q3,   M12 = M13 = 0
    M22 = I_be,xx + I_c,xx + l1² (m_a + m_c / 4)
    M33 = I_a,xx + I_df,xx + m_a l2² / 4 + m_c l3²
    M23 = -(B / 2) sin(q2 - q3),   B = l1 (l2 m_a + l3 m_c)

C is derived here from M by Christoffel symbols (so Ṁ - 2C is skew and the free arm keeps
its energy), not transcribed; G = ∂V/∂q of the published potential (G2 ∝ cos q2 with the be
centre of mass at l5 along the upper arm, G3 ∝ sin q3 with the df one at l6 behind the q3
axis). Added to the published model, each commented where it is used: the motors' rotor
inertia reflected through the capstans, an optional point mass at the tip, Coulomb and
viscous joint friction, and joint limits as hard stops.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.errors import ConfigError
from lagless.systems.space.phantom import kernels as kernels
from lagless.systems.space.phantom.params import PhantomParams, vec3

__all__ = ["PhantomDynamics", "PhantomParams"]

FloatArray = npt.NDArray[np.float64]
MAX_RATE = 1000.0  # [rad/s]: a step ending faster than this is refused (motors' no-load ~45 rad/s)


def _coefficients(p: PhantomParams) -> FloatArray:
    """The constants of M, C, G and F, packed as :mod:`~lagless.systems.space.phantom.kernels` reads
    them (indices ``A0`` ... ``BV``), computed once from the parameters."""
    ma, mc, l1, l2, l3 = p.m_a, p.m_c, p.l1, p.l2, p.l3
    yaw_sum = p.i_a_yy + p.i_a_zz + p.i_be_yy + p.i_be_zz + p.i_c_yy + p.i_c_zz + p.i_df_yy + p.i_df_zz
    a0 = yaw_sum / 2 + p.i_base_yy + ma * (l1**2 / 2 + l2**2 / 8) + mc * (l1**2 / 8 + l3**2 / 2)
    a0 += p.rotor(1)  # addition: reflected rotor inertia (not in Cavusoglu's M)
    a2 = (p.i_be_yy - p.i_be_zz + p.i_c_yy - p.i_c_zz) / 2 + l1**2 * (4 * ma + mc) / 8
    a3 = (p.i_a_yy - p.i_a_zz + p.i_df_yy - p.i_df_zz) / 2 - (ma * l2**2 + 4 * mc * l3**2) / 8
    b = l1 * (l2 * ma + l3 * mc)
    g2 = p.gravity * (l1 * ma + l1 * mc / 2 + p.l5 * p.m_be)  # G2 = g2 cos q2
    g3 = p.gravity * (l2 * ma / 2 + l3 * mc - p.l6 * p.m_df)  # G3 = g3 sin q3
    # addition: a point mass m_t at the tip adds m_t r² to M11 (r the horizontal reach),
    # m_t l1², m_t l2² to M22, M33, m_t l1 l2 to B / 2, and its weight to G
    mt = p.tip_mass
    a0 += mt * (l1**2 + l2**2) / 2
    a2 += mt * l1**2 / 2
    a3 -= mt * l2**2 / 2
    b += 2 * mt * l1 * l2
    g2 += p.gravity * mt * l1
    g3 += p.gravity * mt * l2
    m22, m33, k = p.planar_inertia()
    packed = (
        a0,
        a2,
        a3,
        b,
        g2,
        g3,
        m22,
        m33,
        k,
        p.coulomb1,
        p.coulomb2,
        p.coulomb3,
        p.coulomb_speed,
        p.viscous,
    )
    return np.array(packed, dtype=float)


class PhantomDynamics:
    """The arm's state (q [rad], q̇ [rad/s]) and its equations of motion.

    The methods that take ``q``/``qdot`` are pure; :meth:`step_inplace` advances the held
    state. The arithmetic is in :mod:`~lagless.systems.space.phantom.kernels` (compiled): a step
    costs a few microseconds.
    """

    def __init__(self, params: PhantomParams | None = None, q: npt.ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self.params = params if params is not None else PhantomParams()
        self.constants = _coefficients(self.params)
        """M, C, G and F's constants, packed for the kernels."""
        self.limits = self.params.packed_limits()
        """The joint limits, packed for the kernels."""
        self._q = np.zeros(3)
        self._qdot = np.zeros(3)
        self.reset(q)

    @property
    def q(self) -> FloatArray:
        """The joint angles (3,) [rad] (the held array, updated in place by each step)."""
        return self._q

    @q.setter
    def q(self, value: npt.ArrayLike) -> None:
        self._q = np.array(vec3(value, "q [rad]"))

    @property
    def qdot(self) -> FloatArray:
        """The joint rates (3,) [rad/s] (the held array, updated in place by each step)."""
        return self._qdot

    @qdot.setter
    def qdot(self, value: npt.ArrayLike) -> None:
        self._qdot = np.array(vec3(value, "qdot [rad/s]"))

    def reset(self, q: npt.ArrayLike, qdot: npt.ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Put the arm at ``q`` (3,) [rad] (clamped into the joint limits) with ``qdot`` (3,) [rad/s]."""
        qa, va = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        if qa.shape != (3,) or va.shape != (3,) or not (np.isfinite(qa).all() and np.isfinite(va).all()):
            raise ConfigError(f"q [rad] and qdot [rad/s] must be 3 finite numbers each, got {q!r}, {qdot!r}")
        self._q, self._qdot = qa.copy(), va.copy()
        self._hard_stops()

    def mass_matrix(self, q: npt.ArrayLike) -> FloatArray:
        """M(q) (3, 3) [kg·m²], symmetric positive definite."""
        _, q2, q3 = vec3(q, "q [rad]")
        c = self.constants
        m11, m23 = kernels.m11(c, q2, q3), -c[kernels.K] * math.sin(q2 - q3)
        return np.array(((m11, 0.0, 0.0), (0.0, c[kernels.M22], m23), (0.0, m23, c[kernels.M33])))

    def bias(self, q: npt.ArrayLike, qdot: npt.ArrayLike) -> FloatArray:
        """C(q, q̇) q̇ (3,) [N·m], Coriolis and centrifugal torques (Christoffel symbols of M)."""
        _, q2, q3 = vec3(q, "q [rad]")
        w1, w2, w3 = vec3(qdot, "qdot [rad/s]")
        return np.array(kernels.bias(self.constants, q2, q3, w1, w2, w3))

    def gravity(self, q: npt.ArrayLike) -> FloatArray:
        """G(q) = ∂V/∂q (3,) [N·m]: the torque the motors must give to hold the arm still."""
        _, q2, q3 = vec3(q, "q [rad]")
        c = self.constants
        return np.array((0.0, c[kernels.G2] * math.cos(q2), c[kernels.G3] * math.sin(q3)))

    def friction(self, qdot: npt.ArrayLike) -> FloatArray:
        """Joint friction (3,) [N·m], opposing q̇: Coulomb smoothed by tanh, plus viscous.

        Simplification: no stiction; below ``coulomb_speed`` the friction falls to zero.
        """
        c = self.constants
        w = vec3(qdot, "qdot [rad/s]")
        coulomb = c[kernels.FC1 : kernels.FC3 + 1].tolist()
        vs, bv = float(c[kernels.VS]), float(c[kernels.BV])
        return np.array([fc * math.tanh(v / vs) + bv * v for fc, v in zip(coulomb, w, strict=True)])

    def energy(self, q: npt.ArrayLike, qdot: npt.ArrayLike) -> tuple[float, float]:
        """Kinetic energy ½ q̇ᵀ M q̇ and potential energy V(q), up to a constant, [J]."""
        w = np.asarray(qdot, dtype=float)
        _, q2, q3 = vec3(q, "q [rad]")
        kinetic = 0.5 * float(w @ self.mass_matrix(q) @ w)
        c = self.constants
        return kinetic, float(c[kernels.G2] * math.sin(q2) - c[kernels.G3] * math.cos(q3))

    def acceleration(self, q: npt.ArrayLike, qdot: npt.ArrayLike, tau: npt.ArrayLike) -> FloatArray:
        """q̈ (3,) [rad/s²] = M⁻¹ (τ - C q̇ - G - F) for joint torques ``tau`` (3,) [N·m]."""
        _, q2, q3 = vec3(q, "q [rad]")
        w1, w2, w3 = vec3(qdot, "qdot [rad/s]")
        t1, t2, t3 = vec3(tau, "tau [N·m]")
        return np.array(kernels.acceleration(self.constants, q2, q3, w1, w2, w3, t1, t2, t3))

    def step_inplace(self, dt: float, tau: npt.ArrayLike) -> None:
        """Advance the state by ``dt`` [s] under joint torques ``tau`` (3,) [N·m], held over the step.

        Classical RK4 on the smooth dynamics (:func:`~lagless.systems.space.phantom.kernels.rk4_step`),
        then the hard stops. A NaN or infinite torque is taken as zero torque; a step that would
        overflow or end faster than 1000 rad/s (absurd torques) stops the arm where it is
        instead; so the state never becomes NaN.
        """
        if not (0.0 < dt <= 0.01):
            raise ConfigError(f"dt [s] must be in (0, 0.01] (the tick is 0.001 s), got {dt!r}")
        t1, t2, t3 = vec3(tau, "tau [N·m]")
        try:
            kernels.rk4_step(self.constants, self._q, self._qdot, dt, t1, t2, t3, MAX_RATE)
        except (ValueError, OverflowError):  # interpreted (LAGLESS_JIT=0): an overflowing stage
            self._qdot[:] = 0.0
        self._hard_stops()

    def stop_inplace(self) -> None:
        """Zero the rates where the arm is, within its stops (a step's safe fallback)."""
        self._qdot[:] = 0.0
        self._hard_stops()

    def _hard_stops(self) -> None:
        """Clamp q into the joint limits (:meth:`PhantomParams.clamp`) and zero each joint rate
        that moves into the stop that clamped it: a perfectly plastic impact. Simplification:
        a kinematic projection, not a mass-weighted one (no impulse through M)."""
        kernels.hard_stops(self.limits, self._q, self._qdot)
