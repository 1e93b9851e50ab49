"""MuJoCo soft contact with an SI stiffness and damping: the one mapping every scene uses.

:func:`contact_solref` turns a wanted contact stiffness [N/m] and damping [N·s/m] into
MuJoCo's ``solref`` and ``solimp``, through the effective mass the contact row sees, at
the constant impedance :data:`CONTACT_IMPEDANCE`.
"""

from __future__ import annotations

import math

from lagless.config import check_range

__all__ = ["CONTACT_IMPEDANCE", "contact_solref"]


CONTACT_IMPEDANCE = 0.1
"""MuJoCo constraint impedance ``d`` of the wall contact, constant over penetration [-].

Small, so the contact behaves like the physical spring-damper wall: MuJoCo's soft contact
makes the tool look ``1 / (1 - d)`` times heavier while in contact (1.11 here) and passes a
fraction ``d`` of the applied force straight to the wall. The static stiffness is exact for
any ``d`` (see :func:`contact_solref`); the friction rows are kept hard by the scene's
``impratio`` and no-slip pass.
"""

_SOLIMP_WIDTH = 0.001  # unused with dmin == dmax, but must be positive [m]


def contact_solref(
    stiffness: float, damping: float, effective_mass: float, impedance: float
) -> tuple[tuple[float, float], tuple[float, float, float, float, float]]:
    """MuJoCo ``(solref, solimp)`` that give a contact the SI stiffness and damping wanted.

    stiffness: wanted static contact stiffness [N/m]; damping: wanted damping [N·s/m];
    effective_mass: the mass the contact's normal row sees, ``1 / A`` with ``A = J M⁻¹ Jᵀ``
    as MuJoCo's diagonal approximation computes it (``1 / body_invweight0`` of the moving
    body; armature included) [kg]; impedance: the constant impedance ``d``, in (0, 1) [-].
    Returns ``solref = (-k_ref, -b_ref)`` (MuJoCo's direct stiffness/damping form) and
    ``solimp = (d, d, width, 0.5, 2)`` (dmin = dmax = d, so d does not vary with penetration).
    """
    check_range("stiffness [N/m]", stiffness, 0.0, math.inf, low_open=True)
    check_range("damping [N·s/m]", damping, 0.0, math.inf)
    check_range("effective_mass [kg]", effective_mass, 0.0, math.inf, low_open=True)
    check_range("impedance [-]", impedance, 1e-4, 0.9999)
    # MuJoCo, negative solref: b = b_ref / dmax and k = k_ref * d / dmax**2, so with
    # dmin = dmax = d the reference acceleration is a_ref = -(b_ref v + k_ref r) / d, r the
    # signed distance (negative in penetration). The regulariser is R = (1 - d) / d * A, and
    # the normal force f = (a_ref - a0) / (A + R) = d m (a_ref - a0), m = 1 / A, gives the
    # constrained acceleration a1 = a0 + f / m, i.e.
    #     a1 + b_ref v + k_ref r = (1 - d) a0.
    # At rest (a1 = v = 0) the applied force m a0 is held by the wall with a0 = k_ref r / (1 - d):
    #     F = m k_ref / (1 - d) * |r|,   so   k_ref = K (1 - d) / m.
    # Written as a force balance, m / (1 - d) * a1 + B v + K r = m a0 with B = m b_ref / (1 - d):
    #     b_ref = B (1 - d) / m.
    d = impedance
    k_ref = stiffness * (1.0 - d) / effective_mass
    b_ref = damping * (1.0 - d) / effective_mass
    return (-k_ref, -b_ref), (d, d, _SOLIMP_WIDTH, 0.5, 2.0)
