"""The remote robot's controllers that more than one system uses.

:class:`CartesianController` is the tool's Cartesian impedance (PD) controller with gravity
compensation and per-axis force limits; :class:`CartesianGains` holds its parameters.
"""

from lagless.control.cartesian import CartesianController, CartesianGains

__all__ = ["CartesianController", "CartesianGains"]
