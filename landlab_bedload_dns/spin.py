"""Grain spin (numba; option ``track_spin``): the spin a rolling grain has, and the one a free grain keeps."""

from numba import njit

from .contacts import add_scaled, cross, dot, scale, sub, unit
from .layout import G_INERT, G_R, G_SPIN
from .motion import groove_cos_half_gamma, image_near, translational_mass
from .options import P_MODE, P_SPIN
from .states import FREE, ROLL1, ROLL2
from .unmanaged import njit_uncounted


@njit_uncounted
def _groove_spin_axis(x, c1, c2):
    """For rolling in the groove of supports at ``c1``, ``c2``: the unit tangent ``t`` of the centre's circle (as
    :func:`allowed_motion` takes it, up to sign), the unit axis ``e`` of the spin that rolls the grain along ``t``
    without slip at both contacts (``e x n_k = cos(gamma/2) t``), and ``cos(gamma/2)``."""
    n1 = unit(sub(x, c1))
    e = unit(sub(n1, unit(sub(x, c2))))
    return unit(cross(e, n1)), e, groove_cos_half_gamma(x, c1, c2)


@njit_uncounted
def rolling_spin(i, st, x, v, ca, cb, pos, gconst, length, width):
    """Spin (rad/s) of grain ``i`` in state ``st`` at ``x``, ``v``: rolling without slip on its contacts
    (ROLL1: ``n x v / r``; ROLL2: ``(v . t) / (r cos(gamma/2)) e``), the kept one if free, none at rest."""
    r = gconst[i, G_R]
    if st == ROLL1:
        return scale(1.0 / r, cross(unit(sub(x, image_near(ca, x, pos, length, width))), v))
    if st == ROLL2:
        t, e, ch = _groove_spin_axis(x, image_near(ca, x, pos, length, width), image_near(cb, x, pos, length, width))
        return scale(dot(v, t) / (r * ch), e)
    if st == FREE:
        return (gconst[i, G_SPIN], gconst[i, G_SPIN + 1], gconst[i, G_SPIN + 2])
    return (0.0, 0.0, 0.0)


@njit_uncounted
def note_spin(i, st, x, v, ca, cb, pos, gconst, par, length, width):
    """Keep the spin grain ``i`` has in state ``st`` at ``x``, ``v``, before an event changes its motion
    (``track_spin``; a free grain keeps what it has)."""
    if par[P_SPIN] > 0.0 and (st == ROLL1 or st == ROLL2):
        set_spin(i, rolling_spin(i, st, x, v, ca, cb, pos, gconst, length, width), gconst)


@njit_uncounted
def set_spin(i, w, gconst):
    """Keep spin ``w`` (rad/s) for grain ``i``."""
    gconst[i, G_SPIN], gconst[i, G_SPIN + 1], gconst[i, G_SPIN + 2] = w


@njit(cache=True)
def grain_spins(pos, vel, state, contacts, gconst, par, length, width, out):
    """Spin (rad/s) of every grain into ``out`` (n, 3): rolling without slip on its contacts, the one it keeps
    if free (``track_spin``; else none), none at rest, fixed, or in ``mode="slide"``."""
    for i in range(pos.shape[0]):
        w = (0.0, 0.0, 0.0)
        if par[P_MODE] == 0:
            w = rolling_spin(i, state[i], (pos[i, 0], pos[i, 1], pos[i, 2]), (vel[i, 0], vel[i, 1], vel[i, 2]),
                             contacts[i, 0], contacts[i, 1], pos, gconst, length, width)
        out[i, 0], out[i, 1], out[i, 2] = w


@njit_uncounted
def spun_velocity(i, st, x, v, ca, cb, pos, gconst, length, width):
    """Velocity of grain ``i`` once it rolls without slip in state ``st`` (ROLL1 on ``ca``, ROLL2 in the groove
    of ``ca``, ``cb``), from its velocity ``v`` (already along the motion the state allows) and the spin kept
    (``gconst[i, G_SPIN]``).

    The contact impulses act at the contact points, so the angular momentum
    about the contact point (ROLL1) or the line through both (ROLL2) is kept:
    ROLL1 ``v' = (m v + (I / r) w x n) / (m + I / r**2)``; ROLL2 ``V' = (m v . t
    + (I / d) w . e) / (m + I / d**2)``, ``d = r cos(gamma/2)`` the distance
    of the centre from the line (:func:`rolling_spin` for ``n``, ``t``,
    ``e``); ``m`` the translational inertia.  Without spin these are the
    inertia ratios of :func:`effective_mass`.
    """
    r = gconst[i, G_R]
    m = translational_mass(i, gconst)
    i_r2 = gconst[i, G_INERT]              # I / r**2
    w = (gconst[i, G_SPIN], gconst[i, G_SPIN + 1], gconst[i, G_SPIN + 2])
    if st == ROLL1:
        n = unit(sub(x, image_near(ca, x, pos, length, width)))
        return scale(1.0 / (m + i_r2), add_scaled(scale(m, v), i_r2 * r, cross(w, n)))
    t, e, ch = _groove_spin_axis(x, image_near(ca, x, pos, length, width), image_near(cb, x, pos, length, width))
    d = r * ch
    speed = (m * dot(v, t) + i_r2 * r * r / d * dot(w, e)) / (m + i_r2 / (ch * ch))
    return scale(speed, t)
