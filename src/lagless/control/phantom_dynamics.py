"""Joint-space dynamics of the PHANToM Premium 1.5: ``M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ``.

The model is the closed form of Cavusoglu, Feygin and Tendick, "A critical study of the
mechanical and electrical properties of the PHANToM haptic interface and improvements for
high performance control", Presence 11(6), 2002 (the model the space-pod paper takes from
Abbott's thesis, its ref. [16]). Joint angles follow that paper (see
:mod:`lagless.control.phantom`): q1 base yaw, q2 upper-arm elevation, q3 forearm angle from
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

from lagless.control.phantom_params import PhantomParams, vec3
from lagless.errors import ConfigError

__all__ = ["PhantomDynamics", "PhantomParams"]

FloatArray = npt.NDArray[np.float64]
_MAX_RATE = 1000.0  # [rad/s]: a step ending faster than this is refused (motors' no-load ~45 rad/s)


class _Coefficients:
    """The constants of M, C and G, computed once from the parameters."""

    def __init__(self, p: PhantomParams) -> None:
        ma, mc, l1, l2, l3 = p.m_a, p.m_c, p.l1, p.l2, p.l3
        yaw_sum = p.i_a_yy + p.i_a_zz + p.i_be_yy + p.i_be_zz + p.i_c_yy + p.i_c_zz + p.i_df_yy + p.i_df_zz
        self.a0 = yaw_sum / 2 + p.i_base_yy + ma * (l1**2 / 2 + l2**2 / 8) + mc * (l1**2 / 8 + l3**2 / 2)
        self.a0 += p.rotor(1)  # addition: reflected rotor inertia (not in Cavusoglu's M)
        self.a2 = (p.i_be_yy - p.i_be_zz + p.i_c_yy - p.i_c_zz) / 2 + l1**2 * (4 * ma + mc) / 8
        self.a3 = (p.i_a_yy - p.i_a_zz + p.i_df_yy - p.i_df_zz) / 2 - (ma * l2**2 + 4 * mc * l3**2) / 8
        self.b = l1 * (l2 * ma + l3 * mc)
        self.g2 = p.gravity * (l1 * ma + l1 * mc / 2 + p.l5 * p.m_be)  # G2 = g2 cos q2
        self.g3 = p.gravity * (l2 * ma / 2 + l3 * mc - p.l6 * p.m_df)  # G3 = g3 sin q3
        # addition: a point mass m_t at the tip adds m_t r² to M11 (r the horizontal reach),
        # m_t l1², m_t l2² to M22, M33, m_t l1 l2 to B / 2, and its weight to G
        mt = p.tip_mass
        self.a0 += mt * (l1**2 + l2**2) / 2
        self.a2 += mt * l1**2 / 2
        self.a3 -= mt * l2**2 / 2
        self.b += 2 * mt * l1 * l2
        self.g2 += p.gravity * mt * l1
        self.g3 += p.gravity * mt * l2
        self.m22, self.m33, self.k = p.planar_inertia()
        self.fc = (p.coulomb1, p.coulomb2, p.coulomb3)
        self.vs = p.coulomb_speed
        self.bv = p.viscous


class PhantomDynamics:
    """The arm's state (q [rad], q̇ [rad/s]) and its equations of motion.

    The methods that take ``q``/``qdot`` are pure; :meth:`step_inplace` advances the held
    state. A call costs tens of microseconds (plain float arithmetic, the 1 + 2x2 block
    structure of M solved in closed form).
    """

    def __init__(self, params: PhantomParams | None = None, q: npt.ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self.params = params if params is not None else PhantomParams()
        self._c = _Coefficients(self.params)
        self.q = np.zeros(3)
        self.qdot = np.zeros(3)
        self.reset(q)

    def reset(self, q: npt.ArrayLike, qdot: npt.ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Put the arm at ``q`` (3,) [rad] (clamped into the joint limits) with ``qdot`` (3,) [rad/s]."""
        qa, va = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        if qa.shape != (3,) or va.shape != (3,) or not (np.isfinite(qa).all() and np.isfinite(va).all()):
            raise ConfigError(f"q [rad] and qdot [rad/s] must be 3 finite numbers each, got {q!r}, {qdot!r}")
        self.q, self.qdot = qa.copy(), va.copy()
        self._hard_stops()

    def mass_matrix(self, q: npt.ArrayLike) -> FloatArray:
        """M(q) (3, 3) [kg·m²], symmetric positive definite."""
        _, q2, q3 = vec3(q, "q [rad]")
        c = self._c
        m11, m23 = self._m11(q2, q3), -c.k * math.sin(q2 - q3)
        return np.array(((m11, 0.0, 0.0), (0.0, c.m22, m23), (0.0, m23, c.m33)))

    def _m11(self, q2: float, q3: float) -> float:
        c = self._c
        return c.a0 + c.a2 * math.cos(2 * q2) + c.a3 * math.cos(2 * q3) + c.b * math.cos(q2) * math.sin(q3)

    def bias(self, q: npt.ArrayLike, qdot: npt.ArrayLike) -> FloatArray:
        """C(q, q̇) q̇ (3,) [N·m], Coriolis and centrifugal torques (Christoffel symbols of M)."""
        _, q2, q3 = vec3(q, "q [rad]")
        w1, w2, w3 = vec3(qdot, "qdot [rad/s]")
        return np.array(self._bias(q2, q3, w1, w2, w3))

    def _bias(self, q2: float, q3: float, w1: float, w2: float, w3: float) -> tuple[float, float, float]:
        c = self._c
        d2 = -2 * c.a2 * math.sin(2 * q2) - c.b * math.sin(q2) * math.sin(q3)  # ∂M11/∂q2
        d3 = -2 * c.a3 * math.sin(2 * q3) + c.b * math.cos(q2) * math.cos(q3)  # ∂M11/∂q3
        kc = c.k * math.cos(q2 - q3)  # ∂M23/∂q3 = -∂M23/∂q2
        return (
            (d2 * w2 + d3 * w3) * w1,
            -0.5 * d2 * w1 * w1 + kc * w3 * w3,
            -0.5 * d3 * w1 * w1 - kc * w2 * w2,
        )

    def gravity(self, q: npt.ArrayLike) -> FloatArray:
        """G(q) = ∂V/∂q (3,) [N·m]: the torque the motors must give to hold the arm still."""
        _, q2, q3 = vec3(q, "q [rad]")
        return np.array((0.0, self._c.g2 * math.cos(q2), self._c.g3 * math.sin(q3)))

    def friction(self, qdot: npt.ArrayLike) -> FloatArray:
        """Joint friction (3,) [N·m], opposing q̇: Coulomb smoothed by tanh, plus viscous.

        Simplification: no stiction; below ``coulomb_speed`` the friction falls to zero.
        """
        c = self._c
        w = vec3(qdot, "qdot [rad/s]")
        return np.array([fc * math.tanh(v / c.vs) + c.bv * v for fc, v in zip(c.fc, w, strict=True)])

    def energy(self, q: npt.ArrayLike, qdot: npt.ArrayLike) -> tuple[float, float]:
        """Kinetic energy ½ q̇ᵀ M q̇ and potential energy V(q), up to a constant, [J]."""
        w = np.asarray(qdot, dtype=float)
        _, q2, q3 = vec3(q, "q [rad]")
        kinetic = 0.5 * float(w @ self.mass_matrix(q) @ w)
        return kinetic, self._c.g2 * math.sin(q2) - self._c.g3 * math.cos(q3)

    def acceleration(self, q: npt.ArrayLike, qdot: npt.ArrayLike, tau: npt.ArrayLike) -> FloatArray:
        """q̈ (3,) [rad/s²] = M⁻¹ (τ - C q̇ - G - F) for joint torques ``tau`` (3,) [N·m]."""
        _, q2, q3 = vec3(q, "q [rad]")
        w1, w2, w3 = vec3(qdot, "qdot [rad/s]")
        t1, t2, t3 = vec3(tau, "tau [N·m]")
        return np.array(self._accel(q2, q3, w1, w2, w3, t1, t2, t3))

    def _accel(
        self, q2: float, q3: float, w1: float, w2: float, w3: float, t1: float, t2: float, t3: float
    ) -> tuple[float, float, float]:
        c = self._c
        h1, h2, h3 = self._bias(q2, q3, w1, w2, w3)
        vs = c.vs
        r1 = t1 - h1 - c.fc[0] * math.tanh(w1 / vs) - c.bv * w1
        r2 = t2 - h2 - c.g2 * math.cos(q2) - c.fc[1] * math.tanh(w2 / vs) - c.bv * w2
        r3 = t3 - h3 - c.g3 * math.sin(q3) - c.fc[2] * math.tanh(w3 / vs) - c.bv * w3
        m11, m23 = self._m11(q2, q3), -c.k * math.sin(q2 - q3)
        det = c.m22 * c.m33 - m23 * m23  # > 0: checked by PhantomParams
        return r1 / m11, (c.m33 * r2 - m23 * r3) / det, (c.m22 * r3 - m23 * r2) / det

    def _deriv(self, x: tuple[float, ...], t1: float, t2: float, t3: float) -> tuple[float, ...]:
        """d/dt of the state x = (q1, q2, q3, q̇1, q̇2, q̇3)."""
        return (x[3], x[4], x[5], *self._accel(x[1], x[2], x[3], x[4], x[5], t1, t2, t3))

    def step_inplace(self, dt: float, tau: npt.ArrayLike) -> None:
        """Advance the state by ``dt`` [s] under joint torques ``tau`` (3,) [N·m], held over the step.

        Classical RK4 on the smooth dynamics, then the hard stops. A NaN or infinite torque is
        taken as zero torque; a step that would overflow or end faster than 1000 rad/s (absurd
        torques) stops the arm where it is instead; so the state never becomes NaN.
        """
        if not (0.0 < dt <= 0.01):
            raise ConfigError(f"dt [s] must be in (0, 0.01] (the tick is 0.001 s), got {dt!r}")
        t1, t2, t3 = vec3(tau, "tau [N·m]")
        if not math.isfinite(t1 + t2 + t3):
            t1 = t2 = t3 = 0.0
        q1, q2, q3 = self.q.tolist()
        w1, w2, w3 = self.qdot.tolist()
        h, h2 = dt / 2, dt / 6
        accel = self._accel
        try:  # classical RK4 on (q, q̇); the joint angle q1 enters no derivative
            a1 = accel(q2, q3, w1, w2, w3, t1, t2, t3)
            b1 = (w1 + h * a1[0], w2 + h * a1[1], w3 + h * a1[2])
            a2 = accel(q2 + h * w2, q3 + h * w3, *b1, t1, t2, t3)
            b2 = (w1 + h * a2[0], w2 + h * a2[1], w3 + h * a2[2])
            a3 = accel(q2 + h * b1[1], q3 + h * b1[2], *b2, t1, t2, t3)
            b3 = (w1 + dt * a3[0], w2 + dt * a3[1], w3 + dt * a3[2])
            a4 = accel(q2 + dt * b2[1], q3 + dt * b2[2], *b3, t1, t2, t3)
            new = [
                q1 + h2 * (w1 + 2 * b1[0] + 2 * b2[0] + b3[0]),
                q2 + h2 * (w2 + 2 * b1[1] + 2 * b2[1] + b3[1]),
                q3 + h2 * (w3 + 2 * b1[2] + 2 * b2[2] + b3[2]),
                w1 + h2 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0]),
                w2 + h2 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1]),
                w3 + h2 * (a1[2] + 2 * a2[2] + 2 * a3[2] + a4[2]),
            ]
        except (ValueError, OverflowError):  # a torque so large (~1e12 N·m) that a stage overflows
            new = [math.nan]
        if all(math.isfinite(v) for v in new) and max(abs(v) for v in new[3:]) < _MAX_RATE:
            self.q = np.array(new[:3])
            self.qdot = np.array(new[3:])
        else:  # safe fallback: stop where it is rather than go NaN
            self.qdot = np.zeros(3)
        self._hard_stops()

    def _hard_stops(self) -> None:
        """Clamp q into the joint limits (:meth:`PhantomParams.clamp`) and zero each joint rate
        that moves into the stop that clamped it: a perfectly plastic impact. Simplification:
        a kinematic projection, not a mass-weighted one (no impulse through M)."""
        before = self.q
        p = self.params
        q1, q2, q3 = before.tolist()
        if (
            -p.q1_limit <= q1 <= p.q1_limit
            and p.q2_min <= q2 <= p.q2_max
            and p.q3_min <= q3 <= p.q3_max
            and p.q23_min <= q2 - q3 <= p.q23_max
        ):
            return  # within the limits (most steps): clamping would change nothing
        after = p.clamp(before)
        if np.array_equal(after, before):
            return  # within the limits: nothing to stop
        self.q = after
        moved = after - before
        self.qdot[np.sign(moved) * np.sign(self.qdot) < 0] = 0.0  # the stops take the motion into them
