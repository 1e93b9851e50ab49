"""A simulated operator who catches a moving pod by intercepting it (space paper, Sec. IV-A),
acting only on what the display shows.

Strategy, as a human does it from a screen:

1. **Perceive** each new display frame (:class:`lagless.systems.space.display.Display`, 58.8 Hz).
2. **Predict**, by constant-velocity extrapolation of the shown pod position and velocity,
   where the pod will cross the *contact line*: the line, parallel to the *interception
   line* in front of the robot, on which the pod's centre lies when its face touches the
   gripper face on the interception line (:func:`predict_interception`). The gripper's aim
   is the point of the interception line in front of that crossing. Only a crossing whose
   shown time to contact is within ``horizon`` is acted on.
3. **Decide** after a reaction time: a frame whose aim differs from the current plan by
   more than ``replan_threshold`` is a stimulus; the decision to move takes effect one
   reaction time later (``reaction_time``, with a seeded jitter). While a decision is
   pending, new frames do not start another one: the psychological refractory period
   (Welford, 1952); the next frame after the decision is compared with the new plan.
4. **Move** the hand target to the aim, mapped into the device frame through
   :class:`DeviceMapping`, with a minimum-jerk reach (Flash & Hogan, 1985). A re-plan
   during a reach superimposes a new minimum-jerk submovement on the ongoing one (Flash &
   Henis, 1991), so the hand target stays smooth (continuous position, velocity and
   acceleration). Each submovement's duration is the shortest that keeps the sum of the
   submovements' peak speeds and peak accelerations still ahead within ``max_speed`` and
   ``max_accel``, and at least ``min_move_time``; if that would end later than waiting for
   the ongoing ones to finish and then moving at full speed, it waits. So the hand target's
   speed and acceleration never exceed the limits.
5. **Wait** there for the pod, the gripper facing ``facing``: the robot's end effector is
   not actuated (Sec. III-C.4: the gripper was oriented by hand before the trial), so no
   yaw is commanded; the interception line is perpendicular to the facing direction, so a
   gripper anywhere on it faces the approaching pod's face.
6. **Lunge** (optional, off by default: ``lunge_reach = 0``): when the shown time to
   contact between the shown pod and the shown gripper (gap over closing speed, Lee's τ,
   1976) falls to ``lunge_tau``, one reaction time later the hand makes a short, fast
   reach of ``lunge_reach`` (world) back along the pod's shown path, to meet it; after
   that the operator is committed and re-plans no more. It raises the impact speed (by up
   to 1.875 · lunge_reach / lunge_time): useful for a slow pod, harmful for a fast one
   whose impact would exceed the gripper's catch speed.

What a delayed view does to this operator. On a straight path, constant-velocity
extrapolation from an old frame finds the same crossing point as from a fresh one: the
delay costs *time*, not aim. With the measured view (modes ``none`` and ``robot_only``)
the operator sees the pod one backward delay T_b late, so it commits T_b late (the shown
time to contact is T_b too long), and its command reaches the robot one forward delay T_f
later still: T_d late in all. When that exceeds the lead the pod gives, the gripper is at
the wrong place (home, or on its way) when the pod arrives. If the pod's path changes
within the delay, the operator waits at the old path's crossing: a wrong place outright.
The predicted view (``full``) shows the pod T_f ahead, where it will be when the command
lands, so the operator commits in time, unless the launch itself is seen too late (the
prediction, too, starts from the delayed measurement, and no display foresees a push).
The shown robot enters only the lunge's timing; an operator that closes its hand-eye
loop through the shown robot, and so suffers from a delayed robot view ("the robot and
environment, as displayed to the operator, do not line up in time", Sec. IV-C), is not
modelled: for this operator ``none`` and ``robot_only`` differ only in the lunge.

The hand holds the handle through the arm's spring-damper (``OperatorParams.stiffness``,
``damping``) around the hand target, as :class:`lagless.operators.human.SimulatedOperator`
does; :meth:`InterceptingOperator.hand_force` returns that force, device frame. The felt
force is not used: the task is visual (the fixtures' and contacts' forces act on the
handle, and so on the hand, through the arm impedance). ``OperatorParams.reaction_time``
(to felt forces) is not used either; the visual reaction time is ``reaction_time`` here.

Frames. Display positions are world (robot) frame, planar; the device frame is as in
:mod:`lagless.systems.space.fixtures` (x right, y forward, z up), mapped as the remote side
does: ``robot = origin + scale · device`` in x, y; the device z is held at the working
height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.operators.human import OperatorParams, minimum_jerk
from lagless.systems.space.display import Display, Scene

__all__ = [
    "Aim",
    "Decision",
    "DeviceMapping",
    "InterceptParams",
    "InterceptingOperator",
    "predict_interception",
]

FloatArray = npt.NDArray[np.float64]

_PEAK_SPEED = 1.875  # max of ds/dτ of the minimum-jerk profile, at τ = 1/2
_PEAK_ACCEL = 10.0 / math.sqrt(3.0)  # max of |d²s/dτ²|, at τ = 1/2 ∓ √3/6
_LAST_ACCEL_PEAK = 0.5 + math.sqrt(3.0) / 6.0  # τ of the deceleration peak


@dataclass(frozen=True)
class DeviceMapping:
    """The operator's map between device and robot: ``robot = origin + scale · device`` in
    x, y (as :class:`lagless.remote.RemoteSide` maps commands), device z at ``height``.

    Default scale 2: the Omni's workspace (±8 × ±6 cm) against the robot stage's
    (±19 × ±13.3 cm, the PHANToM Premium 1.5A's) is 2.2 to 2.4; 2 keeps a margin.
    """

    origin_x: float = param(0.0, "m", "world x of the robot with the device at its origin", low=-10, high=10)
    origin_y: float = param(0.0, "m", "world y of the robot with the device at its origin", low=-10, high=10)
    scale: float = param(2.0, "-", "robot displacement per device displacement", low=0.01, high=100.0)
    height: float = param(0.0, "m", "device z of the working height", low=-1.0, high=1.0)

    def __post_init__(self) -> None:
        check(self)

    @property
    def origin(self) -> FloatArray:
        """The robot's home, world (x, y) [m]."""
        return np.array((self.origin_x, self.origin_y))

    def to_device(self, point: npt.ArrayLike) -> FloatArray:
        """The device position (3,) [m] that sends the robot to world ``point`` (x, y) [m]."""
        x, y = np.asarray(point, dtype=float).ravel()[:2].tolist()
        s = self.scale
        return np.array(((x - self.origin_x) / s, (y - self.origin_y) / s, self.height))

    def to_world(self, device: npt.ArrayLike) -> FloatArray:
        """The world (x, y) [m] that the device position ``device`` [m] sends the robot to."""
        dx, dy = np.asarray(device, dtype=float).ravel()[:2].tolist()
        return np.array((self.origin_x + self.scale * dx, self.origin_y + self.scale * dy))


@dataclass(frozen=True)
class InterceptParams:
    """The intercepting operator's reflexes, limits and strategy.

    Defaults, and why:

    * reaction_time 0.24 s: the perceive-decide-act cycle of the Model Human Processor,
      τ_p + τ_c + τ_m = 100 + 70 + 70 ms (Card, Moran & Newell, The Psychology of
      Human-Computer Interaction, 1983), in line with simple visual reaction times of about
      0.2 s; reaction_jitter 0.03 s: the standard deviation of simple reaction times is a
      few tens of ms (Luce, Response Times, 1986); drawn per decision from the generator
      handed in, floored at min_reaction_time 0.1 s, below which a response is taken for
      an anticipation in reaction-time studies.
    * max_speed 0.5 m/s, max_accel 5 m/s², min_move_time 0.2 s: a hand on a stylus in a
      16 × 12 cm workspace; planar arm reaches of 10-30 cm peak at 0.5-1 m/s (Flash &
      Hogan, 1985), a wrist-and-finger stylus move is slower; the figures are estimates.
    * facing π/2: the gripper faces +y, into the test-bed (as
      :class:`lagless.systems.space.world.PodWorldParams` ``effector_yaw``); line_offset 4 cm:
      the interception line lies 4 cm in front of the robot's home; contact_offset 5.5 cm:
      half the pod's 11 cm hull (the pod world's default), centre to face.
    * replan_threshold 1 cm: a shift of the predicted crossing the operator acts on;
      min_closing_speed 5 cm/s: a pod slower than that towards the robot is not yet a pod
      to intercept.
    * horizon 1.2 s: the operator commits to a crossing only once its *shown* time to
      contact is this short (movement initiation at a time to contact, Lee's τ, 1976). The
      value is an estimate, chosen above the ~0.5 s that reacting and reaching take and
      below the paper's break-even: with it, the no-prediction display still lets the
      operator catch at 0.5 s round-trip delay and not at 1 s (Table I). This is where a
      delayed view costs: the shown time to contact is longer than the real one by the
      view's delay, so the operator commits later; a predicted view shows it shorter,
      and the operator commits early enough to absorb the command's delay too.
    * reach_x 6.5 cm, reach_y 4.5 cm: hand targets stay 5 mm inside the default fixtures'
      walls (:class:`lagless.systems.space.fixtures.FixtureParams`, ±7 cm, +5 cm), room for
      the handle's overshoot at the end of a fast reach (about 2 mm).
    * lunge_reach 0 (no lunge), lunge_time 0.15 s, lunge_tau 0.45 s (≥ reaction_time +
      lunge_time, so the lunge ends about when the pod arrives).
    """

    reaction_time: float = param(0.24, "s", "perceive-decide delay before a re-plan acts", low=0.0, high=2.0)
    reaction_jitter: float = param(0.03, "s", "standard deviation of the reaction time", low=0.0, high=0.5)
    min_reaction_time: float = param(0.1, "s", "floor of a jittered reaction time", low=0.0, high=2.0)
    max_speed: float = param(0.5, "m/s", "peak speed of the hand target, device", low=0.01, high=5.0)
    max_accel: float = param(5.0, "m/s²", "peak acceleration of the hand target, device", low=0.1, high=100.0)
    min_move_time: float = param(0.2, "s", "shortest reach", low=0.01, high=5.0)
    facing: float = param(
        math.pi / 2, "rad", "direction the gripper faces, from world +x", low=-7.0, high=7.0
    )
    line_offset: float = param(0.04, "m", "interception line ahead of the robot's home", low=-1.0, high=1.0)
    contact_offset: float = param(0.055, "m", "pod centre to its face at contact", low=0.0, high=1.0)
    replan_threshold: float = param(0.01, "m", "aim shift (world) that starts a re-plan", low=0.0, high=1.0)
    min_closing_speed: float = param(0.05, "m/s", "slowest approach acted on", low=1e-4, high=10.0)
    horizon: float = param(
        1.2, "s", "shown time to contact at which a crossing is acted on", low=0.01, high=60.0
    )
    reach_x: float = param(0.065, "m", "half-range of hand targets, device x", low=0.0, high=1.0)
    reach_y: float = param(0.045, "m", "half-range of hand targets, device y", low=0.0, high=1.0)
    lunge_reach: float = param(0.0, "m", "length of the final lunge, world (0: none)", low=0.0, high=0.5)
    lunge_time: float = param(0.15, "s", "shortest duration of the lunge", low=0.01, high=2.0)
    lunge_tau: float = param(0.45, "s", "shown time to contact that triggers the lunge", low=0.0, high=5.0)

    def __post_init__(self) -> None:
        check(self)
        if self.min_reaction_time > self.reaction_time:
            raise ConfigError(
                f"min_reaction_time ({self.min_reaction_time:g} s) must not exceed "
                f"reaction_time ({self.reaction_time:g} s)"
            )

    @property
    def normal(self) -> FloatArray:
        """The facing direction, a unit vector, world frame."""
        return np.array((math.cos(self.facing), math.sin(self.facing)))


class Aim(NamedTuple):
    """Where the gripper should wait.

    point: the gripper's aim on the interception line, world (x, y) [m]
    crossing: where the pod's centre crosses the contact line, world (x, y) [m]
    crossing_time: when, on the display's clock (frame time + time to go) [s]
    """

    point: FloatArray
    crossing: FloatArray
    crossing_time: float


def predict_interception(scene: Scene, params: InterceptParams, home: npt.ArrayLike) -> Aim | None:
    """The aim that constant-velocity extrapolation of the shown pod gives, or None (no pod
    shown, not approaching at ``min_closing_speed``, already past the contact line, or
    crossing beyond the ``horizon``).

    home: the robot's home, world (x, y) [m]; the interception line is ``line_offset`` in
    front of it along ``facing``.
    """
    if not scene.pod_known:
        return None
    nx, ny = math.cos(params.facing), math.sin(params.facing)
    hx, hy = np.asarray(home, dtype=float).ravel()[:2].tolist()
    px, py = scene.pod_position.tolist()
    vx, vy = scene.pod_velocity.tolist()
    closing = -(nx * vx + ny * vy)
    if not closing >= params.min_closing_speed:
        return None
    contact = nx * hx + ny * hy + params.line_offset + params.contact_offset
    gap = nx * px + ny * py - contact
    if gap < 0.0:
        return None
    to_go = gap / closing
    if to_go > params.horizon:
        return None
    cx, cy = px + vx * to_go, py + vy * to_go
    c = params.contact_offset
    return Aim(np.array((cx - c * nx, cy - c * ny)), np.array((cx, cy)), scene.time + to_go)


class Decision(NamedTuple):
    """A decision the operator carried out.

    kind: "reach" or "lunge"
    stimulus_time: the time of the frame that prompted it [s]
    acted_at: when the decision took effect [s] (one reaction time after the stimulus);
        its submovement starts then, or when the ongoing ones end if that ends sooner
    aim: the aim, world (x, y) [m] (for a lunge: the aim it lunges from)
    target: the hand target it moves to, device (x, y) [m]
    """

    kind: str
    stimulus_time: float
    acted_at: float
    aim: FloatArray
    target: FloatArray


class _Move(NamedTuple):
    """One minimum-jerk submovement of the hand target, device frame."""

    start: float  # [s]
    duration: float  # [s]
    dx: float  # [m]
    dy: float  # [m]
    length: float  # [m]

    def speed_ahead(self, t: float) -> float:
        """The highest speed this submovement has from ``t`` on [m/s]."""
        tau = (t - self.start) / self.duration
        if tau >= 1.0:
            return 0.0
        if tau <= 0.5:
            return _PEAK_SPEED * self.length / self.duration
        return self.length * minimum_jerk(tau)[1] / self.duration

    def accel_ahead(self, t: float) -> float:
        """The highest acceleration magnitude this submovement has from ``t`` on [m/s²]."""
        tau = (t - self.start) / self.duration
        if tau >= 1.0:
            return 0.0
        scale = self.length / self.duration**2
        if tau <= _LAST_ACCEL_PEAK:
            return _PEAK_ACCEL * scale
        return abs(60.0 * tau - 180.0 * tau**2 + 120.0 * tau**3) * scale


class _Pending(NamedTuple):
    due: float
    kind: str
    stimulus_time: float
    aim: FloatArray
    goal: FloatArray  # device (x, y)
    min_time: float


class InterceptingOperator:
    """Catches the pod the display shows; the force of the hand on the handle, tick by tick
    (the :class:`lagless.scenarios.loop.Hand` protocol).

    params: the arm (stiffness, damping; the rest unused, see the module docstring)
    display: what the operator sees; the only input to its decisions
    strategy: reflexes, limits and strategy (default :class:`InterceptParams`)
    mapping: device-to-robot map (default :class:`DeviceMapping`)
    start: the hand target before the first move, device (x, y) [m] (a 3-vector's z is
        ignored: z is the mapping's working height); default the device origin
    rng: draws the reaction-time jitter; None: every reaction takes ``reaction_time``
    """

    def __init__(
        self,
        params: OperatorParams,
        display: Display,
        strategy: InterceptParams | None = None,
        mapping: DeviceMapping | None = None,
        start: npt.ArrayLike | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.params = params
        self.display = display
        self.strategy = InterceptParams() if strategy is None else strategy
        self.mapping = DeviceMapping() if mapping is None else mapping
        self.rng = rng
        begin = (0.0, 0.0) if start is None else tuple(np.asarray(start, dtype=float).ravel()[:2].tolist())
        if len(begin) != 2 or not all(math.isfinite(c) for c in begin):
            raise ConfigError(f"start must be a finite device position (x, y) [m], got {start!r}")
        self._base = [float(begin[0]), float(begin[1])]  # where the finished moves took the target
        self._moves: list[_Move] = []
        self._pending: _Pending | None = None
        self._last_frame = -math.inf
        self._goal: FloatArray | None = None  # the current plan's hand target, device (x, y)
        self.aim: Aim | None = None
        """The current plan's aim (None before the first)."""
        self.lunged = False
        """Whether the final lunge has been decided (no re-plans after it)."""
        self.decisions: list[Decision] = []
        """The decisions carried out, in order."""
        self._target = [self._base[0], self._base[1], self.mapping.height]
        self._target_velocity = [0.0, 0.0, 0.0]

    @property
    def target(self) -> FloatArray:
        """The hand target now, device frame (3,) [m]."""
        return np.array(self._target)

    @property
    def target_velocity(self) -> FloatArray:
        """The hand target's velocity now, device frame (3,) [m/s]."""
        return np.array(self._target_velocity)

    @property
    def moving(self) -> bool:
        """Whether a reach is under way or scheduled."""
        return bool(self._moves) or self._pending is not None

    def _reaction(self) -> float:
        s = self.strategy
        if self.rng is None or s.reaction_jitter == 0.0:
            return s.reaction_time
        return max(
            s.min_reaction_time, s.reaction_time + s.reaction_jitter * float(self.rng.standard_normal())
        )

    def _clamp(self, device: FloatArray) -> FloatArray:
        s = self.strategy
        return np.array(
            (
                min(max(float(device[0]), -s.reach_x), s.reach_x),
                min(max(float(device[1]), -s.reach_y), s.reach_y),
            )
        )

    def _perceive(self, scene: Scene) -> None:
        """A new frame: a stimulus for a re-plan or the lunge, or nothing."""
        s = self.strategy
        if self.lunged or self._pending is not None:
            return  # committed, or in the refractory period of a pending decision
        if s.lunge_reach > 0.0 and self.aim is not None and scene.pod_known and scene.robot_known:
            n = s.normal
            v = scene.pod_velocity
            closing = -float(n @ v)
            gap = float(n @ (scene.pod_position - scene.robot_position)) - s.contact_offset
            if closing >= s.min_closing_speed and 0.0 <= gap <= s.lunge_tau * closing:
                unit = v / math.hypot(*v.tolist())
                goal = self._clamp(self._final() - (s.lunge_reach / self.mapping.scale) * unit)
                due = scene.time + self._reaction()
                self._pending = _Pending(due, "lunge", scene.time, self.aim.point, goal, s.lunge_time)
                self.lunged = True
                return
        aim = predict_interception(scene, s, self.mapping.origin)
        if aim is None:
            return  # nothing to intercept: hold
        goal = self._clamp(self.mapping.to_device(aim.point))
        if self._goal is not None and self.mapping.scale * math.dist(goal, self._goal) <= s.replan_threshold:
            return
        self._pending = _Pending(
            scene.time + self._reaction(), "reach", scene.time, aim.point, goal, s.min_move_time
        )
        # The plan the operator now compares frames with: the one it has decided on.
        self._goal = goal
        self.aim = aim

    def _final(self) -> FloatArray:
        """Where the hand target ends when every planned submovement is done, device (x, y)."""
        return np.array(
            (self._base[0] + sum(m.dx for m in self._moves), self._base[1] + sum(m.dy for m in self._moves))
        )

    def _start_move(self, t: float, goal: FloatArray, min_time: float) -> None:
        """Superimpose a minimum-jerk submovement that takes the final target to ``goal``."""
        s = self.strategy
        final = self._final()
        dx, dy = float(goal[0] - final[0]), float(goal[1] - final[1])
        length = math.hypot(dx, dy)
        if length < 1e-9:
            return
        speed = s.max_speed - sum(m.speed_ahead(t) for m in self._moves)
        accel = s.max_accel - sum(m.accel_ahead(t) for m in self._moves)

        def shortest(speed: float, accel: float) -> float:
            if speed <= 0.0 or accel <= 0.0:
                return math.inf
            return max(min_time, _PEAK_SPEED * length / speed, math.sqrt(_PEAK_ACCEL * length / accel))

        now = shortest(speed, accel)
        free_at = max((m.start + m.duration for m in self._moves), default=t)
        later = shortest(s.max_speed, s.max_accel)
        if t + now <= free_at + later:
            self._moves.append(_Move(t, now, dx, dy, length))
        else:  # faster to let the ongoing reaches finish first
            self._moves.append(_Move(free_at, later, dx, dy, length))

    def _evaluate(self, t: float) -> None:
        """The hand target and its velocity at ``t``; finished submovements are folded in."""
        x, y = self._base
        vx = vy = 0.0
        keep: list[_Move] = []
        for m in self._moves:
            tau = (t - m.start) / m.duration
            if tau >= 1.0:
                self._base[0] += m.dx
                self._base[1] += m.dy
                x += m.dx
                y += m.dy
                continue
            keep.append(m)
            pos, rate = minimum_jerk(tau)
            x += pos * m.dx
            y += pos * m.dy
            vx += rate * m.dx / m.duration
            vy += rate * m.dy / m.duration
        self._moves = keep
        self._target = [x, y, self.mapping.height]
        self._target_velocity = [vx, vy, 0.0]

    def hand_force(
        self, t: float, position: np.ndarray, velocity: np.ndarray, felt_force: np.ndarray
    ) -> np.ndarray:
        """The force of the hand on the handle [N] at ``t`` [s], device frame.

        position, velocity: the handle's state [m], [m/s]
        felt_force: the force the device applies to the hand now [N] (not used)
        """
        pending = self._pending
        if pending is not None and t >= pending.due:
            self._pending = None
            self._start_move(t, pending.goal, pending.min_time)
            self.decisions.append(Decision(pending.kind, pending.stimulus_time, t, pending.aim, pending.goal))
        scene = self.display.shown(t)
        if scene.time > self._last_frame:
            self._last_frame = scene.time
            self._perceive(scene)
        self._evaluate(t)
        p = self.params
        x0, x1, x2 = position.tolist()
        v0, v1, v2 = velocity.tolist()
        if not math.isfinite(x0 + x1 + x2 + v0 + v1 + v2):
            return np.zeros(3)  # a bad handle reading: let go rather than push a NaN
        (g0, g1, g2), (u0, u1, u2) = self._target, self._target_velocity
        k, b = p.stiffness, p.damping
        return np.array(
            (k * (g0 - x0) + b * (u0 - v0), k * (g1 - x1) + b * (u1 - v1), k * (g2 - x2) + b * (u2 - v2))
        )
