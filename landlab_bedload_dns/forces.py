"""Fluid forces on a grain (numba): drag laws and the drag of a sphere.

Drag laws are small named strategies selected by a code (PHYSICS.md §3.4):

=================  ====  ==========================================
``drag_law``       code  ``C_D(Re)``
=================  ====  ==========================================
``"dallavalle"``   0     ``0.44 + 24.4 / Re`` (YADE HydroForceEngine)
``"schiller_naumann"`` 1 ``24 / Re (1 + 0.15 Re**0.687)``
``"constant"``     2     ``drag_coefficient`` (0.76: spheres in a bed)
=================  ====  ==========================================

Examples
--------
>>> round(drag_coefficient(100.0, DRAG_LAWS["dallavalle"], 0.0), 3)
0.684
"""

import math

from numba import njit

DRAG_LAWS = {"dallavalle": 0, "schiller_naumann": 1, "constant": 2}


@njit(cache=True)
def drag_coefficient(re, law, constant):
    """Drag coefficient of a sphere at particle Reynolds number ``re``."""
    if law == 2:
        return constant
    re = max(re, 1e-12)
    if law == 1:
        return 24.0 / re * (1.0 + 0.15 * re**0.687)
    return 0.44 + 24.4 / re


@njit(cache=True)
def sphere_drag(ux, uy, uz, radius, rho, nu, law, constant):
    """Drag force on a sphere of ``radius`` in fluid moving at ``u`` relative to it.

    ``F = 1/2 rho C_D(Re) pi r**2 |u| u`` with ``Re = |u| D / nu``.
    """
    speed = math.sqrt(ux * ux + uy * uy + uz * uz)
    if speed == 0.0:
        return 0.0, 0.0, 0.0
    cd = drag_coefficient(speed * 2.0 * radius / nu, law, constant)
    k = 0.5 * rho * cd * math.pi * radius * radius * speed
    return k * ux, k * uy, k * uz
