"""The remote side's sensors: they read the world, as a real robot's sensors would.

:class:`ForceSensor` measures the force on the tool (bias, noise, tare); :class:`Encoders`
give the tool's position and velocity from quantised joint encoders. The camera models
(:mod:`.camera`) and the incremental ray cast (:mod:`.raycast`) serve every camera: the
planar system's stereo camera and the point-cloud system's ToF camera.
"""

from lagless.sensors.encoders import Encoders, IdealEncoders
from lagless.sensors.force import ForceSensor

__all__ = ["Encoders", "ForceSensor", "IdealEncoders"]
