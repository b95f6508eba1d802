"""How a grain moves in each state (numba; PHYSICS.md §4): forces, masses, the midpoint integrators, normal forces.

FREE is integrated in Cartesian coordinates, ROLL1 on the support sphere with
parallel transport of the velocity, ROLL2 in the angle about the support axis
(the rotation of eqs 41-43), so constraints hold to round-off.
"""

import math

from .contacts import (
    add_scaled, cross, dot, groove_frame, groove_normal_forces, groove_rotate, min_image, norm, scale, sphere_project,
    sub, tangential_part, unit,
)
from .flow import FLOW_LOG_LAW, FLOW_UNIFORM, profile_velocity, shelter_at
from .forces import fluid_force, uniform_flow_force
from .layout import (
    G_DFACTOR, G_EXPOSED, G_FACTOR, G_FC_EPOCH, G_FC_F, G_FC_KEY, G_INERT, G_MADD, G_MASS, G_NSHEL, G_R, G_SHEL, G_VOL,
)
from .options import (
    P_CD, P_CENTRE, P_CL, P_DRAG_LAW, P_DRAG_ON, P_FC_EPOCH, P_FLOW_KIND, P_FLUID_ACC, P_GX, P_GY, P_GZ, P_MODE, P_NU,
    P_RHO, P_RHO_S, P_USTAR, P_UX, P_Z0, P_ZD,
)
from .states import FIXED, REST, ROLL1, ROLL2
from .unmanaged import njit_uncounted


# ------------------------------------------------------------------ states
@njit_uncounted
def is_stationary(s):
    """REST or FIXED: a grain that can carry others."""
    return s == REST or s == FIXED


# ------------------------------------------------------------------ forces
@njit_uncounted
def force_on(i, x, v, gconst, par):
    """Non-contact force on grain ``i`` at ``x`` moving at ``v``: weight, and drag if exposed.

    Within :func:`run_steps` the last force of each grain is kept with what it
    depends on: asked again for the same state (the end of one trial step is
    the start of the next; a rolling grain's normal force needs the force its
    integrator already took), it is returned without new drag integrals.
    """
    epoch = par[P_FC_EPOCH]
    if epoch > 0.0:
        if (gconst[i, G_FC_EPOCH] == epoch and gconst[i, G_FC_KEY] == x[0] and gconst[i, G_FC_KEY + 1] == x[1]
                and gconst[i, G_FC_KEY + 2] == x[2] and gconst[i, G_FC_KEY + 3] == v[0]
                and gconst[i, G_FC_KEY + 4] == v[1] and gconst[i, G_FC_KEY + 5] == v[2]
                and gconst[i, G_FC_KEY + 6] == gconst[i, G_FACTOR] and gconst[i, G_FC_KEY + 7] == gconst[i, G_DFACTOR]
                and gconst[i, G_FC_KEY + 8] == gconst[i, G_EXPOSED]):
            return (gconst[i, G_FC_F], gconst[i, G_FC_F + 1], gconst[i, G_FC_F + 2])
        f = _force_at(i, x, v, gconst[i, G_FACTOR], gconst, par)
        gconst[i, G_FC_EPOCH] = epoch
        gconst[i, G_FC_KEY], gconst[i, G_FC_KEY + 1], gconst[i, G_FC_KEY + 2] = x
        gconst[i, G_FC_KEY + 3], gconst[i, G_FC_KEY + 4], gconst[i, G_FC_KEY + 5] = v
        gconst[i, G_FC_KEY + 6] = gconst[i, G_FACTOR]
        gconst[i, G_FC_KEY + 7] = gconst[i, G_DFACTOR]
        gconst[i, G_FC_KEY + 8] = gconst[i, G_EXPOSED]
        gconst[i, G_FC_F], gconst[i, G_FC_F + 1], gconst[i, G_FC_F + 2] = f
        return f
    return _force_at(i, x, v, gconst[i, G_FACTOR], gconst, par)


@njit_uncounted
def _force_at(i, x, v, factor, gconst, par):
    """:func:`force_on` under the turbulent factor ``factor`` (the grain's own is ``gconst[i, G_FACTOR]``)."""
    vol = gconst[i, G_VOL]
    w = (par[P_RHO_S] - par[P_RHO]) * vol
    fx, fy, fz = w * par[P_GX], w * par[P_GY], w * par[P_GZ]
    if par[P_DRAG_ON] > 0.0 and gconst[i, G_EXPOSED] > 0.0:
        if par[P_FLOW_KIND] == FLOW_UNIFORM:        # (its own compiled path: still water runs the most steps)
            dx, dy, dz = uniform_flow_force(x[2], gconst[i, G_R], v[0], v[1], v[2], factor, par[P_UX],
                                            gconst[i], G_SHEL, int(gconst[i, G_NSHEL]), par[P_RHO], par[P_NU],
                                            int(par[P_DRAG_LAW]), par[P_CD], par[P_CL])
        else:
            dx, dy, dz = fluid_force(x[2], gconst[i, G_R], v[0], v[1], v[2], factor,
                                     int(par[P_FLOW_KIND]), par[P_UX], par[P_USTAR], par[P_ZD], par[P_Z0], gconst[i],
                                     G_SHEL, int(gconst[i, G_NSHEL]), par[P_RHO], par[P_NU], int(par[P_DRAG_LAW]),
                                     par[P_CD], par[P_CENTRE] > 0.0, par[P_CL])
        fx += dx
        fy += dy
        fz += dz
        if par[P_FLUID_ACC] > 0.0 and par[P_FLOW_KIND] == FLOW_LOG_LAW and gconst[i, G_DFACTOR] != 0.0:
            # (1 + C_m) rho V dU/dt at the centre, dU/dt = U0 S d(1 + A f)/dt
            u_c = profile_velocity(x[2], 1, 0.0, par[P_USTAR], par[P_ZD], par[P_Z0]) * \
                shelter_at(x[2], gconst[i], G_SHEL, int(gconst[i, G_NSHEL]))
            fx += (par[P_RHO] * vol + gconst[i, G_MADD]) * u_c * gconst[i, G_DFACTOR]
    return (fx, fy, fz)


@njit_uncounted
def translational_mass(i, gconst):
    return gconst[i, G_MASS] + gconst[i, G_MADD]


@njit_uncounted
def roll1_mass(i, gconst, par):
    """Tangential inertia on one support: ``m + m_a + I/r**2`` (roll) or ``m + m_a``."""
    m = gconst[i, G_MASS] + gconst[i, G_MADD]
    return m + gconst[i, G_INERT] if par[P_MODE] == 0 else m


@njit_uncounted
def roll2_mass(i, cos_half_gamma, gconst, par):
    """Inertia in a groove: ``m + m_a + I/(r cos(gamma/2))**2`` (roll) or ``m + m_a``."""
    m = gconst[i, G_MASS] + gconst[i, G_MADD]
    if par[P_MODE] != 0:
        return m
    return m + gconst[i, G_INERT] / (cos_half_gamma * cos_half_gamma)


# ------------------------------------------------------------------ geometry helpers
@njit_uncounted
def image_near(j, p, pos, length, width):
    """Centre of grain ``j`` at its periodic image nearest to ``p``."""
    return (p[0] + min_image(pos[j, 0] - p[0], length), p[1] + min_image(pos[j, 1] - p[1], width), pos[j, 2])


@njit_uncounted
def transport(vec, n0, n1):
    """Rotate ``vec`` by the smallest rotation that takes unit ``n0`` to ``n1``."""
    k = cross(n0, n1)
    s = norm(k)
    if s < 1e-15:
        return vec
    c = dot(n0, n1)
    kh = scale(1.0 / s, k)
    kv = cross(kh, vec)
    kd = dot(kh, vec) * (1.0 - c)
    return (vec[0] * c + kv[0] * s + kh[0] * kd, vec[1] * c + kv[1] * s + kh[1] * kd,
            vec[2] * c + kv[2] * s + kh[2] * kd)


@njit_uncounted
def groove_cos_half_gamma(x, c1, c2):
    """cos(gamma/2), gamma the angle between the two contact normals at ``x``."""
    n1 = unit(sub(x, c1))
    n2 = unit(sub(x, c2))
    return math.sqrt(max(0.5 * (1.0 + dot(n1, n2)), 1e-30))


# ------------------------------------------------------------------ integrators
@njit_uncounted
def integrate_free(i, x, v, f0, h, gconst, par):
    """Midpoint step of ``(m + m_a) dv/dt = F``; ``f0`` is the force at ``(x, v)``."""
    inv_m = 1.0 / translational_mass(i, gconst)
    xh = add_scaled(x, 0.5 * h, v)
    vh = add_scaled(v, 0.5 * h * inv_m, f0)
    fh = force_on(i, xh, vh, gconst, par)
    return add_scaled(x, h, vh), add_scaled(v, h * inv_m, fh)


@njit_uncounted
def free_position(i, x, v, f0, h, gconst):
    """Where :func:`integrate_free` puts the grain (the midpoint velocity needs no new force)."""
    inv_m = 1.0 / translational_mass(i, gconst)
    return add_scaled(x, h, add_scaled(v, 0.5 * h * inv_m, f0))


@njit_uncounted
def _roll1_acc(i, x, v, c, gconst, par, m_t):
    n = unit(sub(x, c))
    return scale(1.0 / m_t, tangential_part(force_on(i, x, v, gconst, par), n)), n


@njit_uncounted
def integrate_roll1(i, x, v, a0, c, big_r, h, gconst, par):
    """Midpoint step on the sphere of radius ``big_r`` about support centre ``c``.

    ``a0`` is the tangential acceleration at ``(x, v)``.  Positions are
    projected onto the sphere, velocities carried along it by parallel
    transport (so their magnitude is not lost to projection).
    """
    m_t = roll1_mass(i, gconst, par)
    n0, xh, nh, vh = _roll1_midpoint(x, v, a0, c, big_r, h)
    ah, _ = _roll1_acc(i, xh, vh, c, gconst, par, m_t)
    x1, n1 = sphere_project(add_scaled(x, h, vh), c, big_r)
    v1 = transport(add_scaled(transport(v, n0, nh), h, ah), nh, n1)
    return x1, tangential_part(v1, n1)


@njit_uncounted
def _roll1_midpoint(x, v, a0, c, big_r, h):
    """Normal at the start, then midpoint position, normal and velocity of :func:`integrate_roll1`."""
    n0 = unit(sub(x, c))
    xh, nh = sphere_project(add_scaled(x, 0.5 * h, v), c, big_r)
    vh = transport(add_scaled(v, 0.5 * h, a0), n0, nh)
    return n0, xh, nh, vh


@njit_uncounted
def roll1_position(x, v, a0, c, big_r, h):
    """Where :func:`integrate_roll1` puts the grain (no force at the midpoint needed)."""
    _, _, _, vh = _roll1_midpoint(x, v, a0, c, big_r, h)
    x1, _ = sphere_project(add_scaled(x, h, vh), c, big_r)
    return x1


@njit_uncounted
def _roll2_alpha(i, x0, xo, a_hat, xi, c1, c2, theta, omega, m_g, gconst, par):
    x = groove_rotate(x0, xo, c1, c2, theta)
    t_hat = cross(a_hat, scale(1.0 / xi, sub(x, xo)))
    v = scale(omega * xi, t_hat)
    f = force_on(i, x, v, gconst, par)
    return dot(f, t_hat) / (m_g * xi)


@njit_uncounted
def _roll2_start(i, x, v, c1, c2, r1, r2, gconst, par):
    xo, a_hat, xi, _ = groove_frame(c1, c2, r1, r2)
    t0 = cross(a_hat, scale(1.0 / xi, sub(x, xo)))
    omega = dot(v, t0) / xi
    m_g = roll2_mass(i, groove_cos_half_gamma(x, c1, c2), gconst, par)
    return xo, a_hat, xi, omega, m_g


@njit_uncounted
def integrate_roll2(i, x, v, al0, c1, c2, r1, r2, h, gconst, par):
    """Midpoint step in the angle theta about the axis through both supports.

    ``M_g xi theta'' = F_theta`` (eq 44), ``al0`` being theta'' at ``(x, v)``;
    the new centre is the rotation of eqs 41-43, so both contact distances
    hold to round-off.
    """
    xo, a_hat, xi, omega, m_g = _roll2_start(i, x, v, c1, c2, r1, r2, gconst, par)
    th_h = 0.5 * h * omega
    om_h = omega + 0.5 * h * al0
    al_h = _roll2_alpha(i, x, xo, a_hat, xi, c1, c2, th_h, om_h, m_g, gconst, par)
    theta = h * om_h
    omega1 = omega + h * al_h
    x1 = groove_rotate(x, xo, c1, c2, theta)
    t1 = cross(a_hat, scale(1.0 / xi, sub(x1, xo)))
    return x1, scale(omega1 * xi, t1)


@njit_uncounted
def roll2_position(i, x, v, al0, c1, c2, r1, r2, h, gconst, par):
    """Where :func:`integrate_roll2` puts the grain (no force at the midpoint needed)."""
    xo, a_hat, xi, omega, _ = _roll2_start(i, x, v, c1, c2, r1, r2, gconst, par)
    return groove_rotate(x, xo, c1, c2, h * (omega + 0.5 * h * al0))


@njit_uncounted
def initial_rate(i, st, x, v, ca, cb, pos, gconst, par, length, width):
    """What a step of grain ``i`` from ``(x, v)`` needs of the forces there (:func:`integrate_from`).

    The force (FREE), the tangential acceleration (ROLL1) or ``theta''``
    (ROLL2, first entry).  Steps of different lengths from one state share it:
    the search for an event's time evaluates it once.
    """
    r = gconst[i, G_R]
    if st == ROLL1:
        c = image_near(ca, x, pos, length, width)
        a0, _ = _roll1_acc(i, x, v, c, gconst, par, roll1_mass(i, gconst, par))
        return a0
    if st == ROLL2:
        c1 = image_near(ca, x, pos, length, width)
        c2 = image_near(cb, x, pos, length, width)
        xo, a_hat, xi, omega, m_g = _roll2_start(i, x, v, c1, c2, r + gconst[ca, G_R], r + gconst[cb, G_R],
                                                 gconst, par)
        return (_roll2_alpha(i, x, xo, a_hat, xi, c1, c2, 0.0, omega, m_g, gconst, par), 0.0, 0.0)
    return force_on(i, x, v, gconst, par)


@njit_uncounted
def integrate_from(i, st, x, v, d0, ca, cb, h, pos, gconst, par, length, width):
    """Advance grain ``i`` in state ``st`` (contacts ``ca``, ``cb``) by ``h``; ``d0`` from :func:`initial_rate`."""
    r = gconst[i, G_R]
    if st == ROLL1:
        c = image_near(ca, x, pos, length, width)
        return integrate_roll1(i, x, v, d0, c, r + gconst[ca, G_R], h, gconst, par)
    if st == ROLL2:
        c1 = image_near(ca, x, pos, length, width)
        c2 = image_near(cb, x, pos, length, width)
        return integrate_roll2(i, x, v, d0[0], c1, c2, r + gconst[ca, G_R], r + gconst[cb, G_R], h, gconst, par)
    return integrate_free(i, x, v, d0, h, gconst, par)


@njit_uncounted
def position_from(i, st, x, v, d0, ca, cb, h, pos, gconst, par, length, width):
    """Where :func:`integrate_from` puts grain ``i``, without its velocity (and the force that needs)."""
    r = gconst[i, G_R]
    if st == ROLL1:
        c = image_near(ca, x, pos, length, width)
        return roll1_position(x, v, d0, c, r + gconst[ca, G_R], h)
    if st == ROLL2:
        c1 = image_near(ca, x, pos, length, width)
        c2 = image_near(cb, x, pos, length, width)
        return roll2_position(i, x, v, d0[0], c1, c2, r + gconst[ca, G_R], r + gconst[cb, G_R], h, gconst, par)
    return free_position(i, x, v, d0, h, gconst)


@njit_uncounted
def integrate(i, st, x, v, ca, cb, h, pos, gconst, par, length, width):
    """Advance grain ``i`` in state ``st`` (contacts ``ca``, ``cb``) by ``h``."""
    return integrate_from(i, st, x, v, initial_rate(i, st, x, v, ca, cb, pos, gconst, par, length, width), ca, cb,
                          h, pos, gconst, par, length, width)


# ------------------------------------------------------------------ normal forces
@njit_uncounted
def roll1_normal_force(i, x, v, c, big_r, gconst, par):
    """``N = -F.n - (m + m_a) |v|**2 / R`` of a grain rolling on one support."""
    n = unit(sub(x, c))
    f = force_on(i, x, v, gconst, par)
    return -dot(f, n) - translational_mass(i, gconst) * dot(v, v) / big_r


@njit_uncounted
def roll2_normal_forces(i, x, v, c1, c2, r1, r2, gconst, par):
    """Both support forces of a grain in a groove, centripetal term included."""
    xo, a_hat, xi, _ = groove_frame(c1, c2, r1, r2)
    rho = scale(1.0 / xi, sub(x, xo))
    f = force_on(i, x, v, gconst, par)
    f_eff = add_scaled(f, translational_mass(i, gconst) * dot(v, v) / xi, rho)
    n1, n2, _, _ = groove_normal_forces(x, c1, c2, r1, r2, f_eff)
    return n1, n2


# ------------------------------------------------------------------ the inertia of a moving state
@njit_uncounted
def effective_mass(i, st, x, ca, cb, pos, gconst, par, length, width):
    """Inertia that multiplies the speed of grain ``i`` in state ``st``."""
    if st == ROLL1:
        return roll1_mass(i, gconst, par)
    if st == ROLL2:
        c1 = image_near(ca, x, pos, length, width)
        c2 = image_near(cb, x, pos, length, width)
        return roll2_mass(i, groove_cos_half_gamma(x, c1, c2), gconst, par)
    return translational_mass(i, gconst)


# ------------------------------------------------------------------ the motions supports allow
@njit_uncounted
def allowed_motion(g, st, x, d, pos, contacts, gconst, length, width):
    """Part of velocity change ``d`` that grain ``g``'s constraints allow (tangent to its supports)."""
    if st == ROLL1:
        c = image_near(contacts[g, 0], x, pos, length, width)
        return tangential_part(d, unit(sub(x, c)))
    if st == ROLL2:
        c1 = image_near(contacts[g, 0], x, pos, length, width)
        c2 = image_near(contacts[g, 1], x, pos, length, width)
        xo, a_hat, xi, _ = groove_frame(c1, c2, gconst[g, G_R] + gconst[contacts[g, 0], G_R],
                                        gconst[g, G_R] + gconst[contacts[g, 1], G_R])
        t_hat = cross(a_hat, scale(1.0 / xi, sub(x, xo)))
        return scale(dot(d, t_hat), t_hat)
    return d
