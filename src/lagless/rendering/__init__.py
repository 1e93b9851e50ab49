"""Haptic rendering of local environment models."""

from lagless.rendering.plane_proxy import PlaneProxy, ProxyState

__all__ = [
    "PlaneProxy",
    "ProxyState",
]
