"""Force protection and position error compensation (point-cloud paper, Sec. IV).

The local point-cloud model is never exactly where the real surface is. Two cases follow
(Sec. IV), told apart by :func:`position_error_case` from the measured slave force f_s and
the master force f_m received on the slave side:

1. under-estimation: the slave touches the object, the master's HIP is still free
   (``|f_s| > f_thres`` and ``f_m ≈ 0``); the model lies too deep;
2. over-estimation: the slave is free, the master touches the model
   (``|f_s| <= f_thres`` and ``f_m > 0``); the model lies too high.

:class:`ModelShift` moves the local model as a whole to correct either; the scenario applies
the returned shift. In case 1 the slave's command has already gone too deep when the contact
is found (it lags by the delay), so :func:`protect_velocity` (eq. (13)) stops it pressing on.

Sign conventions: ``normal`` n is the surface's unit normal pointing *out of* the object;
forces are those the surroundings exert on the tool (slave) or the model on the HIP (master),
so a pressing contact has ``<f, n> > 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check, check_range, param
from lagless.errors import ConfigError

__all__ = [
    "ErrorCase",
    "ModelShift",
    "ModelShiftParams",
    "ProtectedVelocity",
    "ShiftStep",
    "position_error_case",
    "protect_velocity",
]

FloatArray = npt.NDArray[np.float64]
ErrorCase = Literal["none", "under", "over"]


def _vec3(name: str, value: npt.ArrayLike) -> FloatArray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,):
        raise ConfigError(f"{name} must have shape (3,), got {a.shape}")
    return a


def _unit_or_none(value: FloatArray) -> FloatArray | None:
    length = math.sqrt(float(value @ value))
    if not math.isfinite(length) or length < 1e-12:
        return None
    return value / length


class ProtectedVelocity(NamedTuple):
    """The slave's commanded velocity after eq. (13) (3,) [m/s], and whether the protection acted."""

    velocity: FloatArray
    active: bool


def protect_velocity(
    master_velocity: npt.ArrayLike,
    slave_force: npt.ArrayLike,
    master_force: npt.ArrayLike,
    normal: npt.ArrayLike,
    f_thres: float = 0.3,
    *,
    allow_retreat: bool = True,
) -> ProtectedVelocity:
    """Eq. (13), point-cloud paper: the slave's commanded velocity, with its normal part zeroed
    while the slave presses harder than the master by more than f_thres.

        v_s^n = 0      if f_s^n > f_m^n + f_thres
        v_s^n = v_m^n  otherwise

    master_velocity: v_m as received by the slave (3,) [m/s]; slave_force: measured f_s (3,)
    [N]; master_force: f_m as received (3,) [N]; normal: outward surface normal at the
    contact (3,), scaled to unit length here; f_thres: [N] (0.3). The tangential part of
    v_m always passes.

    allow_retreat: our deviation from the letter of eq. (13), on by default: while the
    protection acts, only motion *into* the object (``<v_m, n> < 0``) is zeroed and the slave
    may still move away from it. Eq. (13) as written (False) also zeroes retreat, so a
    position-controlled slave that holds its pressing force once the master has let go could
    never leave the surface. Safe fallbacks: a non-finite force or a zero or non-finite normal
    stops all normal motion into the object (or, without a usable normal, all motion); a
    non-finite master velocity gives zero velocity.
    """
    check_range("f_thres [N]", f_thres, 0.0, 1e4)
    v_m = _vec3("master_velocity", master_velocity)
    f_s = _vec3("slave_force", slave_force)
    f_m = _vec3("master_force", master_force)
    n = _unit_or_none(_vec3("normal", normal))
    if not np.isfinite(v_m).all() or n is None:
        return ProtectedVelocity(np.zeros(3), True)
    v_n = float(v_m @ n)
    f_s_n, f_m_n = float(f_s @ n), float(f_m @ n)
    forces_ok = math.isfinite(f_s_n) and math.isfinite(f_m_n)
    if forces_ok and not f_s_n > f_m_n + f_thres:  # eq. (13), else-branch: follow the master
        return ProtectedVelocity(v_m.copy(), False)
    keep = v_n if allow_retreat and v_n > 0.0 else 0.0  # eq. (13): v_s^n = 0 (retreat: see above)
    return ProtectedVelocity(v_m + (keep - v_n) * n, True)


def position_error_case(
    slave_force: float, master_force: float, f_thres: float = 0.3, master_free_force: float = 1e-3
) -> ErrorCase:
    """Sec. IV, point-cloud paper: which position error the forces show.

    slave_force: |f_s| [N]; master_force: |f_m|, the master force received on the slave side
    [N]; f_thres: the slave's contact threshold [N] (0.3); master_free_force: below this the
    master counts as free, "f_m ≈ 0" [N] (value ours: the rendered force is exactly 0 in
    free space, so 1 mN only absorbs rounding). Non-finite forces give "none".
    """
    check_range("f_thres [N]", f_thres, 0.0, 1e4)
    check_range("master_free_force [N]", master_free_force, 0.0, 1e4)
    f_s, f_m = abs(float(slave_force)), abs(float(master_force))
    if not (math.isfinite(f_s) and math.isfinite(f_m)):
        return "none"
    if f_s > f_thres and f_m <= master_free_force:
        return "under"
    if f_s <= f_thres and f_m > master_free_force:
        return "over"
    return "none"


@dataclass(frozen=True)
class ModelShiftParams:
    """Parameters of the position error compensation of Sec. IV (the values are ours; the paper
    gives none)."""

    hip_margin: float = param(
        1e-4, "m", "case 1: the shifted surface stays this far below the HIP", low=0.0, high=0.1
    )
    over_step: float = param(
        5e-6, "m", "case 2: Δx2, the shift per base tick while over-estimation lasts", low=0.0, high=0.01
    )
    min_incidence: float = param(
        0.2,
        "-",
        "shift along ±v_m only if it points into the surface by at least this cosine, else along n",
        low=1e-3,
        high=1.0,
    )
    min_speed: float = param(
        1e-3,
        "m/s",
        "shift along ±v_m only if the master moves faster than this, else along n",
        low=0.0,
        high=10.0,
    )

    def __post_init__(self) -> None:
        check(self)


class ShiftStep(NamedTuple):
    """One tick of :class:`ModelShift`.

    shift: move the local model by this now (3,) [m]; offset: the total shift so far (3,) [m];
    case: the case it was computed for
    """

    shift: FloatArray
    offset: FloatArray
    case: ErrorCase


class ModelShift:
    """The position error compensation of Sec. IV: a shift of the whole local model.

    Call :meth:`step_inplace` once per base tick with the case (:func:`position_error_case`)
    and the local geometry; apply the returned ``shift`` to the local model. The geometry
    is taken as locally planar (a simplification): the model's surface near the HIP is the
    plane through ``surface_point`` with outward normal ``normal``, the model as it is now,
    shifted so far.

    Case 1, under-estimation: the model moves opposite to the master velocity, by Δx1 such
    that the surface ends ``hip_margin`` below the HIP (Fig. 9 left: as close to the real
    position as possible without pop-through). While the case lasts this repeats every tick,
    so when the master moves up the model follows it up, until it reaches the correct
    position: the real surface, given as ``real_surface_point`` (the slave's contact point,
    known on the slave side); without it, only the HIP bounds the shift. When the master
    moves up or sideways, "opposite to the master velocity" would push the model down or
    sideways; then (and whenever v_m is slower than ``min_speed`` or grazes the surface by
    less than ``min_incidence``) the model moves along +n instead (our reading).

    Case 2, over-estimation: the model moves along the master velocity by Δx2 = ``over_step``
    per tick (again along -n when v_m does not point into the surface). The paper gives no
    value, only that a too small step causes many perceivable shifts and a too large one
    under-estimation. Our choice: a small constant step, 5 µm per 1 ms tick (5 mm/s of model
    motion, 10 N/s of force change at k = 2000 N/m, so no single step is felt), which keeps
    going while the slave has not found the surface, so an overshoot is at most the shift
    made during the delay until the case is seen to end, and case 1 then corrects it.
    """

    def __init__(self, params: ModelShiftParams | None = None) -> None:
        self.params = ModelShiftParams() if params is None else params
        self._offset = np.zeros(3)

    @property
    def offset(self) -> FloatArray:
        """The total shift applied so far (3,) [m] (a copy)."""
        return self._offset.copy()

    def reset(self) -> None:
        """Forget the accumulated shift (for example when a new geometry frame replaces the model)."""
        self._offset = np.zeros(3)

    def _direction(self, v_m: FloatArray, n: FloatArray, sign: float) -> FloatArray:
        """``sign * v̂_m`` if the master moves into the surface clearly enough, else ``-sign * n``."""
        speed = math.sqrt(float(v_m @ v_m))
        p = self.params
        if math.isfinite(speed) and speed > max(p.min_speed, 1e-12):
            v_hat = v_m / speed
            if float(v_hat @ n) <= -p.min_incidence:  # pointing into the surface
                return sign * v_hat
        return -sign * n

    def step_inplace(
        self,
        case: ErrorCase,
        hip: npt.ArrayLike,
        master_velocity: npt.ArrayLike,
        surface_point: npt.ArrayLike,
        normal: npt.ArrayLike,
        real_surface_point: npt.ArrayLike | None = None,
    ) -> ShiftStep:
        """One tick of the compensation; adds the shift to :attr:`offset` and returns it.

        case: "under", "over" or "none"; hip: the master's HIP (3,) [m]; master_velocity: v_m
        (3,) [m/s]; surface_point, normal: the current model's surface near the HIP (3,) [m]
        and its outward normal (3,); real_surface_point: a point of the real surface (3,) [m],
        for case 1 (None: unknown). Non-finite input or a zero normal gives no shift.
        """
        if case not in ("none", "under", "over"):
            raise ConfigError(f"case must be one of: none, under, over; got {case!r}")
        x_h = _vec3("hip", hip)
        v_m = _vec3("master_velocity", master_velocity)
        p = _vec3("surface_point", surface_point)
        n = _unit_or_none(_vec3("normal", normal))
        real = None if real_surface_point is None else _vec3("real_surface_point", real_surface_point)
        shift = np.zeros(3)
        finite = np.isfinite(x_h).all() and np.isfinite(p).all() and (real is None or np.isfinite(real).all())
        if n is not None and finite and np.isfinite(v_m).all():
            if case == "under":
                shift = self._under(x_h, v_m, p, n, real)
            elif case == "over":
                shift = self.params.over_step * self._direction(v_m, n, +1.0)  # along v_m by Δx2
        self._offset = self._offset + shift
        return ShiftStep(shift, self._offset.copy(), case)

    def _under(
        self, x_h: FloatArray, v_m: FloatArray, p: FloatArray, n: FloatArray, real: FloatArray | None
    ) -> FloatArray:
        """Case 1: the shift Δx1 that raises the surface to just below the HIP (or to the real surface)."""
        rise = float((x_h - p) @ n) - self.params.hip_margin  # how far the surface may go up along n
        if real is not None:
            rise = min(rise, float((real - p) @ n))  # not past the correct position
        if rise <= 0.0:
            return np.zeros(3)
        u = self._direction(v_m, n, -1.0)  # opposite to v_m, or +n
        return (rise / float(u @ n)) * u  # the surface moves by rise along n
