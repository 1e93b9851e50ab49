"""Haptic rendering of local environment models."""

from lagless.rendering.cloud_proxy import CloudProxy, CloudProxyParams, CloudRenderState, ContactState
from lagless.rendering.cloud_proxy_reference import classify_reference, render_reference
from lagless.rendering.force_protection import (
    ErrorCase,
    ModelShift,
    ModelShiftParams,
    ProtectedVelocity,
    ShiftStep,
    position_error_case,
    protect_velocity,
)
from lagless.rendering.plane_proxy import PlaneProxy, ProxyState

__all__ = [
    "CloudProxy",
    "CloudProxyParams",
    "CloudRenderState",
    "ContactState",
    "ErrorCase",
    "ModelShift",
    "ModelShiftParams",
    "PlaneProxy",
    "ProtectedVelocity",
    "ProxyState",
    "ShiftStep",
    "classify_reference",
    "position_error_case",
    "protect_velocity",
    "render_reference",
]
