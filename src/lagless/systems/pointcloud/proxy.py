"""Haptic rendering directly on a point cloud, with friction (point-cloud paper, Sec. III-G).

The proxy is a sphere that the device's haptic interaction point (HIP) drags over the
points; no mesh is made. Its state comes from the points near its centre ``x_p`` (G.1):

- free space: no point within R2;
- in contact: points between R1 and R2, none within R1;
- entrenched: points within R1.

R2 - R1 (5 mm in the paper) is just above the cloud's noise. Before every move the
surface normal is the mean of the unit vectors from the points between R1 and R3 to the
proxy centre, eq. (11) (G.2). With ``u = x_m - x_p`` pointing from the proxy to the HIP,
one move ``s`` (G.3) is

- free space: a step d towards the HIP, ``s = d u / |u|`` (G.3);
- entrenched: a step d out along the normal, ``s = d n`` (G.3);
- in contact: the friction cone of [40], apex at the proxy, axis ``-n``, half-angle
  ``atan(µ)``. The HIP is inside it when its tangential offset ``|u_t|`` (``u_t = u -
  <u, n> n``) is at most ``µ`` times its depth ``-<u, n>``; then the proxy stays
  (``s = 0``). Outside, the proxy moves along the tangent ``v = u_t / |u_t|`` by
  ``|u_t| - µ (-<u, n>)``, which puts the HIP exactly on the cone's boundary.

The force is the spring between proxy and HIP, ``f_m = k (x_p - x_m)``, eq. (12) (G.4),
scaled down to the device's force limit, rendered at 1 kHz (one :meth:`CloudProxy.render`
per tick).

The proxy is a sphere: the surface it renders lies between R1 and R2 outside the points
(it first touches at R2, and rests there while the HIP presses in).

Decisions where the paper leaves the detail open (each marked "decision" in the code):

- Substeps: per tick the proxy makes up to ``max_substeps`` moves, re-estimating state
  and normal before each (the paper: "every time before the proxy moves"), until it
  settles (``s = 0``) or the budget is spent; with d = 0.5 mm and 20 substeps it follows
  the HIP at up to 10 m/s, so that the force of a tick is that of a proxy that has
  caught up, not one lagging a step d per millisecond behind.
- A move onto the cone's boundary ends the tick: it puts the HIP on the boundary by
  construction, and re-estimating the normal right after it would only chase the
  normal's noise (a few more tiny moves per tick, each as costly as the first).
- Every move is at most d long, the contact move too (a longer cone move is split over
  substeps, the last of which lands the HIP on the boundary). With ``d <= R2 - R1`` and
  ``d <= R1``, one move can take the proxy neither from free space past R1 nor from
  contact through the points, as long as the cloud's gaps are narrower than about 2 R1
  (true of a ToF cloud; the 397-point bunny needs R1 = 8 mm). The step is validated
  against both.
- In contact with the HIP on the free side of the tangent plane (``<u, n> >= 0``), no
  tangential move can put the HIP on the cone, so the proxy moves towards the HIP as in
  free space: it lifts off.
- A free move never overshoots the HIP: the last one lands on it.
- Where no point lies between R1 and R3 (a proxy deep inside the cloud), the normal is
  the mean over all points within R3 instead; where the mean vector vanishes (a
  perfectly symmetric neighbourhood) there is no normal, and the proxy stays this tick.
- Settling: a move shorter than ``SETTLE`` (1 nm) counts as none.
- The state and normal reported are those of the proxy's last estimate: where it
  settled, or before its last move when the cone move ended the tick or the substep
  budget ran out.
- The proxy lives in world coordinates: a model shift or new geometry moves the points,
  not the proxy (a proxy then inside the points is entrenched and pushed out).

Our option ``surface = "plane"`` (the paper's behaviour is ``"points"``, the default): the
proxy rests on a plane fitted by least squares to the points within R3 of it, R2 above that
plane, and the cone of G.3 takes that plane's normal. G.1 then reads the state off the
proxy's height h over the plane (free: h > R2; entrenched: h < R1; else in contact), a free
move stops where it reaches R2, and after each tick a proxy in contact is put back at R2 above
the plane fitted where it ended. Why: with ``"points"`` the proxy may rest anywhere in the
band between R1 and R2, and while it slides it sinks in it (a move off the cloud's noisy
normal goes down as often as up, a proxy that rose past R2 falls back towards the HIP, one
that sank stays until R1): on the book-and-plank scene it sinks 4-6 mm within seconds of
sliding, so the surface the operator feels lies that much below the one the robot touches.
The plane is the model the remote side takes for k (its surface near the tool), so the two
sides then render and estimate against the same surface.

A limit of eq. (11) as published: the mean is over a ball cut off hard at R3, so where
that ball's rim cuts the sampling unevenly the normal tilts by a few degrees (below 5° on
the regular planes of the tests), and near the edge of a cloud it tilts outwards, so that
a proxy pressed near an edge slides off it.

The fast path queries the snapshot's KD-tree once for the points within ``R3 + margin``
of the proxy and keeps them while the proxy stays within ``margin`` of where it asked;
every substep then works on those few points with NumPy.
:func:`~.proxy_reference.render_reference` is the plain brute-force version it is tested
against.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from lagless.config import check, check_range, param
from lagless.errors import ConfigError

if TYPE_CHECKING:  # the cloud model imports the proxy
    from lagless.systems.pointcloud.cloud_model import CloudModel, CloudSnapshot

__all__ = ["SETTLE", "SURFACES", "CloudProxy", "CloudProxyParams", "CloudRenderState", "ContactState"]

FloatArray = npt.NDArray[np.float64]

SETTLE = 1e-9
"""A proxy move shorter than this [m] counts as none: the proxy has settled."""
_DEGENERATE = 1e-9  # a normal sum shorter than this (per point averaged) is no direction [-]
_CACHE_MARGIN = 0.5  # the neighbour cache's margin, in units of R3 [-]
_TINY = 1e-300  # floor of a squared distance before its square root [m^2]
_NO_POINTS: FloatArray = np.empty((0, 3))
_NO_DISTANCES: FloatArray = np.empty(0)
_Vec3 = tuple[float, float, float]
_PlaneFit = tuple[_Vec3, _Vec3]  # a plane's unit normal and a point on it, world frame [m]
_PLANE_REUSE = 2.5e-4  # plane mode: a fit serves while the proxy stays this near [m]
SURFACES = ("points", "plane")
"""What the proxy rests on (see the module docstring)."""


class ContactState(enum.IntEnum):
    """The proxy's state, G.1 of the point-cloud paper."""

    FREE = 0
    CONTACT = 1
    ENTRENCHED = 2


class CloudRenderState(NamedTuple):
    """One rendering tick.

    force: the force to display, eq. (12), scaled to the device limit (3,) [N]
    proxy: the proxy centre after the tick (3,) [m]
    state: the proxy's state where it settled (or before its last move, if the substep
        budget ran out)
    normal: the surface normal of eq. (11) there (3,) [-], unit; zeros in free space or
        where it is undefined
    substeps: the moves the proxy made this tick
    """

    force: FloatArray
    proxy: FloatArray
    state: ContactState
    normal: FloatArray
    substeps: int


@dataclasses.dataclass(frozen=True)
class CloudProxyParams:
    """The point-cloud proxy's parameters (Sec. III-G); defaults as in the paper where it
    gives them (k0, µ0 and R2 - R1), else chosen for a 160 x 120 ToF cloud at 0.5-1 m
    (points 3-7 mm apart)."""

    stiffness: float = param(2000.0, "N/m", "spring k between proxy and HIP, eq. (12)", low=1.0, high=1e6)
    friction: float = param(
        0.15, "-", "friction coefficient µ; the cone's half-angle is atan(µ)", low=0.0, high=10.0
    )
    r1: float = param(
        0.002, "m", "proxy radius R1: a point within it makes the proxy entrenched", low=1e-4, high=0.1
    )
    band: float = param(0.005, "m", "contact band R2 - R1, just above the cloud's noise", low=1e-4, high=0.1)
    r3: float = param(
        0.015, "m", "radius R3 of the points averaged for the normal, eq. (11)", low=1e-4, high=0.5
    )
    step: float = param(0.0005, "m", "step size d of one proxy move", low=1e-6, high=0.1)
    max_substeps: int = param(20, "-", "proxy moves per tick at most", low=1, high=1000)
    max_force: float = param(
        12.0, "N", "device force limit; a larger force is scaled down", low=1e-3, high=1e4
    )
    surface: str = param(
        "points",
        "-",
        "points (Sec. III-G: in the band R1..R2 of the points) or plane (R2 above a plane fit within R3)",
        choices=SURFACES,
    )

    def __post_init__(self) -> None:
        check(self)
        if self.r3 < self.r2:
            raise ConfigError(f"r3={self.r3:g} m must be at least R2 = r1 + band = {self.r2:g} m")
        if self.step > min(self.band, self.r1):
            raise ConfigError(
                f"step={self.step:g} m must not exceed r1={self.r1:g} m or band={self.band:g} m (pop-through)"
            )

    @property
    def r2(self) -> float:
        """R2 = R1 + the contact band [m]."""
        return self.r1 + self.band


class CloudProxy:
    """Renders the newest snapshot of ``model`` with the proxy of Sec. III-G.

    model: the point-cloud model; :meth:`render` reads its snapshot once per tick
    params: the proxy's parameters; :meth:`set_stiffness` and :meth:`set_friction`
        change k and µ afterwards (parameter blending), :attr:`params` keeps the initial ones
    """

    def __init__(self, model: CloudModel, params: CloudProxyParams | None = None) -> None:
        self.model = model
        self.params = params or CloudProxyParams()
        p = self.params
        self._k = p.stiffness
        self._mu = p.friction
        self._r1sq, self._r2sq, self._r3sq = p.r1**2, p.r2**2, p.r3**2
        margin = _CACHE_MARGIN * p.r3
        self._margin_sq = margin**2
        self._reach = p.r3 + margin  # the radius of the cached ball [m]
        self._proxy: list[float] | None = None
        self._cache_tree: cKDTree | None = None
        self._cache_center = (math.inf, math.inf, math.inf)
        self._near: FloatArray = np.empty((0, 3))  # the cached points, minus the cache centre [m]
        self._near_sq: FloatArray = np.empty(0)  # their squared norms [m^2]
        self._last: CloudRenderState | None = None
        self._on_plane = p.surface == "plane"
        self._height = math.inf  # plane mode: the proxy's height over the last plane fitted [m]
        self._reuse_sq = _PLANE_REUSE**2
        self._plane_fit: tuple[object, list[float], _PlaneFit | None] | None = None

    @property
    def stiffness(self) -> float:
        """The k now rendered [N/m]."""
        return self._k

    @property
    def friction(self) -> float:
        """The µ now rendered [-]."""
        return self._mu

    @property
    def proxy(self) -> FloatArray | None:
        """The proxy centre [m], None before the first valid tick."""
        return None if self._proxy is None else np.array(self._proxy)

    def set_stiffness(self, stiffness: float) -> None:
        """Render with spring ``stiffness`` k [N/m] from the next tick on."""
        check_range("stiffness [N/m]", stiffness, 0.0, 1e6)
        self._k = float(stiffness)

    def set_friction(self, friction: float) -> None:
        """Render with friction coefficient ``friction`` µ [-] from the next tick on."""
        check_range("friction coefficient [-]", friction, 0.0, 10.0)
        self._mu = float(friction)

    def reset(self, position: npt.ArrayLike | None = None) -> None:
        """Put the proxy at ``position`` [m] (None: at the HIP of the next tick)."""
        if position is None:
            self._proxy = None
            return
        xyz = np.asarray(position, dtype=np.float64).reshape(-1).tolist()
        if len(xyz) != 3 or not all(math.isfinite(c) for c in xyz):
            raise ConfigError(f"a proxy position must be 3 finite numbers [m], got {position!r}")
        self._proxy = xyz

    def classify(self, position: npt.ArrayLike) -> tuple[ContactState, FloatArray]:
        """The state (G.1) and normal (eq. (11); zeros if none) of a proxy centred at
        ``position`` [m] in the current snapshot; moves nothing."""
        xyz = np.asarray(position, dtype=np.float64).reshape(-1).tolist()
        snap = self.model.current()
        if snap.size == 0 or len(xyz) != 3 or not all(math.isfinite(c) for c in xyz):
            return ContactState.FREE, np.zeros(3)
        state, normal = self._state(snap, xyz)
        return state, np.zeros(3) if normal is None else np.array(normal)

    def render(self, position: npt.ArrayLike) -> CloudRenderState:
        """One 1 kHz tick for the HIP at ``position`` (3,) [m]: move the proxy, return the
        force. A non-finite position gives zero force and leaves the proxy where it is
        (at the origin, if there is none yet)."""
        h = np.asarray(position, dtype=np.float64).reshape(-1).tolist()
        if len(h) != 3:
            raise ConfigError(f"a HIP position must be 3 numbers [m], got {position!r}")
        hx, hy, hz = h
        if not (math.isfinite(hx) and math.isfinite(hy) and math.isfinite(hz)):
            return self._idle()
        snap = self.model.current()  # once per tick: the tick sees one whole snapshot
        if snap.size == 0:  # no model: free space, the proxy is the HIP
            self._proxy = h
            return self._finish(h, h, ContactState.FREE, None, 0)
        p = list(self._proxy) if self._proxy is not None else list(h)
        moves = 0
        state, normal = ContactState.FREE, None
        for _ in range(self.params.max_substeps):
            state, normal = self._state(snap, p)
            s, final = self._move(state, normal, p, h)
            if s is None:
                break
            p[0] += s[0]
            p[1] += s[1]
            p[2] += s[2]
            moves += 1
            if final:
                break
        if self._on_plane and state is not ContactState.FREE:
            self._rest_on_plane(snap, p, h)
        if not all(math.isfinite(c) for c in p):  # an absurd HIP far beyond any device: keep the proxy
            return self._idle()
        self._proxy = p
        return self._finish(p, h, state, normal, moves)

    # --- the algorithm -------------------------------------------------------------------

    def _move(
        self, state: ContactState, normal: tuple[float, float, float] | None, p: list[float], h: list[float]
    ) -> tuple[tuple[float, float, float] | None, bool]:
        """The move ``s`` of G.3 (None: the proxy stays), and whether it ends the tick."""
        d = self.params.step
        ux, uy, uz = h[0] - p[0], h[1] - p[1], h[2] - p[2]  # u = x_m - x_p
        if state is ContactState.FREE:
            if self._on_plane and normal is not None:
                return self._towards_plane(ux, uy, uz, normal, d)
            return _towards(ux, uy, uz, d), False
        if normal is None:  # decision: no normal, no move
            return None, True
        nx, ny, nz = normal
        if state is ContactState.ENTRENCHED:
            return (d * nx, d * ny, d * nz), False  # s = d n, G.3
        un = ux * nx + uy * ny + uz * nz
        if un >= 0.0:  # decision: the HIP is on the free side, lift off towards it
            return _towards(ux, uy, uz, d), False
        tx, ty, tz = ux - un * nx, uy - un * ny, uz - un * nz  # u_t, tangential
        t = math.sqrt(tx * tx + ty * ty + tz * tz)
        excess = t - self._mu * -un  # beyond the cone: |u_t| - µ depth, friction cone of [40]
        if not excess > SETTLE:
            return None, True  # inside the friction cone: the proxy sticks
        if excess <= d:  # the HIP lands on the cone's boundary: decision, that ends the tick
            scale = excess / t
            return (scale * tx, scale * ty, scale * tz), True
        scale = d / t  # decision: at most d per move, the rest in the next substeps
        return (scale * tx, scale * ty, scale * tz), False  # along v = u_t / |u_t|

    def _state(
        self, snap: CloudSnapshot, p: list[float]
    ) -> tuple[ContactState, tuple[float, float, float] | None]:
        """G.1 and the normal for a proxy at ``p`` [m]: from the points (eq. (11)) or the plane."""
        if not self._on_plane:
            return self._classify(snap, p)
        plane = self._plane(snap, p)
        if plane is None:
            self._height = math.inf
            return ContactState.FREE, None
        normal, self._height = plane
        if self._height > self.params.r2 + SETTLE:
            return ContactState.FREE, normal
        if self._height < self.params.r1:
            return ContactState.ENTRENCHED, normal
        return ContactState.CONTACT, normal

    def _plane(self, snap: CloudSnapshot, p: list[float]) -> tuple[tuple[float, float, float], float] | None:
        """The least-squares plane of the points within R3 of ``p`` [m]: its unit normal towards
        ``p`` and the height of ``p`` over it [m]; None with fewer than 3 points. The fit is
        reused while ``p`` stays within 0.25 mm of where it was made (same snapshot)."""
        cached = self._plane_fit
        if (
            cached is not None
            and cached[0] is snap
            and (p[0] - cached[1][0]) ** 2 + (p[1] - cached[1][1]) ** 2 + (p[2] - cached[1][2]) ** 2
            <= self._reuse_sq
        ):
            fit = cached[2]
        else:
            fit = self._fit_plane(snap, p)
            self._plane_fit = (snap, list(p), fit)
        if fit is None:
            return None
        (nx, ny, nz), (cx, cy, cz) = fit
        height = (p[0] - cx) * nx + (p[1] - cy) * ny + (p[2] - cz) * nz
        if height < 0.0:
            return (-nx, -ny, -nz), -height
        return (nx, ny, nz), height

    def _fit_plane(self, snap: CloudSnapshot, p: list[float]) -> _PlaneFit | None:
        """The plane of the points within R3 of ``p`` [m]: its unit normal (either sign) and the
        points' centroid, world frame; None with fewer than 3 points."""
        ox, oy, oz = snap.offset.tolist()
        self._refresh(snap, p[0] - ox, p[1] - oy, p[2] - oz)
        near, nn = self._near, self._near_sq
        if near.shape[0] < 3:
            return None
        cx, cy, cz = self._cache_center
        q = np.array((p[0] - ox - cx, p[1] - oy - cy, p[2] - oz - cz))  # q - c
        within = nn - 2.0 * (near @ q) <= self._r3sq - float(q @ q)
        points = near[within]
        if points.shape[0] < 3:
            return None
        centre = points.mean(axis=0)
        spread = points - centre
        _, vectors = np.linalg.eigh(spread.T @ spread)
        nx, ny, nz = vectors[:, 0].tolist()  # the direction of least spread
        mx, my, mz = centre.tolist()
        return (nx, ny, nz), (mx + cx + ox, my + cy + oy, mz + cz + oz)

    def _towards_plane(
        self, ux: float, uy: float, uz: float, normal: tuple[float, float, float], d: float
    ) -> tuple[tuple[float, float, float] | None, bool]:
        """Plane mode, free: the move towards the HIP of G.3, stopped where it reaches R2 over the
        plane (that ends the tick's free fall; the proxy is then in contact)."""
        move = _towards(ux, uy, uz, d)
        if move is None:
            return None, True
        down = -(move[0] * normal[0] + move[1] * normal[1] + move[2] * normal[2])  # towards the plane
        room = self._height - self.params.r2
        if down <= room:
            return move, False
        scale = max(room, 0.0) / down
        return (scale * move[0], scale * move[1], scale * move[2]), False

    def _rest_on_plane(self, snap: CloudSnapshot, p: list[float], h: list[float]) -> None:
        """Plane mode, after the tick's moves: a proxy in contact goes back to R2 over the plane
        fitted where it ended, unless the HIP lies above that height (then it lifts off)."""
        plane = self._plane(snap, p)
        if plane is None:
            return
        (nx, ny, nz), height = plane
        rise = self.params.r2 - height
        hip_height = height + (h[0] - p[0]) * nx + (h[1] - p[1]) * ny + (h[2] - p[2]) * nz
        if hip_height >= self.params.r2 or abs(rise) <= SETTLE:
            return
        p[0] += rise * nx
        p[1] += rise * ny
        p[2] += rise * nz

    def _classify(
        self, snap: CloudSnapshot, p: list[float]
    ) -> tuple[ContactState, tuple[float, float, float] | None]:
        """G.1 and eq. (11) for a proxy at ``p`` (world) [m].

        Distances are computed from the cached points as ``|x_i - c|^2 - 2 (x_i - c) .
        (q - c) + |q - c|^2`` (``c`` the cache centre, ``q`` the proxy in the model's frame):
        one matrix-vector product instead of an (M, 3) difference, the same numbers up
        to rounding.
        """
        ox, oy, oz = snap.offset.tolist()
        self._refresh(snap, p[0] - ox, p[1] - oy, p[2] - oz)
        near, nn = self._near, self._near_sq
        if near.shape[0] == 0:
            return ContactState.FREE, None
        cx, cy, cz = self._cache_center
        qx, qy, qz = p[0] - ox - cx, p[1] - oy - cy, p[2] - oz - cz  # q - c
        qq = qx * qx + qy * qy + qz * qz
        e = nn + near @ np.array((-2.0 * qx, -2.0 * qy, -2.0 * qz))  # |x_p - x_i|^2 - qq
        closest = float(e.min()) + qq
        if closest >= self._r2sq:
            return ContactState.FREE, None
        state = ContactState.ENTRENCHED if closest < self._r1sq else ContactState.CONTACT
        within = e <= self._r3sq - qq
        ring = within & (e >= self._r1sq - qq)  # between R1 and R3, eq. (11)
        count = int(np.count_nonzero(ring))
        if count == 0:  # decision: nothing between R1 and R3, use all within R3
            ring = within & (e > -qq)
            count = int(np.count_nonzero(ring))
            if count == 0:
                return state, None
        weight = ring / np.sqrt(np.maximum(e + qq, _TINY))  # 1 / |x_p - x_i| on the ring, else 0
        total = float(weight.sum())
        vx, vy, vz = (weight @ near).tolist()
        # sum of (x_p - x_i) / |x_p - x_i| = total (q - c) - sum of weight (x_i - c), eq. (11)
        sx, sy, sz = total * qx - vx, total * qy - vy, total * qz - vz
        norm = math.sqrt(sx * sx + sy * sy + sz * sz)
        if not norm > _DEGENERATE * count:
            return state, None
        return state, (sx / norm, sy / norm, sz / norm)  # n = n / |n|, eq. (11)

    def _refresh(self, snap: CloudSnapshot, qx: float, qy: float, qz: float) -> None:
        """Make sure the cache holds every point within R3 of ``q`` [m] (model frame): it
        holds the points within R3 + margin of its centre, kept while ``q`` stays within
        the margin of that centre and the snapshot's tree is the same."""
        cx, cy, cz = self._cache_center
        dx, dy, dz = qx - cx, qy - cy, qz - cz
        if self._cache_tree is snap.tree and dx * dx + dy * dy + dz * dz <= self._margin_sq:
            return
        tree = snap.tree
        assert tree is not None
        self._cache_center = (qx, qy, qz)
        self._cache_tree = tree
        reach = self._reach
        if not (
            tree.mins[0] - reach <= qx <= tree.maxes[0] + reach
            and tree.mins[1] - reach <= qy <= tree.maxes[1] + reach
            and tree.mins[2] - reach <= qz <= tree.maxes[2] + reach
        ):  # far from the whole cloud (also where a query would overflow): nothing near
            self._near, self._near_sq = _NO_POINTS, _NO_DISTANCES
            return
        q = np.array((qx, qy, qz))
        index = tree.query_ball_point(q, reach, return_sorted=False)
        near = snap.points.take(np.fromiter(index, dtype=np.intp, count=len(index)), axis=0) - q
        self._near = near
        self._near_sq = np.einsum("ij,ij->i", near, near)

    def _finish(
        self,
        p: list[float],
        h: list[float],
        state: ContactState,
        normal: tuple[float, float, float] | None,
        moves: int,
    ) -> CloudRenderState:
        k = self._k
        fx, fy, fz = k * (p[0] - h[0]), k * (p[1] - h[1]), k * (p[2] - h[2])  # f_m = k (x_p - x_m), eq. (12)
        magnitude = math.hypot(fx, fy, fz)
        if magnitude > self.params.max_force:
            scale = self.params.max_force / magnitude
            fx, fy, fz = fx * scale, fy * scale, fz * scale
        if not magnitude < math.inf:
            fx = fy = fz = 0.0
        out = CloudRenderState(
            np.array((fx, fy, fz)),
            np.array(p),
            state,
            np.zeros(3) if normal is None or state is ContactState.FREE else np.array(normal),
            moves,
        )
        self._last = out
        return out

    def _idle(self) -> CloudRenderState:
        """Zero force, the proxy where it is."""
        proxy = np.zeros(3) if self._proxy is None else np.array(self._proxy)
        last = self._last
        state = ContactState.FREE if last is None else last.state
        normal = np.zeros(3) if last is None else last.normal.copy()
        return CloudRenderState(np.zeros(3), proxy, state, normal, 0)


def _towards(ux: float, uy: float, uz: float, d: float) -> tuple[float, float, float] | None:
    """A free move towards the HIP: d along ``u``, or onto the HIP if it is nearer (G.3)."""
    length = math.hypot(ux, uy, uz)
    if not length > SETTLE:
        return None
    if length <= d:
        return ux, uy, uz
    scale = d / length
    return scale * ux, scale * uy, scale * uz  # s = d u / |u|, G.3
