"""The operator's side of the device: haptic device models and simulated operators."""

from lagless.operators.contour import ContourOperator, Waypoint
from lagless.operators.device import DEVICE_PRESETS, DeviceParams, HapticDevice, device_preset
from lagless.operators.human import OperatorParams, Phase, SimulatedOperator, WallTask, minimum_jerk

__all__ = [
    "DEVICE_PRESETS",
    "ContourOperator",
    "DeviceParams",
    "HapticDevice",
    "OperatorParams",
    "Phase",
    "SimulatedOperator",
    "WallTask",
    "Waypoint",
    "device_preset",
    "minimum_jerk",
]
