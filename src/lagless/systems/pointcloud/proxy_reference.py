"""The point-cloud proxy of Sec. III-G written plainly: the oracle of the fast one.

:func:`render_reference` does one tick of the same algorithm as
:meth:`~lagless.systems.pointcloud.proxy.CloudProxy.render` (see :mod:`lagless.systems.pointcloud.proxy`
for the algorithm and its decisions) the straightforward way: before every move it
computes the distance from the proxy to every point of the cloud, with no KD-tree and no
cache, and it works on NumPy 3-vectors throughout. It is a pure function of the previous
proxy position, so a test can run it beside a :class:`~lagless.systems.pointcloud.proxy.CloudProxy`
tick by tick, and ``lagless bench`` measures it beside the fast path.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lagless.systems.pointcloud.proxy import SETTLE, CloudProxyParams, CloudRenderState, ContactState

__all__ = ["classify_reference", "render_reference"]

FloatArray = npt.NDArray[np.float64]


def classify_reference(
    points: FloatArray, proxy: FloatArray, params: CloudProxyParams
) -> tuple[ContactState, FloatArray | None]:
    """The state (G.1) and normal (eq. (11), None if undefined) of a proxy centred at
    ``proxy`` (3,) [m] among ``points`` (N, 3) [m] (world frame)."""
    if len(points) == 0:
        return ContactState.FREE, None
    to_proxy = proxy - points  # x_p - x_i
    dist2 = np.sum(to_proxy * to_proxy, axis=1)  # squared distances, compared with squared radii
    if not np.any(dist2 < params.r2**2):
        return ContactState.FREE, None
    state = ContactState.ENTRENCHED if np.any(dist2 < params.r1**2) else ContactState.CONTACT
    between = (dist2 >= params.r1**2) & (dist2 <= params.r3**2)  # between R1 and R3, eq. (11)
    if not np.any(between):
        between = (dist2 > 0.0) & (dist2 <= params.r3**2)
    if not np.any(between):
        return state, None
    units = to_proxy[between] / np.sqrt(dist2[between])[:, None]
    mean = units.mean(axis=0)  # n = 1/K sum (x_p - x_i) / |x_p - x_i|, eq. (11)
    norm = float(np.linalg.norm(mean))
    if not norm > 1e-9:
        return state, None
    return state, mean / norm  # n = n / |n|, eq. (11)


def _towards(u: FloatArray, d: float) -> FloatArray | None:
    length = float(np.linalg.norm(u))
    if not length > SETTLE:
        return None
    return u if length <= d else d * u / length  # s = d u / |u|, G.3


def _move(
    state: ContactState, normal: FloatArray | None, u: FloatArray, d: float, friction: float
) -> tuple[FloatArray | None, bool]:
    """The move (None: stay) and whether it ends the tick."""
    if state is ContactState.FREE:
        return _towards(u, d), False
    if normal is None:
        return None, True
    if state is ContactState.ENTRENCHED:
        return d * normal, False  # s = d n, G.3
    un = float(u @ normal)
    if un >= 0.0:
        return _towards(u, d), False
    tangential = u - un * normal
    t = float(np.linalg.norm(tangential))
    excess = t - friction * -un  # friction cone [40]: stick while |u_t| <= µ depth
    if not excess > SETTLE:
        return None, True
    if excess <= d:  # onto the cone's boundary, which ends the tick
        return excess * tangential / t, True
    return d * tangential / t, False


def render_reference(
    params: CloudProxyParams,
    points: FloatArray,
    proxy: FloatArray | None,
    position: FloatArray,
    *,
    stiffness: float | None = None,
    friction: float | None = None,
) -> CloudRenderState:
    """One tick: the proxy after ``proxy`` (None: start at the HIP) is dragged towards the
    HIP at ``position`` (3,) [m] among ``points`` (N, 3) [m] (world frame), and the force
    of eq. (12). ``stiffness`` [N/m] and ``friction`` [-] default to ``params``'."""
    k = params.stiffness if stiffness is None else stiffness
    mu = params.friction if friction is None else friction
    hip = np.asarray(position, dtype=np.float64)
    if not np.all(np.isfinite(hip)):
        return CloudRenderState(
            np.zeros(3), np.zeros(3) if proxy is None else proxy.copy(), ContactState.FREE, np.zeros(3), 0
        )
    if len(points) == 0:
        return CloudRenderState(np.zeros(3), hip.copy(), ContactState.FREE, np.zeros(3), 0)
    p = hip.copy() if proxy is None else np.array(proxy, dtype=np.float64)
    state, normal, moves = ContactState.FREE, None, 0
    for _ in range(params.max_substeps):
        state, normal = classify_reference(points, p, params)
        s, final = _move(state, normal, hip - p, params.step, mu)
        if s is None:
            break
        p = p + s
        moves += 1
        if final:
            break
    force = k * (p - hip)  # f_m = k (x_p - x_m), eq. (12)
    magnitude = float(np.linalg.norm(force))
    if magnitude > params.max_force:
        force = force * (params.max_force / magnitude)
    shown = np.zeros(3) if normal is None or state is ContactState.FREE else normal
    return CloudRenderState(force, p, state, shown, moves)
