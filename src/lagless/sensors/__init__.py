"""The remote side's sensors: they read the world, as a real robot's sensors would.

:class:`ForceSensor` measures the force on the tool (bias, noise, tare); :class:`Encoders`
give the tool's position and velocity from quantised joint encoders; :class:`StereoCamera`
ray casts disparity images (:class:`StereoParams`, :func:`default_camera_model`).
"""

from lagless.sensors.encoders import Encoders
from lagless.sensors.force import ForceSensor
from lagless.sensors.stereo import StereoCamera, StereoParams, default_camera_model

__all__ = ["Encoders", "ForceSensor", "StereoCamera", "StereoParams", "default_camera_model"]
