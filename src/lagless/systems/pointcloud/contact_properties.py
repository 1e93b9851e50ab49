"""Stiffness and friction estimation on the remote side (Sec. III-E.2 of the point-cloud paper).

The remote side fits two one-parameter models by least squares over its last ``window``
(100) *effective* samples at 1 kHz:

* friction, eq. (5): ``f_t = µ f_n`` with ``f_n = <f_s, n>`` and ``f_t = |f_s - f_n n|``;
* stiffness, eqs. (6)-(7): ``f_n = k d`` with the penetration ``d = <x_s - x_s^d, n>``.

What the estimator assumes the remote side knows at each sample (and nothing more):

* ``force``: the measured force on the tool f_s (3,) [N], world frame, as the force sensor
  reads it: the force the surroundings exert on the tool (pressing into a surface reads a
  force along the surface's outward normal, as :class:`lagless.sensors.ForceSensor` gives);
* ``velocity``: the measured tool velocity v_s (3,) [m/s] (encoders, forward kinematics);
* ``normal``: the unit normal n of the surface at the contact, pointing *out of* the
  object (3,), taken from the remote side's own point-cloud model (Sec. III-G estimates it);
* ``penetration``: d [m], see :func:`penetration_depth`: eq. (6) measures it between the
  measured tool position x_s and the commanded (desired) position x_s^d, both known to the
  remote side, along n; :func:`contact_depth` gives it by the method of
  :attr:`ContactPropertyParams.method`.

Which d (``method``):

* ``"paper"``: eq. (6) as printed, ``d = <x_s - x_s^d, n>``. The paper assumes a rigid object
  on which the tool stays while the command sinks in, so that d is the command's depth below
  the surface. On a compliant object held by an impedance-controlled slave (the simulated
  book and plank), x_s sinks too, and d is only the slave's own servo deflection: k comes out
  as the servo's stiffness (20 kN/m in ``xu_exploration``), not the object's.
* ``"model"`` (our default): the command's depth below the surface of the remote side's own
  model of the object (the point cloud it sent), ``d = r - <x_s^d - p, n>``, p a surface point,
  r the tool radius: eq. (6) with x_s taken where a rigid surface would hold the tool. On a
  rigid object it equals ``"paper"``; on a compliant one k is that of the object and the
  servo in series, ``1 / (1 / k_object + 1 / k_servo)``, the stiffness that the operator's
  model must render so that the commanded depth gives the force the slave measures
  (4-5 % below the object's own on the book and the plank).
* ``"contact"``: the measured tool's depth below the model's surface, ``d = r - <x_s - p, n>``:
  the object's own compression, and k the object's own stiffness.

``"model"`` and ``"contact"`` rest on the model's surface: an offset δ of it along n shows as
a relative error δ / d in k (a 0.3 mm offset is 10 % at the 3 mm of a 4 N press on the book).

Every sample is checked before it is used (a sample is "effective" only if it passes):
friction needs the tangential speed ``|v_s - <v_s, n> n|`` above a threshold (Sec. III-E.2,
assumption 2) and, our addition, a normal force above ``friction_force_threshold`` (contact,
as eq. (8) defines it); stiffness needs the normal force above a threshold (Sec. III-E.2,
"stable contact") and d > 0. Non-finite numbers and a zero normal reject a sample. Too few
effective samples, or a degenerate fit, keep the previous value (at first k0, µ0): the
estimates are never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError

__all__ = [
    "DEPTH_METHODS",
    "ContactProperties",
    "ContactPropertyEstimator",
    "ContactPropertyParams",
    "FrictionEstimator",
    "PropertyEstimate",
    "StiffnessEstimator",
    "contact_depth",
    "decompose_force",
    "penetration_depth",
]

FloatArray = npt.NDArray[np.float64]

# Plausibility limits (our addition): a sample beyond them is a sensor fault, rejected so that
# it cannot sit in the window and spoil (or overflow) 100 fits.
_MAX_FORCE = 1e6  # [N]
_MAX_DEPTH = 1.0  # [m]
_MAX_SPEED = 1e3  # [m/s]
DEPTH_METHODS = ("paper", "model", "contact")
"""How eq. (6)'s penetration d is measured (see the module docstring)."""


@dataclass(frozen=True)
class ContactPropertyParams:
    """The estimators' parameters (defaults: the point-cloud paper, Sec. III-E).

    The paper calls both activation thresholds "pre-defined" and gives no value; the
    defaults of ``friction_speed_threshold`` and ``stiffness_force_threshold`` are ours.
    """

    window: int = param(
        100, "samples", "last effective samples in each least-squares fit", low=1, high=100000
    )
    min_samples: int = param(
        100, "samples", "effective samples needed before a fit replaces k0 / µ0", low=1, high=100000
    )
    k0: float = param(2000.0, "N/m", "initial stiffness, until the first fit", low=1e-3, high=1e9)
    mu0: float = param(0.15, "-", "initial friction coefficient, until the first fit", low=0.0, high=10.0)
    friction_speed_threshold: float = param(
        0.005,
        "m/s",
        "FC estimation only while the tangential speed exceeds this (value ours)",
        low=0.0,
        high=10.0,
    )
    friction_force_threshold: float = param(
        0.3,
        "N",
        "FC estimation only while f_n exceeds this (our addition: f_thres of eq. (8))",
        low=0.0,
        high=1e4,
    )
    stiffness_force_threshold: float = param(
        1.0, "N", "stiffness estimation only while f_n exceeds this (value ours)", low=0.0, high=1e4
    )
    method: str = param(
        "model",
        "-",
        "eq. (6)'s d: paper (tool minus command), model (command below the model) or contact (tool below it)",
        choices=DEPTH_METHODS,
    )

    def __post_init__(self) -> None:
        check(self)
        if self.min_samples > self.window:
            raise ConfigError(f"min_samples ({self.min_samples}) must not exceed window ({self.window})")


class PropertyEstimate(NamedTuple):
    """One estimated property.

    value: the estimate (N/m for k, - for µ); valid: whether it comes from a fit (False: still
    the initial value); samples: effective samples in the window now
    """

    value: float
    valid: bool
    samples: int


class ContactProperties(NamedTuple):
    """Both estimates after a sample: k [N/m], µ [-], their validity and effective samples."""

    k: float
    mu: float
    k_valid: bool
    mu_valid: bool
    k_samples: int
    mu_samples: int


def _unit(normal: npt.ArrayLike) -> FloatArray | None:
    """``normal`` scaled to unit length, or None if it is not 3 finite numbers of nonzero length."""
    n = np.asarray(normal, dtype=np.float64)
    if n.shape != (3,):
        raise ConfigError(f"normal must have shape (3,), got {n.shape}")
    length = math.hypot(*n.tolist())  # no overflow warning for huge components
    if not math.isfinite(length) or length < 1e-12:
        return None
    return n / length


def decompose_force(force: npt.ArrayLike, normal: npt.ArrayLike) -> tuple[float, FloatArray]:
    """Eq. (5), point-cloud paper: ``f_n = <f_s, n>`` [N] and ``f_t = f_s - f_n n`` (3,) [N].

    normal: the surface's outward normal (3,), scaled to unit length here.
    Raises :class:`ConfigError` if ``normal`` has zero length or ``force`` is not (3,).
    """
    f = np.asarray(force, dtype=float)
    if f.shape != (3,):
        raise ConfigError(f"force must have shape (3,), got {f.shape}")
    n = _unit(normal)
    if n is None:
        raise ConfigError("normal must be finite and of nonzero length")
    f_n = float(f @ n)
    return f_n, f - f_n * n


def penetration_depth(
    position: npt.ArrayLike, desired_position: npt.ArrayLike, normal: npt.ArrayLike
) -> float:
    """Eq. (6), point-cloud paper: ``d = <x_s - x_s^d, n>`` [m], positive when the command is inside.

    position: the measured tool position x_s (3,) [m]; the paper takes it as the contact
    point, since on a rigid object the tool stays on the surface. Passing instead the point
    of the undeformed surface under the tool (from the point cloud) gives the depth of the
    command below that surface, the same d on a rigid object and, on a soft one, the depth
    that the master's model renders; desired_position: the commanded tool position x_s^d
    (3,) [m]; normal: the surface's outward normal (3,), scaled to unit length here.
    """
    x = np.asarray(position, dtype=float)
    xd = np.asarray(desired_position, dtype=float)
    if x.shape != (3,) or xd.shape != (3,):
        raise ConfigError(f"positions must have shape (3,), got {x.shape} and {xd.shape}")
    n = _unit(normal)
    if n is None:
        raise ConfigError("normal must be finite and of nonzero length")
    return float((x - xd) @ n)


def contact_depth(
    method: str,
    tool: npt.ArrayLike,
    command: npt.ArrayLike,
    surface_point: npt.ArrayLike,
    normal: npt.ArrayLike,
    radius: float,
) -> float:
    """Eq. (6)'s penetration d [m] by ``method`` (one of :data:`DEPTH_METHODS`; see the module
    docstring), positive when pressed in.

    tool: the measured tool centre x_s (3,) [m]; command: the commanded tool centre x_s^d (3,)
    [m]; surface_point: a point p of the model's undeformed surface near the tool (3,) [m];
    normal: its outward normal n (3,), scaled to unit length here; radius: the tool's radius r
    [m] (the tool centre rests r above a surface it touches).
    """
    n = _unit(normal)
    if n is None:
        raise ConfigError("normal must be finite and of nonzero length")
    if method == "paper":
        return penetration_depth(tool, command, n)  # eq. (6) as printed
    if method not in DEPTH_METHODS:
        raise ConfigError(f"method must be one of {', '.join(DEPTH_METHODS)}, got {method!r}")
    rest = np.asarray(surface_point, dtype=float) + float(radius) * n  # the tool centre on the surface
    pressed = command if method == "model" else tool
    return penetration_depth(rest, pressed, n)  # eq. (6), x_s where a rigid surface holds the tool


class _ThroughOrigin:
    """The last ``window`` pairs (x, y) and the least-squares slope of ``y = c x`` through them.

    ``c = argmin Σ (y - c x)² = Σ x y / Σ x²``. The sums are recomputed from the window at
    every fit (at most ``window`` products), so they never drift.
    """

    def __init__(self, window: int) -> None:
        self._xy = np.zeros((window, 2))
        self._next = 0
        self.count = 0

    def clear(self) -> None:
        self._next = 0
        self.count = 0

    def add_inplace(self, x: float, y: float) -> None:
        self._xy[self._next] = (x, y)
        self._next = (self._next + 1) % len(self._xy)
        self.count = min(self.count + 1, len(self._xy))

    def slope(self) -> float | None:
        """The fitted slope, or None if the window is degenerate (Σ x² ≈ 0, non-finite)."""
        used = self._xy[: self.count]
        sxx = float(used[:, 0] @ used[:, 0])
        sxy = float(used[:, 0] @ used[:, 1])
        if not (math.isfinite(sxx) and math.isfinite(sxy)) or sxx <= 1e-300:
            return None
        c = sxy / sxx
        return c if math.isfinite(c) else None


class _Estimator:
    """A fitted property that starts at an initial value and keeps its last good fit."""

    def __init__(self, initial: float, window: int, min_samples: int) -> None:
        self._initial = float(initial)
        self._fit = _ThroughOrigin(window)
        self._min = min_samples
        self._value = self._initial
        self._valid = False

    def reset(self) -> None:
        """Forget all samples; the estimate returns to its initial value."""
        self._fit.clear()
        self._value = self._initial
        self._valid = False

    @property
    def estimate(self) -> PropertyEstimate:
        """The current estimate."""
        return PropertyEstimate(self._value, self._valid, self._fit.count)

    def _add(self, x: float, y: float, lowest: float) -> None:
        self._fit.add_inplace(x, y)
        if self._fit.count < self._min:
            return
        c = self._fit.slope()
        if c is not None and c >= lowest:  # a degenerate or unphysical fit keeps the previous value
            self._value = c
            self._valid = True


class StiffnessEstimator(_Estimator):
    """Eq. (7), point-cloud paper: ``k = argmin Σ (f_n - k d)² = Σ f_n d / Σ d²`` over the last
    ``window`` effective (f_n, d) samples; starts at ``k0``."""

    def __init__(self, params: ContactPropertyParams | None = None) -> None:
        self.params = params = ContactPropertyParams() if params is None else params
        super().__init__(params.k0, params.window, params.min_samples)

    def add_inplace(self, normal_force: float, penetration: float) -> bool:
        """Offer one sample: f_n [N] and d [m]. Returns whether it was effective (and used).

        Effective: both finite, f_n above ``stiffness_force_threshold`` (Sec. III-E.2: "a
        stable contact") and d > 0 (our addition: a compressed spring has d > 0); our
        addition: f_n <= 1e6 N and d <= 1 m (larger is a sensor fault).
        """
        f_n, d = float(normal_force), float(penetration)
        if not (math.isfinite(f_n) and math.isfinite(d)):
            return False
        if f_n <= self.params.stiffness_force_threshold or d <= 0.0 or f_n > _MAX_FORCE or d > _MAX_DEPTH:
            return False
        self._add(d, f_n, lowest=1e-12)  # f_n = k d: x = d, y = f_n
        return True


class FrictionEstimator(_Estimator):
    """Eq. (5), point-cloud paper, by least squares: ``µ = argmin Σ (f_t - µ f_n)² = Σ f_t f_n / Σ f_n²``
    over the last ``window`` effective force pairs; starts at ``µ0``.

    Sec. III-E.2, assumption 1: the static coefficient is taken equal to the dynamic one.
    """

    def __init__(self, params: ContactPropertyParams | None = None) -> None:
        self.params = params = ContactPropertyParams() if params is None else params
        super().__init__(params.mu0, params.window, params.min_samples)

    def add_inplace(self, normal_force: float, tangential_force: float, tangential_speed: float) -> bool:
        """Offer one sample: f_n [N], |f_t| [N], |v_t| [m/s]. Returns whether it was effective.

        Effective: all finite, |v_t| above ``friction_speed_threshold`` (Sec. III-E.2,
        assumption 2), f_n above ``friction_force_threshold`` (our addition) and |f_t| >= 0;
        our addition: forces <= 1e6 N and |v_t| <= 1000 m/s (larger is a sensor fault).
        """
        f_n, f_t, v_t = float(normal_force), float(tangential_force), float(tangential_speed)
        if not (math.isfinite(f_n) and math.isfinite(f_t) and math.isfinite(v_t)):
            return False
        p = self.params
        if v_t <= p.friction_speed_threshold or f_n <= p.friction_force_threshold or f_t < 0.0:
            return False
        if f_n > _MAX_FORCE or f_t > _MAX_FORCE or v_t > _MAX_SPEED:
            return False
        self._add(f_n, f_t, lowest=0.0)  # f_t = µ f_n: x = f_n, y = f_t
        return True


class ContactPropertyEstimator:
    """Both estimators of Sec. III-E.2, fed from one 1 kHz sample of the remote side's sensors.

    params: the parameters (None: the paper's defaults). See the module docstring for what
    each input means and what the remote side is assumed to know.
    """

    def __init__(self, params: ContactPropertyParams | None = None) -> None:
        self.params = params = ContactPropertyParams() if params is None else params
        self.stiffness = StiffnessEstimator(params)
        self.friction = FrictionEstimator(params)

    def reset(self) -> None:
        """Forget all samples; both estimates return to k0 and µ0."""
        self.stiffness.reset()
        self.friction.reset()

    @property
    def estimate(self) -> ContactProperties:
        """The current estimates."""
        k, mu = self.stiffness.estimate, self.friction.estimate
        return ContactProperties(k.value, mu.value, k.valid, mu.valid, k.samples, mu.samples)

    def step_inplace(
        self,
        force: npt.ArrayLike,
        velocity: npt.ArrayLike,
        normal: npt.ArrayLike,
        penetration: float,
    ) -> ContactProperties:
        """Offer one sample to both estimators; return the estimates after it.

        force: measured f_s (3,) [N]; velocity: measured v_s (3,) [m/s]; normal: outward
        surface normal at the contact (3,), scaled to unit length here; penetration: d [m]
        (:func:`penetration_depth`, eq. (6)). A sample with a non-finite number or a zero
        normal is rejected by both; the estimates then stay as they were.
        """
        f = np.asarray(force, dtype=float)
        v = np.asarray(velocity, dtype=float)
        if f.shape != (3,) or v.shape != (3,):
            raise ConfigError(f"force and velocity must have shape (3,), got {f.shape} and {v.shape}")
        n = _unit(normal)
        if n is None or not (np.isfinite(f).all() and np.isfinite(v).all()):
            return self.estimate
        with np.errstate(over="ignore", invalid="ignore"):  # huge input becomes inf: rejected below
            f_n = float(f @ n)  # eq. (5)
            f_t = f - f_n * n
            v_t = v - float(v @ n) * n  # the velocity in the tangent plane (Sec. III-E.2, assumption 2)
        self.stiffness.add_inplace(f_n, penetration)
        self.friction.add_inplace(f_n, math.hypot(*f_t.tolist()), math.hypot(*v_t.tolist()))
        return self.estimate
