"""Fluid forces on a grain (numba; PHYSICS.md §3.4).

Drag laws are small named strategies selected by a code:

=======================  ====  ==========================================
``drag_law``             code  ``C_D(Re)``
=======================  ====  ==========================================
``"dallavalle"``         0     ``0.44 + 24.4 / Re`` (YADE HydroForceEngine)
``"schiller_naumann"``   1     ``24 / Re (1 + 0.15 Re**0.687)``
``"constant"``           2     ``drag_coefficient`` (0.76: spheres in a bed)
=======================  ====  ==========================================

The drag is the quadratic law integrated over the exposed height of the grain,
``F = 1/2 rho C_D \\int |u_rel| u_rel 2 sqrt(r**2 - (z - z_i)**2) dz`` with
``u_rel(z) = (U_r(z) - v_x, -v_y, -v_z)``, from ``max(z_i - r, z_d + z0)`` to
``z_i + r`` [choice].  Its streamwise part is PHYSICS.md §3.4's
``F_x = 1/2 rho C_D \\int |U_r - v_x| (U_r - v_x) w dz`` when the grain moves
only streamwise; across and up it gives ``-1/2 rho C_D A_exp |v| v`` in still
water, where the split form ``|v_perp| v_perp`` would under-damp oblique motion.
With ``z = z_i + r sin(theta)`` the chord weight becomes ``2 r**2 cos(theta)**2``, smooth in ``theta``; four
Gauss-Legendre points in ``theta``, with the weights normalised so that they
give the exposed area ``A_exp`` exactly, carry the integral (exact for uniform
flow).  With ``centre_only`` (YADE's HydroForceEngine) the velocity at the
grain centre stands for the whole profile.
``C_D`` is taken at the Reynolds number of the rms relative speed over the
exposed area, ``sqrt(<|u_rel|**2>)`` [choice]: it is
``|U - v|`` in a uniform stream, and stays finite for a grain whose centre lies
below the datum (where ``U_r(z_i) - v_x`` of PHYSICS.md §3.4 is zero and
``C_D`` would diverge).

Examples
--------
>>> round(drag_coefficient(100.0, DRAG_LAWS["dallavalle"], 0.0), 3)
0.684
>>> round(exposed_area(0.0, 1.0, 0.0), 6)      # a unit sphere with its lower half hidden: pi / 2
1.570796
"""

import math

import numpy as np
from numba import njit

from .flow import FLOW_UNIFORM, profile_velocity, shelter_at
from .unmanaged import njit_uncounted

DRAG_LAWS = {"dallavalle": 0, "schiller_naumann": 1, "constant": 2}
# C_D = c0 + c1 / Re: the drag of a grain at rest is a f|f| + b f in the factor f of the flow
QUADRATIC_IN_FACTOR = (DRAG_LAWS["dallavalle"], DRAG_LAWS["constant"])

_GL_X = np.array([-0.8611363115940526, -0.3399810435848563, 0.3399810435848563, 0.8611363115940526])
_GL_W = np.array([0.3478548451374538, 0.6521451548625461, 0.6521451548625461, 0.3478548451374538])
# the nodes of a fully exposed sphere (theta from -pi/2 to pi/2): sin(theta_k) and
# the weights w_k cos(theta_k)**2, worked out once
_FULL_SIN = np.sin(0.5 * np.pi * _GL_X)
_FULL_W = _GL_W * np.cos(0.5 * np.pi * _GL_X) ** 2


@njit_uncounted
def drag_coefficient(re, law, constant):
    """Drag coefficient of a sphere at particle Reynolds number ``re``."""
    if law == 2:
        return constant
    re = max(re, 1e-12)
    if law == 1:
        return 24.0 / re * (1.0 + 0.15 * re**0.687)
    return 0.44 + 24.4 / re


@njit_uncounted
def _theta_low(zc, r, z_bed):
    s = (z_bed - zc) / r
    if s <= -1.0:
        return -0.5 * math.pi
    if s >= 1.0:
        return 0.5 * math.pi
    return math.asin(s)


@njit(cache=True)
def exposed_area(zc, r, z_bed):
    """Frontal area (m**2) of a sphere of radius ``r`` at ``zc`` above height ``z_bed``."""
    t = _theta_low(zc, r, z_bed)
    return r * r * (0.5 * math.pi - t - math.sin(t) * math.cos(t))


@njit_uncounted
def _lift(zc, r, z_bed, vx, factor, kind, u_uniform, u_star, z_d, z0, row, off, nterm, rho, cl, area):
    """``1/2 rho C_L A [(U_top - v_x)**2 - (U_bot - v_x)**2]`` (Wiberg & Smith 1985)."""
    u_top = factor * profile_velocity(zc + r, kind, u_uniform, u_star, z_d, z0) * shelter_at(zc + r, row, off, nterm)
    u_bot = factor * profile_velocity(z_bed, kind, u_uniform, u_star, z_d, z0) * shelter_at(z_bed, row, off, nterm)
    return 0.5 * rho * cl * area * ((u_top - vx) ** 2 - (u_bot - vx) ** 2)


@njit_uncounted
def fluid_force(zc, r, vx, vy, vz, factor, kind, u_uniform, u_star, z_d, z0, row, off, nterm, rho, nu, law,
                cd_const, centre_only, lift_coefficient):
    """Drag (and lift if ``lift_coefficient > 0``) on a grain at height ``zc`` moving at ``v``.

    ``factor`` is the turbulent multiplier ``1 + A f``; the sheltering terms
    are ``row[off:off + 3 nterm]`` (see :mod:`~landlab_bedload_dns.flow`).
    ``kind`` selects the uniform stream ``u_uniform`` (whole grain exposed) or
    the log law with friction velocity ``u_star`` over datum ``z_d``.
    """
    if kind == FLOW_UNIFORM:
        return uniform_flow_force(zc, r, vx, vy, vz, factor, u_uniform, row, off, nterm, rho, nu, law, cd_const,
                                  lift_coefficient)
    full = zc - r >= z_d + z0
    if full:
        z_bed = zc - r
        t_lo = -0.5 * math.pi
        area = math.pi * r * r
    else:
        z_bed = z_d + z0
        t_lo = _theta_low(zc, r, z_bed)
        if t_lo >= 0.5 * math.pi:
            return 0.0, 0.0, 0.0
        area = r * r * (0.5 * math.pi - t_lo - math.sin(t_lo) * math.cos(t_lo))
    vp2 = vy * vy + vz * vz
    if centre_only:
        tx, ty, tz, ts = _node_terms(zc, 1.0, z_bed, vx, vy, vz, vp2, factor, kind, u_uniform, u_star, z_d, z0,
                                     row, off, nterm)
        return _drag(0.0 + tx, 0.0 - ty, 0.0 - tz, 0.0 + ts, 0.0 + 1.0, zc, r, z_bed, vx, factor, kind, u_uniform,
                     u_star, z_d, z0, row, off, nterm, rho, nu, law, cd_const, lift_coefficient, area)
    ax = 0.0
    ay = 0.0
    az = 0.0
    sq = 0.0
    wsum = 0.0
    mid = 0.5 * (0.5 * math.pi + t_lo)
    span = 0.5 * (0.5 * math.pi - t_lo)
    for k in range(4):
        if full:
            w = _FULL_W[k]
            z = zc + r * _FULL_SIN[k]
        else:
            th = mid + span * _GL_X[k]
            c = math.cos(th)
            w = _GL_W[k] * c * c
            z = zc + r * math.sin(th)
        tx, ty, tz, ts = _node_terms(z, w, z_bed, vx, vy, vz, vp2, factor, kind, u_uniform, u_star, z_d, z0, row,
                                     off, nterm)
        ax += tx
        ay -= ty
        az -= tz
        sq += ts
        wsum += w
    return _drag(ax, ay, az, sq, wsum, zc, r, z_bed, vx, factor, kind, u_uniform, u_star, z_d, z0, row, off, nterm,
                 rho, nu, law, cd_const, lift_coefficient, area)


@njit_uncounted
def uniform_flow_force(zc, r, vx, vy, vz, factor, u_uniform, row, off, nterm, rho, nu, law, cd_const,
                       lift_coefficient):
    """:func:`fluid_force` in the uniform stream ``u_uniform``: one node at the centre, the whole grain exposed.

    A function of its own, so that the kernels of a still-water or
    uniform-flow run compile it without the log law's four nodes.
    """
    z_bed = zc - r
    area = math.pi * r * r
    if nterm == 0 and lift_coefficient <= 0.0:
        # unsheltered and without lift (every still-water run): the same sums with those terms known to be
        # absent, which numba compiles to less (the settling cloud of benchmarks/kernel.py 1.05x; the
        # three one-node sums of this module written through one helper instead: 1.05x slower)
        tx, ty, tz, ts = _node_terms(zc, 1.0, z_bed, vx, vy, vz, vy * vy + vz * vz, factor, FLOW_UNIFORM, u_uniform,
                                     0.0, 0.0, 0.0, row, 0, 0)
        return _drag(0.0 + tx, 0.0 - ty, 0.0 - tz, 0.0 + ts, 0.0 + 1.0, zc, r, z_bed, vx, factor, FLOW_UNIFORM,
                     u_uniform, 0.0, 0.0, 0.0, row, 0, 0, rho, nu, law, cd_const, 0.0, area)
    tx, ty, tz, ts = _node_terms(zc, 1.0, z_bed, vx, vy, vz, vy * vy + vz * vz, factor, FLOW_UNIFORM, u_uniform,
                                 0.0, 0.0, 0.0, row, off, nterm)
    return _drag(0.0 + tx, 0.0 - ty, 0.0 - tz, 0.0 + ts, 0.0 + 1.0, zc, r, z_bed, vx, factor, FLOW_UNIFORM,
                 u_uniform, 0.0, 0.0, 0.0, row, off, nterm, rho, nu, law, cd_const, lift_coefficient, area)


@njit_uncounted
def _node_terms(z, w, z_bed, vx, vy, vz, vp2, factor, kind, u_uniform, u_star, z_d, z0, row, off, nterm):
    """A quadrature node's share of the drag sums: ``w |u_rel| u_rel`` (x, then y and z without their sign) and
    ``w |u_rel|**2``."""
    u = 0.0
    if z >= z_bed:
        u = factor * profile_velocity(z, kind, u_uniform, u_star, z_d, z0) * shelter_at(z, row, off, nterm)
    rel = u - vx
    mag = math.sqrt(rel * rel + vp2)
    wm = w * mag
    return wm * rel, wm * vy, wm * vz, wm * mag


@njit_uncounted
def _drag(ax, ay, az, sq, wsum, zc, r, z_bed, vx, factor, kind, u_uniform, u_star, z_d, z0, row, off, nterm, rho, nu,
          law, cd_const, lift_coefficient, area):
    """The force from the node sums (``sq`` sets ``C_D``; ``wsum`` normalises to the area), lift added."""
    cd = drag_coefficient(math.sqrt(sq / wsum) * 2.0 * r / nu, law, cd_const)
    k_d = 0.5 * rho * cd * area / wsum
    fz = k_d * az
    if lift_coefficient > 0.0:
        fz += _lift(zc, r, z_bed, vx, factor, kind, u_uniform, u_star, z_d, z0, row, off, nterm, rho,
                    lift_coefficient, area)
    return k_d * ax, k_d * ay, fz


@njit(cache=True)
def exposure_factor(zc, r, u_star, z_d, z0, row, off, nterm):
    """``(U_r / U_0)**2 = int U_r**2 w dz / int U_0**2 w dz`` over the exposed height (§3.3).

    NaN for a grain with no exposed height.
    """
    z_bed = max(zc - r, z_d + z0)
    t_lo = _theta_low(zc, r, z_bed)
    if t_lo >= 0.5 * math.pi:
        return math.nan
    mid = 0.5 * (0.5 * math.pi + t_lo)
    span = 0.5 * (0.5 * math.pi - t_lo)
    num = 0.0
    den = 0.0
    for k in range(4):
        th = mid + span * _GL_X[k]
        c = math.cos(th)
        z = zc + r * math.sin(th)
        u0 = profile_velocity(z, 1, 0.0, u_star, z_d, z0)
        s = shelter_at(z, row, off, nterm)
        num += _GL_W[k] * c * c * (u0 * s) ** 2
        den += _GL_W[k] * c * c * u0 * u0
    return num / den if den > 0.0 else math.nan
