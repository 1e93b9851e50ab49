"""Model mediation on ``direct``'s wall (``--set coupling=mmt``): the operator feels a local
model of the wall at once, while the robot site estimates the wall from its own sensors and
sends the model back when it has changed perceptibly.

The model is a plane with a stiffness: outward unit normal ``n``, the face at depth ``s0``
along ``−n`` in the task frame (relative to the robot's home), stiffness ``k``. It renders

    f = k max(⟨x, −n⟩ − s0, 0) n                                                  (R)

at the handle's position ``x`` [m]. The operator's side starts from the declared wall (the
task's wall face plus ``declared_error``, the task's normal, the stiffness ``k0``: the "CAD"
the papers assume, and a mismatch as a parameter). The robot site fits the model to its own
measurements in contact: the face where its contacts began (:class:`WallEstimator`), and the
stiffness by the point-cloud paper's eq. (7) through that face,

    f_n = ⟨f, n⟩ = k (s − s0),   s = ⟨x_d, −n⟩,                                   (F)

over the last ``window`` samples with ``f_n`` above ``force_threshold``, where ``x_d`` is
the commanded position (``depth="command"``: ``k`` is then the wall's and the robot's servo
in series, the stiffness that makes the commanded depth give the force the robot measures,
as the point-cloud system's default) or the measured one (``depth="contact"``: the wall's
own). The normal is the direction of the mean measured force while the tool is at rest in
contact (simplification: static friction can tilt it; the task presses along the normal
before it slides). An update (:class:`~lagless.messages.ModelUpdate` named ``"wall"``, values
``(n_x, n_y, n_z, s0, k)``) is sent when the fit differs from the last one sent by more than
the stiffness's just-noticeable difference (``stiffness_jnd``, relative), by more than
``offset_jnd`` in the face, or by more than 2° in the normal. The operator's side moves from
the applied model to a new one linearly over ``blend_time`` (the point-cloud paper's
updating period, Sec. III-F.2), so the force never steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from lagless.clock import Rate
from lagless.config import check, param
from lagless.local import DirectFeedback
from lagless.messages import Message, ModelUpdate, NewestOnly, Packet
from lagless.operators import HapticDevice
from lagless.remote import RemoteSide

__all__ = ["DEPTHS", "WallEstimator", "WallFeedback", "WallModel", "WallModelParams", "WallModelRemoteSide"]

DEPTHS = ("command", "contact")
"""Which position the fit's depth is measured at (module notes)."""
MODEL_NAME = "wall"
_NORMAL_JND = math.cos(math.radians(2.0))


@dataclass(frozen=True)
class WallModelParams:
    """The wall model's prior, its estimation and its updating (module notes)."""

    k0: float = param(2000.0, "N/m", "declared stiffness, until the first update", low=1.0, high=1e6)
    declared_error: float = param(
        0.0,
        "m",
        "declared face beyond the true one along the task's normal (a mismatch)",
        low=-0.05,
        high=0.05,
    )
    depth: str = param("command", "-", "position the fit's depth is measured at", choices=DEPTHS)
    window: int = param(200, "samples", "last samples in the fit", low=10, high=100000)
    min_samples: int = param(100, "samples", "samples before the first fit", low=2, high=100000)
    onset_force: float = param(
        0.3, "N", "normal force whose rise marks the start of a contact", low=0.0, high=100.0
    )
    force_threshold: float = param(
        0.5, "N", "normal force above which a sample is fitted", low=0.0, high=100.0
    )
    rest_speed: float = param(
        0.005, "m/s", "tool speed under which the force's direction counts for the normal", low=0.0, high=1.0
    )
    stiffness_jnd: float = param(0.1, "-", "relative stiffness change that is sent", low=0.0, high=1.0)
    offset_jnd: float = param(0.0005, "m", "change of the face that is sent", low=0.0, high=0.1)
    blend_time: float = param(
        0.5, "s", "time the operator's side takes to move to a new model", low=0.0, high=10.0
    )
    report_rate: float = param(
        10.0, "Hz", "rate of the robot's state sent for display (1000/n Hz)", low=1.0, high=1000.0
    )

    def __post_init__(self) -> None:
        check(self)


class WallModel(NamedTuple):
    """A plane with a stiffness: outward unit normal [-], face depth s0 [m], k [N/m]."""

    normal: tuple[float, float, float]
    offset: float
    stiffness: float

    def force(self, position: np.ndarray) -> np.ndarray:
        """Eq. (R) [N] at ``position`` [m]."""
        n = np.asarray(self.normal)
        depth = -float(position @ n) - self.offset
        return self.stiffness * depth * n if depth > 0.0 else np.zeros(3)


def _lerp(a: WallModel, b: WallModel, s: float) -> WallModel:
    n = (1.0 - s) * np.asarray(a.normal) + s * np.asarray(b.normal)
    n /= max(float(np.linalg.norm(n)), 1e-12)
    return WallModel(
        (float(n[0]), float(n[1]), float(n[2])),
        a.offset + s * (b.offset - a.offset),
        a.stiffness + s * (b.stiffness - a.stiffness),
    )


class WallEstimator:
    """The face from the contacts' onsets, the stiffness by eq. (F), and the normal.

    params: the estimation's parameters; normal: the declared outward normal, until the
    force at rest gives one.

    The face ``s0`` is the mean of the measured depths at which each contact began (the
    normal force rising through ``onset_force``): where the tool met the wall. Fitting the
    face and the stiffness together by least squares is ill-conditioned while the operator
    presses still (the depths hardly vary, and the robot's own dynamics make the slope); with
    the face known, eq. (F) is a one-parameter fit through it, as eq. (7) of the point-cloud
    paper is through the surface of its point cloud.
    """

    def __init__(self, params: WallModelParams, normal: tuple[float, float, float]) -> None:
        self.params = params
        self.normal = np.asarray(normal, dtype=float)
        self._at_rest = np.zeros(3)  # the sum of the contact forces at rest [N]
        self._onsets: list[float] = []  # the measured depths where contacts began [m]
        self._touching = False
        self._depths = np.zeros(params.window)  # d = s − s0 is formed at the fit
        self._forces = np.zeros(params.window)
        self.count = 0  # fitted samples so far
        self.model: WallModel | None = None  # the newest valid fit

    def add(
        self, depth_at: np.ndarray, position: np.ndarray, velocity: np.ndarray, force: np.ndarray
    ) -> WallModel | None:
        """Offer one sample: the position the fit's depth is measured at, ``depth_at`` [m],
        the tool's measured ``position`` [m] (both task frame) and ``velocity`` [m/s], the
        measured ``force`` on the tool [N]. Returns the newest valid fit."""
        p = self.params
        values = (depth_at, position, velocity, force)
        if not all(np.isfinite(v).all() for v in values):
            return self.model
        f_n = float(force @ self.normal)
        if not self._touching and f_n > p.onset_force:
            self._onsets.append(-float(position @ self.normal))
        self._touching = f_n > p.onset_force
        if f_n <= p.force_threshold or not self._onsets:
            return self.model
        if float(velocity @ velocity) < p.rest_speed**2:
            self._at_rest += force
            self.normal = self._at_rest / float(np.linalg.norm(self._at_rest))
        slot = self.count % p.window
        self._depths[slot], self._forces[slot] = -float(depth_at @ self.normal), f_n
        self.count += 1
        if self.count >= p.min_samples:
            self.model = self._fit() or self.model
        return self.model

    def _fit(self) -> WallModel | None:
        used = min(self.count, self.params.window)
        face = float(np.mean(self._onsets))
        d = self._depths[:used] - face
        sxx = float(d @ d)
        if sxx <= 1e-14:
            return None
        k = float(d @ self._forces[:used]) / sxx  # eq. (F) through the face
        if not (math.isfinite(k) and k > 0.0):
            return None
        n = self.normal
        return WallModel((float(n[0]), float(n[1]), float(n[2])), face, k)


def _perceptibly_different(new: WallModel, old: WallModel | None, params: WallModelParams) -> bool:
    if old is None:
        return True
    return (
        abs(new.stiffness - old.stiffness) > params.stiffness_jnd * old.stiffness
        or abs(new.offset - old.offset) > params.offset_jnd
        or float(np.dot(new.normal, old.normal)) < _NORMAL_JND
    )


class WallModelRemoteSide(RemoteSide):
    """The robot site of ``mmt``: a plain site that tracks the operator's commands, fits the
    wall (:class:`WallEstimator`) and sends the model when it changed perceptibly; its state
    goes back at ``report_rate`` only, for display.

    site: the arguments of a plain :class:`RemoteSide`; params: the model's parameters;
    normal: the declared outward normal.
    """

    def __init__(self, *site: Any, params: WallModelParams, normal: tuple[float, float, float]) -> None:
        super().__init__(*site)
        self.params = params
        self.estimator = WallEstimator(params, normal)
        self.sent: WallModel | None = None
        self.revision = 0
        self.report_rate = Rate.from_hz(params.report_rate)

    def sense(self, tick: int, t: float) -> None:
        """After the physics step: the sensors, the fit, and an update when it is due."""
        self.read_sensors()
        at = np.array(self.target_position) if self.params.depth == "command" else self.position
        model = self.estimator.add(
            at - self.home, self.position - self.home, self.velocity, self.measured_force
        )
        sent_at = t + self.world.timestep
        if model is not None and _perceptibly_different(model, self.sent, self.params):
            self.revision += 1
            self.sent = model
            self.endpoint.send(
                ModelUpdate(MODEL_NAME, self.revision, (*model.normal, model.offset, model.stiffness)),
                sent_at,
            )
        if tick % self.report_rate.period == 0:
            self.endpoint.send(self.state(), sent_at)


class WallFeedback:
    """The operator's side of ``mmt``: renders the local wall model, eq. (R), moving to each
    update over ``blend_time``; sends the handle's position as direct teleoperation does.

    declared: the model before any update; params: the model's parameters.
    """

    renders_model = True

    def __init__(self, declared: WallModel, params: WallModelParams) -> None:
        self.params = params
        self._start = self._target = declared
        self._since = -math.inf  # when the current blend began [s]
        self._updates = NewestOnly(ModelUpdate)
        self._pending: WallModel | None = None
        self._direct = DirectFeedback()  # for the command only
        self.updates = 0  # updates applied
        self.rejected = 0  # updates ignored: not a wall's values, or not renderable

    def model(self, t: float) -> WallModel:
        """The model applied at ``t`` [s]."""
        period = self.params.blend_time
        if period <= 0.0 or t >= self._since + period:
            return self._target
        return _lerp(self._start, self._target, max(0.0, (t - self._since) / period))

    def on_packet(self, packet: Packet) -> None:
        msg = self._updates.take(packet)
        if msg is None or msg.model != MODEL_NAME:
            return
        if len(msg.values) != 5:  # not a wall's five values (normal, face, stiffness): ignored
            self.rejected += 1
            return
        nx, ny, nz, offset, k = msg.values
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if k > 0.0 and norm > 0.0 and abs(offset) < 1.0:
            self._pending = WallModel((nx / norm, ny / norm, nz / norm), offset, k)
        else:  # a model that cannot be rendered is ignored
            self.rejected += 1

    def force(self, t: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        if self._pending is not None:
            self._start, self._target = self.model(t), self._pending
            self._since, self._pending = t, None
            self.updates += 1
        return self.model(t).force(position)

    def command(self, device: HapticDevice) -> Message:
        return self._direct.command(device)
