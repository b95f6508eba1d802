"""Event search and location along a grain's step (numba): impacts, the floor, contact losses.

:func:`find_event` tests the end of a trial step; :func:`locate_event` narrows
the first event by false position (Illinois) on its signed distance.
"""

import math

from .contacts import norm, sub
from .layout import BISECT_ITERS, EV_FLOOR, EV_IMPACT, EV_LOSS, G_R, G_VOL, OVERLAP_EPS, T_STATIC, TI_STAMP, UNDO_EPS
from .motion import image_near, integrate_free, integrate_from, position_from, roll1_normal_force, roll2_normal_forces
from .options import P_GX, P_GY, P_GZ, P_RHO, P_RHO_S
from .paths import has_path, path_centre, path_stretch
from .states import FREE, ROLL1, ROLL2
from .unmanaged import njit_uncounted


@njit_uncounted
def _shift_of(j, shift):
    """The gap to grain ``j`` is counted from (:func:`note_start_overlaps`; 0 past the end of ``shift``)."""
    return shift[j] if j < shift.shape[0] else 0.0


@njit_uncounted
def note_start_overlaps(i, x, ca, cb, cand, ncand, pos, gconst, par, length, width, traj, traj_i, stamp, t_rem,
                        shift):
    """Gaps to count the events of grain ``i`` from, where it starts a stretch at ``x`` (``shift``).

    A pair of grains can be left overlapping by a little more than the
    event tolerance (``1e-9`` of the radius) and less than the safety net's
    (:func:`undo_overlaps`, ten times that), by a partner whose path ended
    short of its prediction.  Counted from zero, every motion of either
    grain, even away from the other, is then an impact at its very start,
    and the pair stands still for good.  For a candidate ``j`` overlapping
    so, that stands ``t_rem`` before the sub-step ends (it has not moved in
    the sub-step, or holds still), ``shift[j]`` becomes ``gap + 1e-9``
    (relative): the pair's impact is an overlap deeper than the one it
    starts with.  Every other ``shift[j]`` of a candidate is 0: deeper
    overlaps are left to the events and the safety net, and one with a
    moving partner's path is an impact where the path meets it.  Returns
    the deepest overlap given a shift (relative; 0 if none).
    """
    r = gconst[i, G_R]
    deepest = 0.0
    for q in range(ncand):
        j = cand[q]
        if j == i or j == ca or j == cb:
            continue
        shift[j] = 0.0
        if has_path(j, traj_i, stamp):
            if traj[path_stretch(j, t_rem, traj, traj_i), T_STATIC] <= 0.0:
                continue
            c = path_centre(j, x, t_rem, pos, traj, traj_i, stamp, gconst, par, length, width)
        else:
            c = image_near(j, x, pos, length, width)
        gap = (norm(sub(x, c)) - r - gconst[j, G_R]) / r
        if -UNDO_EPS < gap < -OVERLAP_EPS:
            shift[j] = gap + OVERLAP_EPS
            deepest = min(deepest, gap)
    return -deepest


@njit_uncounted
def _deeper(j, gap, worst, code, partner):
    """Keep the smallest relative gap; one below the overlap tolerance makes ``j`` the impact partner."""
    if gap < worst:
        worst = gap
        if gap < -OVERLAP_EPS:
            code = EV_IMPACT
            partner = j
    return worst, code, partner


@njit_uncounted
def find_event(i, st, x, v, ca, cb, cand, ncand, pos, gconst, par, length, width, traj, traj_i, stamp, t_rem,
               target, shift):
    """First kind of event at trial state ``(x, v)``, when ``t_rem`` of the sub-step is left.

    Moving grains are met where their own path puts them at that time
    (:func:`path_centre`), not where they now stand.  Returns ``(code,
    partner, min_gap, target_gap)``: an impact with grain ``partner`` (the
    deepest overlap, so ``min_gap`` is its gap), the floor, or a contact loss
    (``partner`` 0 for ``ca``, 1 for ``cb``, 2 for both); ``min_gap`` is the
    smallest relative gap to grains that are not contacts, ``target_gap`` that
    of grain ``target`` among them (NaN if it is not; -1: none asked).  Gaps
    are counted from ``shift`` (:func:`note_start_overlaps`).
    """
    code, partner, worst, target_gap = find_overlap(i, x, ca, cb, cand, ncand, pos, gconst, par, length, width, traj,
                                                    traj_i, stamp, t_rem, target, shift)
    if code == 0:
        code, partner = find_contact_loss(i, st, x, v, ca, cb, pos, gconst, par, length, width)
    return code, partner, worst, target_gap


@njit_uncounted
def find_overlap(i, x, ca, cb, cand, ncand, pos, gconst, par, length, width, traj, traj_i, stamp, t_rem, target,
                 shift):
    """The part of :func:`find_event` that needs only the position: an impact or the floor (code 0: neither).

    Trial points test it first: where it finds an event, their velocity
    (and the force it takes) is not needed.  The gap to grain ``j`` is
    counted from ``shift[j]`` (zero for ``j`` past its end).
    """
    r = gconst[i, G_R]
    code = 0
    partner = -1
    worst = 1e300
    target_gap = math.nan
    n_path = 0
    for q in range(ncand):
        j = cand[q]
        if j == i or j == ca or j == cb:
            continue
        if has_path(j, traj_i, stamp):
            n_path += 1         # met on its path, below
            continue
        c = image_near(j, x, pos, length, width)
        gap = (norm(sub(x, c)) - r - gconst[j, G_R]) / r - _shift_of(j, shift)
        if j == target:
            target_gap = gap
        worst, code, partner = _deeper(j, gap, worst, code, partner)
    if n_path > 0:
        for q in range(ncand):
            j = cand[q]
            if j == i or j == ca or j == cb or traj_i[j, TI_STAMP] != stamp:
                continue
            c = path_centre(j, x, t_rem, pos, traj, traj_i, stamp, gconst, par, length, width)
            gap = (norm(sub(x, c)) - r - gconst[j, G_R]) / r - _shift_of(j, shift)
            if j == target:
                target_gap = gap
            worst, code, partner = _deeper(j, gap, worst, code, partner)
    if code == 0 and x[2] - r < -OVERLAP_EPS * r:
        return EV_FLOOR, -1, worst, target_gap
    return code, partner, worst, target_gap


@njit_uncounted
def find_contact_loss(i, st, x, v, ca, cb, pos, gconst, par, length, width):
    """The part of :func:`find_event` that needs the velocity: ``(EV_LOSS, which)`` of a support whose normal
    force turned negative, ``(0, -1)`` if none did (and for a free grain)."""
    r = gconst[i, G_R]
    if st == ROLL1:
        c = image_near(ca, x, pos, length, width)
        if roll1_normal_force(i, x, v, c, r + gconst[ca, G_R], gconst, par) < 0.0:
            return EV_LOSS, 0
    elif st == ROLL2:
        c1 = image_near(ca, x, pos, length, width)
        c2 = image_near(cb, x, pos, length, width)
        n1, n2 = roll2_normal_forces(i, x, v, c1, c2, r + gconst[ca, G_R], r + gconst[cb, G_R], gconst, par)
        if n1 < 0.0 and n2 < 0.0:
            return EV_LOSS, 2
        if n1 < 0.0:
            return EV_LOSS, 0
        if n2 < 0.0:
            return EV_LOSS, 1
    return 0, -1


@njit_uncounted
def trial_event(i, st, x0, v0, d0, ca, cb, h, t_rem, target, cand, ncand, pos, gconst, par, length, width, traj,
                traj_i, stamp, shift):
    """:func:`find_event` at the end of a trial step ``h`` from ``(x0, v0)`` (rates ``d0``, :func:`initial_rate`).

    The overlaps are tested at the position alone (:func:`position_from`);
    the trial velocity, and the force it takes, is worked out only where none
    shows and a support's normal force is to be tested.  Returns ``(code,
    partner, min_gap, target_gap, x, v)``: ``v`` is the trial velocity where
    it was worked out, else ``v0`` (past an overlap, and for a free grain,
    whose tests need none; its position equals :func:`integrate_from`'s).
    """
    x = position_from(i, st, x0, v0, d0, ca, cb, h, pos, gconst, par, length, width)
    code, partner, gap, target_gap = find_overlap(i, x, ca, cb, cand, ncand, pos, gconst, par, length, width, traj,
                                                  traj_i, stamp, t_rem, target, shift)
    v = v0
    if code == 0 and st != FREE:
        x, v = integrate_from(i, st, x0, v0, d0, ca, cb, h, pos, gconst, par, length, width)
        code, partner = find_contact_loss(i, st, x, v, ca, cb, pos, gconst, par, length, width)
    return code, partner, gap, target_gap, x, v


@njit_uncounted
def event_value(i, st, x, v, ca, cb, code, partner, pos, gconst, par, length, width, traj, traj_i, stamp, t_rem,
                shift):
    """Signed distance to event ``code`` (with ``partner``): >= 0 before it, < 0 past it.

    Impact and floor: the relative gap (from ``shift``) plus the overlap tolerance; contact
    loss: the normal force (N) of the contact(s) that lose it.
    """
    r = gconst[i, G_R]
    if code == EV_IMPACT:
        if stamp >= 0:
            c = path_centre(partner, x, t_rem, pos, traj, traj_i, stamp, gconst, par, length, width)
        else:
            c = image_near(partner, x, pos, length, width)
        return (norm(sub(x, c)) - r - gconst[partner, G_R]) / r - _shift_of(partner, shift) + OVERLAP_EPS
    if code == EV_FLOOR:
        return (x[2] - r) / r + OVERLAP_EPS
    if st == ROLL1:
        c = image_near(ca, x, pos, length, width)
        return roll1_normal_force(i, x, v, c, r + gconst[ca, G_R], gconst, par)
    c1 = image_near(ca, x, pos, length, width)
    c2 = image_near(cb, x, pos, length, width)
    n1, n2 = roll2_normal_forces(i, x, v, c1, c2, r + gconst[ca, G_R], r + gconst[cb, G_R], gconst, par)
    if partner == 0:
        return n1
    if partner == 1:
        return n2
    return max(n1, n2)


@njit_uncounted
def locate_event(i, st, x0, v0, d0, x1, v1, gap1, ca, cb, code, partner, t_left, cand, ncand, pos, gconst, par,
                 length, width, traj, traj_i, stamp, shift):
    """Largest event-free fraction ``lo`` of the step ``t_left``, and the event just past it.

    Trial steps start from ``(x0, v0)``, whose rates ``d0`` they share
    (:func:`initial_rate`); ``gap1`` is the smallest gap :func:`find_event`
    found at the full step ``(x1, v1)`` (an impact's, there).  The event at
    the full step is bracketed in ``[0, 1]`` and narrowed by false position
    with the Illinois rule on :func:`event_value` (for an impact, the gap
    the event search at the trial point already worked out); whenever a
    trial point shows another event, that one becomes the target (it comes
    first).  Stops when the grain at ``lo`` is within ``2 * 1e-9`` of its
    radius of the contact (1e-9 of its weight for a contact loss), or when
    the bracket is below ``2**-48`` of the step.  Returns
    ``(lo, hi, x_lo, v_lo, min_gap_lo, code, partner)``.
    """
    lo = 0.0
    hi = 1.0
    xl, vl = x0, v0
    gap_lo = 1.0
    f_lo = event_value(i, st, x0, v0, ca, cb, code, partner, pos, gconst, par, length, width,
                       traj, traj_i, stamp, t_left, shift)
    if code == EV_IMPACT:
        f_hi = gap1 + OVERLAP_EPS
    else:
        f_hi = event_value(i, st, x1, v1, ca, cb, code, partner, pos, gconst, par, length, width, traj, traj_i, stamp,
                           0.0, shift)
    g_mag = math.sqrt(par[P_GX] ** 2 + par[P_GY] ** 2 + par[P_GZ] ** 2)
    weight = (par[P_RHO_S] - par[P_RHO]) * gconst[i, G_VOL] * g_mag + 1e-300
    side = 0
    width_min = 0.5**BISECT_ITERS
    for _it in range(4 * BISECT_ITERS):
        if hi - lo <= width_min:
            break
        tol = 2.0 * OVERLAP_EPS if code != EV_LOSS else 1e-9 * weight
        if lo > 0.0 and f_lo <= tol:
            break
        if f_lo > 0.0 and f_hi < 0.0:
            s = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            if not (lo < s < hi):
                s = 0.5 * (lo + hi)
        else:
            s = 0.5 * (lo + hi)
        # (a free grain's velocity is worked out once, at the fraction the search ends with)
        t_m = (1.0 - s) * t_left
        c_m, p_m, g_m, g_target, xm, vm = trial_event(i, st, x0, v0, d0, ca, cb, s * t_left, t_m,
                                                      partner if code == EV_IMPACT else -1, cand, ncand, pos, gconst,
                                                      par, length, width, traj, traj_i, stamp, shift)
        if c_m == 0:
            lo = s
            xl, vl = xm, vm
            gap_lo = g_m
            if code == EV_IMPACT:
                f_lo = g_target + OVERLAP_EPS
            else:
                f_lo = event_value(i, st, xm, vm, ca, cb, code, partner, pos, gconst, par, length, width,
                                   traj, traj_i, stamp, t_m, shift)
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi = s
            if c_m != code or p_m != partner:
                code, partner = c_m, p_m
                f_lo = event_value(i, st, xl, vl, ca, cb, code, partner, pos, gconst, par, length, width, traj,
                                   traj_i, stamp, (1.0 - lo) * t_left, shift)
                side = 0
            elif side == 1:
                f_lo *= 0.5
            else:
                side = 1
            if code == EV_IMPACT:
                f_hi = g_m + OVERLAP_EPS
            else:
                f_hi = event_value(i, st, xm, vm, ca, cb, code, partner, pos, gconst, par, length, width,
                                   traj, traj_i, stamp, t_m, shift)
    if st == FREE and lo > 0.0:
        xl, vl = integrate_free(i, x0, v0, d0, lo * t_left, gconst, par)
    return lo, hi, xl, vl, gap_lo, code, partner
