"""The remote robot's controllers.

:class:`CartesianController` is the tool's Cartesian impedance (PD) controller with gravity
compensation and per-axis force limits; :class:`CartesianGains` holds its parameters.
:class:`ArmKinematics` is the planar arm's nominal rigid kinematics and
:class:`ArmForceController` its transposed-Jacobian force controller.
"""

from lagless.control.arm import ArmForceController, ArmKinematics
from lagless.control.cartesian import CartesianController, CartesianGains

__all__ = ["ArmForceController", "ArmKinematics", "CartesianController", "CartesianGains"]
