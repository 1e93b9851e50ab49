"""The virtual PHANToM's per-sample arithmetic as compiled kernels (:mod:`lagless.jit`).

The equations are those documented in :mod:`lagless.systems.space.phantom.dynamics` (M, C, G, F of
Cavusoglu et al. 2002), :mod:`lagless.systems.space.phantom.pid` (Sec. III-C.2's joint PID) and
:mod:`lagless.systems.space.phantom.robot` (kinematics); the classes there hold the parameters and the
state and call these functions. Everything here is plain float arithmetic on the packed
constants below, so numba compiles it; each kernel's interpreted self is ``.py_func``.

Packed constants (float64 arrays, built once by the classes):

- dynamics ``c``: indices :data:`A0` ... :data:`BV` (M11's coefficients, M22, M33, the M23
  amplitude, G's, Coulomb torques, the tanh speed, viscous friction);
- limits ``lim``: q1_limit, q2_min, q2_max, q3_min, q3_max, q23_min, q23_max [rad];
- PID ``g``: per joint j, ``g[7 j : 7 j + 7]`` = kp, ki, kd, reference gain, offset, torque
  limit, integral bound.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lagless.jit import kernel

FloatArray = npt.NDArray[np.float64]

A0, A2, A3, B, G2, G3, M22, M33, K, FC1, FC2, FC3, VS, BV = range(14)
N_DYNAMICS = 14
N_LIMITS = 7
N_PID = 21


@kernel
def m11(c: FloatArray, q2: float, q3: float) -> float:
    """M11(q) [kg·m²] = A0 + A2 cos 2q2 + A3 cos 2q3 + B cos q2 sin q3."""
    return float(
        c[A0] + c[A2] * math.cos(2 * q2) + c[A3] * math.cos(2 * q3) + c[B] * math.cos(q2) * math.sin(q3)
    )


@kernel
def bias(c: FloatArray, q2: float, q3: float, w1: float, w2: float, w3: float) -> tuple[float, float, float]:
    """C(q, q̇) q̇ (3 floats) [N·m] from the Christoffel symbols of M."""
    d2 = -2 * c[A2] * math.sin(2 * q2) - c[B] * math.sin(q2) * math.sin(q3)  # ∂M11/∂q2
    d3 = -2 * c[A3] * math.sin(2 * q3) + c[B] * math.cos(q2) * math.cos(q3)  # ∂M11/∂q3
    kc = c[K] * math.cos(q2 - q3)  # ∂M23/∂q3 = -∂M23/∂q2
    return (
        (d2 * w2 + d3 * w3) * w1,
        -0.5 * d2 * w1 * w1 + kc * w3 * w3,
        -0.5 * d3 * w1 * w1 - kc * w2 * w2,
    )


@kernel
def acceleration(
    c: FloatArray, q2: float, q3: float, w1: float, w2: float, w3: float, t1: float, t2: float, t3: float
) -> tuple[float, float, float]:
    """q̈ = M⁻¹ (τ - C q̇ - G - F) (3 floats) [rad/s²]; M's 1 + 2x2 blocks solved in closed form."""
    h1, h2, h3 = bias(c, q2, q3, w1, w2, w3)
    vs, bv = c[VS], c[BV]
    r1 = t1 - h1 - c[FC1] * math.tanh(w1 / vs) - bv * w1
    r2 = t2 - h2 - c[G2] * math.cos(q2) - c[FC2] * math.tanh(w2 / vs) - bv * w2
    r3 = t3 - h3 - c[G3] * math.sin(q3) - c[FC3] * math.tanh(w3 / vs) - bv * w3
    m23 = -c[K] * math.sin(q2 - q3)
    det = c[M22] * c[M33] - m23 * m23  # > 0: checked by PhantomParams
    return r1 / m11(c, q2, q3), (c[M33] * r2 - m23 * r3) / det, (c[M22] * r3 - m23 * r2) / det


@kernel
def rk4_step(
    c: FloatArray,
    q: FloatArray,
    qdot: FloatArray,
    dt: float,
    t1: float,
    t2: float,
    t3: float,
    max_rate: float,
) -> bool:
    """Advance ``q`` (3,) [rad], ``qdot`` (3,) [rad/s] in place by ``dt`` [s] under the held
    torques [N·m]: classical RK4 (q1 enters no derivative). A step that is not finite or ends
    faster than ``max_rate`` [rad/s] is not taken: the rates are zeroed, q kept (False)."""
    if not math.isfinite(t1 + t2 + t3):
        t1 = t2 = t3 = 0.0
    q1, q2, q3 = q[0], q[1], q[2]
    w1, w2, w3 = qdot[0], qdot[1], qdot[2]
    h, h6 = dt / 2, dt / 6
    a1 = acceleration(c, q2, q3, w1, w2, w3, t1, t2, t3)
    b1 = (w1 + h * a1[0], w2 + h * a1[1], w3 + h * a1[2])
    a2 = acceleration(c, q2 + h * w2, q3 + h * w3, b1[0], b1[1], b1[2], t1, t2, t3)
    b2 = (w1 + h * a2[0], w2 + h * a2[1], w3 + h * a2[2])
    a3 = acceleration(c, q2 + h * b1[1], q3 + h * b1[2], b2[0], b2[1], b2[2], t1, t2, t3)
    b3 = (w1 + dt * a3[0], w2 + dt * a3[1], w3 + dt * a3[2])
    a4 = acceleration(c, q2 + dt * b2[1], q3 + dt * b2[2], b3[0], b3[1], b3[2], t1, t2, t3)
    n1 = q1 + h6 * (w1 + 2 * b1[0] + 2 * b2[0] + b3[0])
    n2 = q2 + h6 * (w2 + 2 * b1[1] + 2 * b2[1] + b3[1])
    n3 = q3 + h6 * (w3 + 2 * b1[2] + 2 * b2[2] + b3[2])
    v1 = w1 + h6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
    v2 = w2 + h6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
    v3 = w3 + h6 * (a1[2] + 2 * a2[2] + 2 * a3[2] + a4[2])
    finite = math.isfinite(n1 + n2 + n3 + v1 + v2 + v3)
    if not (finite and abs(v1) < max_rate and abs(v2) < max_rate and abs(v3) < max_rate):
        qdot[0] = qdot[1] = qdot[2] = 0.0  # safe fallback: stop where it is rather than go NaN
        return False
    q[0], q[1], q[2] = n1, n2, n3
    qdot[0], qdot[1], qdot[2] = v1, v2, v3
    return True


@kernel
def clamp_joints(lim: FloatArray, q1: float, q2: float, q3: float) -> tuple[float, float, float]:
    """q moved into the joint limits: each joint into its range, then q2 - q3 into
    [q23_min, q23_max] by equal and opposite moves (:meth:`PhantomParams.clamp`)."""
    a1 = min(max(q1, -lim[0]), lim[0])
    a2 = min(max(q2, lim[1]), lim[2])
    a3 = min(max(q3, lim[3]), lim[4])
    lo, hi = lim[5], lim[6]
    d = a2 - a3  # q2 takes half of the excess ...
    a2 = min(max(a2 - 0.5 * (d - min(max(d, lo), hi)), lim[1]), lim[2])
    d = a2 - a3  # ... q3 the rest ...
    a3 = min(max(a3 + (d - min(max(d, lo), hi)), lim[3]), lim[4])
    d = a2 - a3  # ... and q2 what q3's range could not take
    a2 = min(max(a2 - (d - min(max(d, lo), hi)), lim[1]), lim[2])
    return a1, a2, a3


@kernel
def hard_stops(lim: FloatArray, q: FloatArray, qdot: FloatArray) -> None:
    """Clamp ``q`` into the limits in place and zero each rate that moves into the stop that
    clamped it (a perfectly plastic impact; a kinematic projection, not through M)."""
    q1, q2, q3 = q[0], q[1], q[2]
    if (
        -lim[0] <= q1 <= lim[0]
        and lim[1] <= q2 <= lim[2]
        and lim[3] <= q3 <= lim[4]
        and lim[5] <= q2 - q3 <= lim[6]
    ):
        return  # within the limits (most steps): clamping would change nothing
    after = clamp_joints(lim, q1, q2, q3)
    for j in range(3):
        moved = after[j] - q[j]
        if moved * qdot[j] < 0.0:  # moved against the motion: the stop took it
            qdot[j] = 0.0
        q[j] = after[j]


@kernel
def pid_torques(
    g: FloatArray,
    integral: FloatArray,
    dt: float,
    q: FloatArray,
    qdot: FloatArray,
    q_des: FloatArray,
    qdot_des: FloatArray,
) -> tuple[float, float, float]:
    """Joint torques [N·m] of the per-joint PID (``Kp e + Ki ∫e + Kd ė + offset``, clipped),
    its integral (3,) updated in place (clamped: anti-windup). A non-finite input leaves the
    integral and gives the clipped offsets."""
    total = 0.0
    for j in range(3):
        total += q[j] + qdot[j] + q_des[j] + qdot_des[j]
    tau = [0.0, 0.0, 0.0]
    if not math.isfinite(total):
        for j in range(3):
            offset, limit = g[7 * j + 4], g[7 * j + 5]
            tau[j] = min(max(offset, -limit), limit)
        return tau[0], tau[1], tau[2]
    for j in range(3):
        o = 7 * j  # kp, ki, kd, reference gain, offset, torque limit, integral bound
        ref, limit, i_max = g[o + 3], g[o + 5], g[o + 6]
        error = ref * q_des[j] - q[j]
        integral[j] = min(max(integral[j] + error * dt, -i_max), i_max)
        value = g[o] * error + g[o + 1] * integral[j] + g[o + 2] * (ref * qdot_des[j] - qdot[j]) + g[o + 4]
        tau[j] = min(max(value, -limit), limit)
    return tau[0], tau[1], tau[2]


@kernel
def tip_position(
    l1: float, l2: float, base: FloatArray, q1: float, q2: float, q3: float
) -> tuple[float, float, float]:
    """The end effector (3 floats) world [m]: r = l1 cos q2 + l2 sin q3, height l1 sin q2 - l2 cos q3."""
    r = l1 * math.cos(q2) + l2 * math.sin(q3)
    height = l1 * math.sin(q2) - l2 * math.cos(q3)
    return base[0] + r * math.cos(q1), base[1] + r * math.sin(q1), base[2] + height


@kernel
def jacobian(
    l1: float, l2: float, q1: float, q2: float, q3: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """∂p/∂q (3, 3) [m/rad] row by row (9 floats), with r = l1 cos q2 + l2 sin q3 the
    horizontal reach and ∂r/∂q2 = -l1 sin q2, ∂r/∂q3 = l2 cos q3."""
    c1, s1 = math.cos(q1), math.sin(q1)
    r = l1 * math.cos(q2) + l2 * math.sin(q3)
    a, b = -l1 * math.sin(q2), l2 * math.cos(q3)
    return (-r * s1, a * c1, b * c1, r * c1, a * s1, b * s1, 0.0, l1 * math.cos(q2), l2 * math.sin(q3))


@kernel
def tip_velocity(
    l1: float, l2: float, q1: float, q2: float, q3: float, w1: float, w2: float, w3: float
) -> tuple[float, float, float]:
    """J(q) q̇ (3 floats) world [m/s]."""
    j00, j01, j02, j10, j11, j12, _, j21, j22 = jacobian(l1, l2, q1, q2, q3)
    return j00 * w1 + j01 * w2 + j02 * w3, j10 * w1 + j11 * w2 + j12 * w3, j21 * w2 + j22 * w3


@kernel
def joint_torques(
    l1: float, l2: float, q1: float, q2: float, q3: float, fx: float, fy: float, fz: float
) -> tuple[float, float, float]:
    """Jᵀ(q) F (3 floats) [N·m] for a force F [N] on the end effector."""
    j00, j01, j02, j10, j11, j12, _, j21, j22 = jacobian(l1, l2, q1, q2, q3)
    return j00 * fx + j10 * fy, j01 * fx + j11 * fy + j21 * fz, j02 * fx + j12 * fy + j22 * fz


@kernel
def inverse(
    l1: float,
    l2: float,
    base: FloatArray,
    near: float,
    far: float,
    px: float,
    py: float,
    pz: float,
    q1_ref: float,
    clamp: bool,
) -> tuple[bool, float, float, float]:
    """(reached, q1, q2, q3) [rad] putting the end effector at (px, py, pz) world [m], on the
    PHANToM's elbow branch; ``reached`` is False for a point outside [near, far] [m] of the
    shoulder unless ``clamp`` moves it radially onto the nearest bound (never for a non-finite
    distance)."""
    dx, dy, dz = px - base[0], py - base[1], pz - base[2]
    r = math.hypot(dx, dy)
    q1 = math.atan2(dy, dx) if r > 1e-12 else q1_ref
    dist = math.hypot(r, dz)
    if not (near - 1e-9 <= dist <= far + 1e-9):
        if not clamp or not math.isfinite(dist):
            return False, 0.0, 0.0, 0.0
        bound = near if dist < near else far
        if dist > 0:
            r, dz = r * bound / dist, dz * bound / dist
        else:
            r, dz = bound, 0.0
        dist = bound
    cos_elbow = (dist * dist - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    elbow = math.acos(min(1.0, max(-1.0, cos_elbow)))
    q2 = math.atan2(dz, r) + math.atan2(l2 * math.sin(elbow), l1 + l2 * math.cos(elbow))
    return True, q1, q2, q2 - elbow + math.pi / 2


@kernel
def robot_step(
    c: FloatArray,
    lim: FloatArray,
    g: FloatArray,
    l1: float,
    l2: float,
    q: FloatArray,
    qdot: FloatArray,
    integral: FloatArray,
    q_target: FloatArray,
    force: FloatArray,
    dt: float,
    max_rate: float,
) -> None:
    """One sample of the virtual robot in place: the PID's torques plus Jᵀ F of the held
    contact force ``force`` (3,) [N], RK4 over ``dt`` [s], then the hard stops."""
    zero = np.zeros(3)
    t1, t2, t3 = pid_torques(g, integral, dt, q, qdot, q_target, zero)
    if force[0] != 0.0 or force[1] != 0.0 or force[2] != 0.0:
        j1, j2, j3 = joint_torques(l1, l2, q[0], q[1], q[2], force[0], force[1], force[2])
        t1, t2, t3 = t1 + j1, t2 + j2, t3 + j3
    rk4_step(c, q, qdot, dt, t1, t2, t3, max_rate)
    hard_stops(lim, q, qdot)


@kernel
def aim(
    l1: float,
    l2: float,
    base: FloatArray,
    near: float,
    far: float,
    lim: FloatArray,
    q_target: FloatArray,
    px: float,
    py: float,
    pz: float,
) -> bool:
    """Set ``q_target`` (3,) [rad] in place to the joints that put the end effector at
    (px, py, pz) world [m]: the inverse kinematics, clamped into the reach and the joint
    limits. A non-finite point keeps the last target (False)."""
    if not math.isfinite(px + py + pz):
        return False
    taken, q1, q2, q3 = inverse(l1, l2, base, near, far, px, py, pz, q_target[0], True)
    if taken:
        q_target[0], q_target[1], q_target[2] = clamp_joints(lim, q1, q2, q3)
    return taken


@kernel
def robot_track(
    c: FloatArray,
    lim: FloatArray,
    g: FloatArray,
    l1: float,
    l2: float,
    base: FloatArray,
    near: float,
    far: float,
    q: FloatArray,
    qdot: FloatArray,
    integral: FloatArray,
    q_target: FloatArray,
    force: FloatArray,
    px: float,
    py: float,
    pz: float,
    dt: float,
    max_rate: float,
) -> tuple[bool, float, float, float, float, float, float]:
    """One controller sample in place: aim at (px, py, pz) world [m] (the inverse kinematics,
    clamped into the reach and the joint limits, into ``q_target``; a non-finite point keeps
    the last target), :func:`robot_step`, and the end effector's new position [m] and
    velocity [m/s]. Returns (target taken, position, velocity)."""
    taken = aim(l1, l2, base, near, far, lim, q_target, px, py, pz)
    robot_step(c, lim, g, l1, l2, q, qdot, integral, q_target, force, dt, max_rate)
    x0, x1, x2 = tip_position(l1, l2, base, q[0], q[1], q[2])
    v0, v1, v2 = tip_velocity(l1, l2, q[0], q[1], q[2], qdot[0], qdot[1], qdot[2])
    return taken, x0, x1, x2, v0, v1, v2
