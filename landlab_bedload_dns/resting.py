"""Resting grains (numba; PHYSICS.md §4): supports, the REST re-test, holding ranges, settling, static thresholds.

A REST grain is re-tested only when its forcing leaves the range it was shown
to withstand or a support moves (:func:`retest_resting`).
"""

import math
import numpy as np

from numba import njit

from .bookkeeping import add_exposed, log_event, mark_dirty, set_moving
from .cells import cell_query
from .contacts import cross, dot, min_image, norm, quasi_static_motion, sub, unit
from .flow import FLOW_LOG_LAW
from .forces import QUADRATIC_IN_FACTOR
from .layout import C_RETESTS, C_SETTLED, G_EXPOSED, G_F_HI, G_F_LO, G_FACTOR, G_R, TOUCH_TOL
from .motion import _force_at, force_on, image_near, is_stationary
from .options import P_AMP, P_CL, P_DRAG_LAW, P_DRAG_ON, P_FEEDBACK, P_FLOW_KIND, P_FLUID_ACC, P_GX, P_GY, P_GZ, P_USTAR
from .spin import set_spin
from .states import FREE, REST
from .unmanaged import njit_counted, njit_uncounted

_SETTLE_SPEED = 1e-3   # in sqrt(g D): a slower grain held by its stationary contacts is at rest


# the holding range of a resting grain (:func:`holding_range`): triples of supports whose normals' determinant
# is at least _HOLD_DET count, and its ends stay a relative _HOLD_MARGIN inside
_HOLD_DET = 1e-6
_HOLD_MARGIN = 1e-9


# ------------------------------------------------------------------ tested ranges, holding ranges, supports
@njit_uncounted
def forget_tested_range(i, gconst):
    """The forcing of grain ``i`` changed: no turbulent factor is known to hold it."""
    gconst[i, G_F_LO] = math.inf
    gconst[i, G_F_HI] = -math.inf


@njit_uncounted
def widen_tested_range(i, gconst, par):
    """Grain ``i`` passed the REST test at its current factor.

    Without lift the fluid force at rest is ``W + D(f) e_x`` with ``D``
    increasing in the factor ``f``, and the forces the supports can balance
    form a convex set, so every factor between two that passed passes too.
    With lift the force leaves that line and only the tested factor is known.
    """
    f = gconst[i, G_FACTOR]
    if par[P_CL] > 0.0:
        gconst[i, G_F_LO] = f
        gconst[i, G_F_HI] = f
    else:
        gconst[i, G_F_LO] = min(gconst[i, G_F_LO], f)
        gconst[i, G_F_HI] = max(gconst[i, G_F_HI], f)


@njit_uncounted
def widen_to_holding_range(i, x, centres, k, f, gconst, par):
    """Grain ``i`` passed the REST test at ``x`` on the supports at ``centres[:k]`` under the force ``f``.

    Its tested range grows to every factor over which those supports hold it
    (:func:`holding_range`), or, where that is not known, to its present
    factor (:func:`widen_tested_range`).
    """
    widen_tested_range(i, gconst, par)
    lo, hi = holding_range(i, x, centres, k, f, gconst, par)
    if lo <= hi:
        gconst[i, G_F_LO] = min(gconst[i, G_F_LO], lo)
        gconst[i, G_F_HI] = max(gconst[i, G_F_HI], hi)


@njit_uncounted
def holding_range(i, x, centres, k, f_rest, gconst, par):
    """The turbulent factors ``(lo, hi)`` over which the supports at ``centres[:k]`` hold grain ``i`` at ``x``.

    ``f_rest`` is its force at rest under its present factor, which passed.

    Without lift or the fluid's acceleration the force at rest is
    ``W + D(f) e_x``; for the drag laws with ``C_D = c0 + c1/Re``
    (``"dallavalle"``, ``"constant"``) ``D(f) = a f|f| + b f``, known from two
    factors.  The forces the supports balance (``sum N_k n_k = -F``, every
    ``N_k >= 0``) form a convex cone, which the line ``W + D e_x`` cuts in an
    interval of ``D``: the union of the intervals of the triples of supports
    (grown from the present ``D``, which passed).  Only well-conditioned
    triples count, and the ends are kept a relative 1e-9 inside, so every
    factor of the range passes the REST test, whose tolerance is 1e-9 of the
    force.  ``(nan, nan)`` where no range is known, and where the factor cannot
    move (steady flow, ``A = 0``, without ``fluid_feedback``), so that the
    present one is kept as before.  With the feedback the factor of steady
    flow moves with the moving grains' drag (:func:`update_factors`): without
    the range every exposed resting grain was re-tested at nearly every step
    while anything moved (1.1e6 tests per simulated second on the reference
    bed at tau* = 0.02, where one pressed pair of grains kept moving).
    """
    f_now = gconst[i, G_FACTOR]
    if k < 3 or par[P_CL] > 0.0 or par[P_FLUID_ACC] > 0.0 or not (par[P_DRAG_ON] > 0.0 and
                                                                  gconst[i, G_EXPOSED] > 0.0):
        return math.nan, math.nan
    if par[P_AMP] == 0.0 and not (par[P_FEEDBACK] > 0.0 and par[P_FLOW_KIND] == FLOW_LOG_LAW):
        return math.nan, math.nan
    law = int(par[P_DRAG_LAW])
    if law != QUADRATIC_IN_FACTOR[0] and law != QUADRATIC_IN_FACTOR[1]:
        return math.nan, math.nan
    rest = (0.0, 0.0, 0.0)
    w = _force_at(i, x, rest, 0.0, gconst, par)         # the weight: no drag at a factor of zero
    d1 = _force_at(i, x, rest, 1.0, gconst, par)[0] - w[0]
    d2 = _force_at(i, x, rest, 2.0, gconst, par)[0] - w[0]
    d_now = f_rest[0] - w[0]
    a = 0.5 * d2 - d1
    b = d1 - a
    scale = abs(a) + abs(b)
    if a < -1e-12 * scale or b < -1e-12 * scale or \
            abs(a * f_now * abs(f_now) + b * f_now - d_now) > 1e-12 * (scale * (1.0 + f_now * f_now)):
        return math.nan, math.nan
    a = max(a, 0.0)
    b = max(b, 0.0)
    if a == 0.0 and b == 0.0:
        return -math.inf, math.inf        # no drag at any factor: the test that passed holds for all
    lo = hi = d_now
    again = True
    while again:
        apart = False        # a triple's interval that does not (yet) meet the range
        grown = False
        for p in range(k):
            n1 = unit(sub(x, (centres[p, 0], centres[p, 1], centres[p, 2])))
            for q in range(p + 1, k):
                n2 = unit(sub(x, (centres[q, 0], centres[q, 1], centres[q, 2])))
                for r in range(q + 1, k):
                    n3 = unit(sub(x, (centres[r, 0], centres[r, 1], centres[r, 2])))
                    t_lo, t_hi = _triple_holding(n1, n2, n3, w)
                    if t_lo > t_hi:
                        continue
                    if t_lo > hi or t_hi < lo:
                        apart = True
                    elif t_lo < lo or t_hi > hi:
                        lo = min(lo, t_lo)
                        hi = max(hi, t_hi)
                        grown = True
        again = apart and grown
    w_mag = norm(w)
    if lo > -math.inf:
        lo += _HOLD_MARGIN * (w_mag + abs(lo))
    if hi < math.inf:
        hi -= _HOLD_MARGIN * (w_mag + abs(hi))
    if not lo <= d_now <= hi:
        return math.nan, math.nan
    return _factor_of_drag(lo, a, b), _factor_of_drag(hi, a, b)


@njit_uncounted
def _triple_holding(n1, n2, n3, w):
    """The drags ``D`` for which supports of normals ``n1, n2, n3`` balance ``W + D e_x`` with ``N >= 0``.

    ``(inf, -inf)`` (empty) for a triple that is not well conditioned.
    """
    c23 = cross(n2, n3)
    det = dot(n1, c23)
    if abs(det) < _HOLD_DET:
        return math.inf, -math.inf
    lo = -math.inf
    hi = math.inf
    # N_m = p + D q by Cramer's rule for the right-hand side -W - D e_x: (rhs . c_m) / det
    for c in (c23, cross(n3, n1), cross(n1, n2)):
        p = -dot(w, c) / det
        q = -c[0] / det
        if q > 0.0:
            lo = max(lo, -p / q)
        elif q < 0.0:
            hi = min(hi, -p / q)
        elif p < 0.0:
            return math.inf, -math.inf
    return lo, hi


@njit_uncounted
def _factor_of_drag(d, a, b):
    """The factor ``f`` with ``a f|f| + b f = d`` (``a, b >= 0``, not both zero; infinite ``d`` gives itself)."""
    if math.isinf(d):
        return d
    y = abs(d)
    f = 2.0 * y / (b + math.sqrt(b * b + 4.0 * a * y))
    return f if d >= 0.0 else -f


@njit_uncounted
def flag_dependents(i, pos, gconst, state, supports, dirty, dirty_list, ndirty, levels, z0, head, nxt,
                    buf, length, width, r_max):
    """Flag for re-testing every REST grain that leans on grain ``i``."""
    p = (pos[i, 0], pos[i, 1], pos[i, 2])
    reach = gconst[i, G_R] + r_max
    n = cell_query(levels, z0, head, nxt, p[0], p[1], reach, p[2] - reach, p[2] + reach, buf)
    for q in range(n):
        j = buf[q]
        if state[j] != REST:
            continue
        for s in range(supports.shape[1]):
            if supports[j, s] < 0:
                break
            if supports[j, s] == i:
                forget_tested_range(j, gconst)
                mark_dirty(j, dirty, dirty_list, ndirty)
                break


@njit_uncounted
def touching_carriers(i, x, cand, ncand, pos, gconst, state, also, length, width, ids, centres, rsum):
    """Grains touching grain ``i`` at ``x`` that may carry it: stationary ones, and those flagged in ``also``.

    ``also`` is a per-grain mask, or empty for stationary grains only.
    """
    r = gconst[i, G_R]
    k = 0
    n_also = also.shape[0]
    for q in range(ncand):
        j = cand[q]
        if j == i or not (is_stationary(state[j]) or (j < n_also and also[j])):
            continue
        c = image_near(j, x, pos, length, width)
        big_r = r + gconst[j, G_R]
        if norm(sub(x, c)) - big_r <= TOUCH_TOL * r and k < ids.shape[0]:
            ids[k] = j
            for a in range(3):
                centres[k, a] = c[a]
            rsum[k] = big_r
            k += 1
    return k


@njit_counted
def stationary_touching(i, x, cand, ncand, pos, gconst, state, length, width, ids, centres, rsum):
    """Stationary (REST or FIXED) grains touching grain ``i`` at ``x``."""
    return touching_carriers(i, x, cand, ncand, pos, gconst, state, np.zeros(0, dtype=np.bool_), length, width,
                             ids, centres, rsum)


@njit_uncounted
def stationary_supports(i, x, supports, state, pos, gconst, length, width, ids, centres, rsum):
    """The supports of grain ``i`` (at ``x``) that still stand: ids, nearest-image centres, contact distances."""
    k = 0
    for s in range(supports.shape[1]):
        j = supports[i, s]
        if j < 0:
            break
        if is_stationary(state[j]):
            c = image_near(j, x, pos, length, width)
            ids[k] = j
            for a in range(3):
                centres[k, a] = c[a]
            rsum[k] = gconst[i, G_R] + gconst[j, G_R]
            k += 1
    return k


@njit_uncounted
def write_supports(i, ids, k, supports):
    """The supports of grain ``i`` become ``ids[:k]`` (the rest of its row -1)."""
    for s in range(supports.shape[1]):
        supports[i, s] = ids[s] if s < k else -1


@njit_uncounted
def come_to_rest(i, ids, k, state, contacts, vel, supports, gconst, par):
    """Grain ``i`` rests on ``ids[:k]`` (the REST test passed at this step's factor)."""
    forget_tested_range(i, gconst)
    widen_tested_range(i, gconst, par)
    state[i] = REST
    contacts[i, 0] = -1
    contacts[i, 1] = -1
    for a in range(3):
        vel[i, a] = 0.0
    set_spin(i, (0.0, 0.0, 0.0), gconst)
    write_supports(i, ids, k, supports)


# ------------------------------------------------------------------ the REST re-test
@njit(cache=True)
def retest_resting(t, pos, vel, state, contacts, supports, gconst, par, length, width, levels, z0, head, nxt,
                   buf, moving, slot, nmov, dirty, dirty_list, ndirty, counts, events, nev, r_max, exposed,
                   n_exposed):
    """REST test of every flagged grain; the ones that fail start moving from rest.

    Every test sees the bed as the step found it, so which grains fail does
    not depend on the order of the tests.  The failing grains then start
    moving in the order of their ids, each on the supports that still stand,
    and flag the grains resting on them for the test of the next step.  (Until
    2026-12-18 a failing grain's dependant was tested in the same step if it
    came later in the queue, else at the next step.)  A grain that starts
    moving is exposed, and joins the list ``exposed`` (:func:`.bookkeeping.add_exposed`).
    """
    m = supports.shape[1]
    centres = np.empty((m, 3))
    rsum = np.empty(m)
    ids = np.empty(m, dtype=np.int64)
    forces = np.empty(m)
    n = ndirty[0]
    failed = np.empty(n, dtype=np.int64)
    n_failed = 0
    for q in range(n):
        i = dirty_list[q]
        dirty[i] = False
        if state[i] != REST:
            continue
        counts[C_RETESTS] += 1
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        k = stationary_supports(i, x, supports, state, pos, gconst, length, width, ids, centres, rsum)
        f = force_on(i, x, (0.0, 0.0, 0.0), gconst, par)
        st, _, _ = quasi_static_motion(x, centres, rsum, k, f, forces)
        if st == REST or st < 0:
            write_supports(i, ids, k, supports)
            widen_to_holding_range(i, x, centres, k, f, gconst, par)
        else:
            failed[n_failed] = i
            n_failed += 1
    ndirty[0] = 0
    order = np.sort(failed[:n_failed])
    for q in range(n_failed):
        state[order[q]] = FREE        # (leaving: none of them carries another from now on)
    for q in range(n_failed):
        i = order[q]
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        k = stationary_supports(i, x, supports, state, pos, gconst, length, width, ids, centres, rsum)
        f = force_on(i, x, (0.0, 0.0, 0.0), gconst, par)
        st, a, b = quasi_static_motion(x, centres, rsum, k, f, forces)
        if st == REST or st < 0:
            # (fewer supports cannot hold it where more did not; a jammed, degenerate scene stays put,
            # to be tested again at the next step)
            state[i] = REST
            write_supports(i, ids, k, supports)
            forget_tested_range(i, gconst)
            mark_dirty(i, dirty, dirty_list, ndirty)
            order[q] = -1
            continue
        state[i] = st
        contacts[i, 0] = ids[a] if a >= 0 else -1
        contacts[i, 1] = ids[b] if b >= 0 else -1
        write_supports(i, ids, 0, supports)
        set_spin(i, (0.0, 0.0, 0.0), gconst)
        if gconst[i, G_EXPOSED] == 0.0:
            gconst[i, G_EXPOSED] = 1.0     # a moving grain is in the flow
            add_exposed(i, exposed, n_exposed)
        set_moving(i, True, moving, slot, nmov)
        log_event(events, nev, counts, t, i, REST, st, x, -1)
    for q in range(n_failed):
        if order[q] >= 0:
            flag_dependents(order[q], pos, gconst, state, supports, dirty, dirty_list, ndirty, levels, z0, head,
                            nxt, buf, length, width, r_max)


# ------------------------------------------------------------------ settling of slow grains; static thresholds
@njit_uncounted
def _held(i, pos, gconst, state, par, slow, length, width, levels, z0, head, nxt, cand, ids, centres, rsum, forces):
    """Number of carriers of slow grain ``i`` if they hold it at rest, else 0."""
    r = gconst[i, G_R]
    x = (pos[i, 0], pos[i, 1], pos[i, 2])
    reach = r * (1.0 + 2.0 * TOUCH_TOL)
    ncand = cell_query(levels, z0, head, nxt, x[0], x[1], reach, x[2] - reach, x[2] + reach, cand)
    k = touching_carriers(i, x, cand, ncand, pos, gconst, state, slow, length, width, ids, centres, rsum)
    if k < 3:
        return 0
    f = force_on(i, x, (0.0, 0.0, 0.0), gconst, par)
    st, _, _ = quasi_static_motion(x, centres, rsum, k, f, forces)
    return k if st == REST else 0


@njit(cache=True)
def settle_slow_grains(t, pos, vel, state, contacts, supports, gconst, par, length, width, levels, z0, head, nxt,
                       cand, moving, slot, nmov, slow, counts, events, nev, ids, centres, rsum, step_x, step_of,
                       step_now, dt):
    """Bring to rest the slow grains that their touching neighbours hold.

    A moving grain slower than ``1e-3 sqrt(g D)`` is *slow*; so is one whose
    travel over the step just done (from ``step_x[i]``, kept when
    ``step_of[i] == step_now``) is below that speed times ``dt``: pressed
    among other grains, a grain that stands still through its sub-steps keeps
    the velocity it would go on with, which its forces renew every sub-step
    (a few mm/s on the reference bed) though it does not move.  Events only see
    contacts a grain runs into, and moving grains exchange impulses but carry
    no load, so a pile of slow grains pressed against each other (or a slow
    grain creeping while it touches a third stationary grain) would jiggle on
    without end.  Slow grains are frozen together: every slow grain whose
    stationary and slow neighbours pass its REST test, after removing, until
    none is left to remove, those that fail, comes to rest on them.  Their
    kinetic energy is below 1e-6 of ``W D``, so stopping them changes nothing
    measurable; the REST test of each grain is the model's usual one-grain
    test [choice].
    """
    g_mag = math.sqrt(par[P_GX] ** 2 + par[P_GY] ** 2 + par[P_GZ] ** 2)
    forces = np.empty(ids.shape[0])
    n_slow = 0
    for q in range(nmov[0]):
        i = moving[q]
        v2 = vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2
        slow_speed2 = _SETTLE_SPEED**2 * 2.0 * gconst[i, G_R] * g_mag
        if v2 <= slow_speed2:
            slow[i] = True
            n_slow += 1
        elif step_of[i] == step_now:
            dx = min_image(pos[i, 0] - step_x[i, 0], length)
            dy = min_image(pos[i, 1] - step_x[i, 1], width)
            dz = pos[i, 2] - step_x[i, 2]
            if dx * dx + dy * dy + dz * dz <= slow_speed2 * dt * dt:
                slow[i] = True
                n_slow += 1
    if n_slow == 0:
        return
    changed = True
    while changed:
        changed = False
        for q in range(nmov[0]):
            i = moving[q]
            if slow[i] and _held(i, pos, gconst, state, par, slow, length, width, levels, z0, head, nxt, cand, ids,
                                 centres, rsum, forces) == 0:
                slow[i] = False
                changed = True
    q = 0
    while q < nmov[0]:
        i = moving[q]
        q += 1
        if not slow[i]:
            continue
        k = _held(i, pos, gconst, state, par, slow, length, width, levels, z0, head, nxt, cand, ids, centres, rsum,
                  forces)
        slow[i] = False
        old = state[i]
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        come_to_rest(i, ids, k, state, contacts, vel, supports, gconst, par)
        set_moving(i, False, moving, slot, nmov)
        q -= 1                       # the last moving grain took this slot
        counts[C_SETTLED] += 1
        log_event(events, nev, counts, t, i, old, REST, x, -1)


@njit(cache=True)
def static_thresholds(grains, pos, state, supports, gconst, par, length, width, u_lo, u_hi, iters, out):
    """Shear velocity at which each REST grain in ``grains`` first fails its REST test in steady flow.

    Bisection in ``log u*`` on ``[u_lo, u_hi]`` (``iters`` halvings) with the
    grain's current supports, exposure and sheltering; ``out`` gets ``u_lo``
    for a grain that fails already there and ``inf`` for one that holds at ``u_hi``.
    """
    m = supports.shape[1]
    centres = np.empty((m, 3))
    rsum = np.empty(m)
    ids = np.empty(m, dtype=np.int64)
    forces = np.empty(m)
    p = par.copy()
    for q in range(grains.shape[0]):
        i = grains[q]
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        k = stationary_supports(i, x, supports, state, pos, gconst, length, width, ids, centres, rsum)
        saved = gconst[i, G_FACTOR]
        gconst[i, G_FACTOR] = 1.0
        lo = math.log(u_lo)
        hi = math.log(u_hi)
        p[P_USTAR] = u_hi
        st, _, _ = quasi_static_motion(x, centres, rsum, k, force_on(i, x, (0.0, 0.0, 0.0), gconst, p), forces)
        if st == REST or st < 0:
            out[q] = math.inf
        else:
            p[P_USTAR] = u_lo
            st, _, _ = quasi_static_motion(x, centres, rsum, k, force_on(i, x, (0.0, 0.0, 0.0), gconst, p), forces)
            if st != REST and st >= 0:
                out[q] = u_lo
            else:
                for _it in range(iters):
                    mid = 0.5 * (lo + hi)
                    p[P_USTAR] = math.exp(mid)
                    st, _, _ = quasi_static_motion(x, centres, rsum, k, force_on(i, x, (0.0, 0.0, 0.0), gconst, p),
                                                   forces)
                    if st == REST or st < 0:
                        lo = mid
                    else:
                        hi = mid
                out[q] = math.exp(hi)
        gconst[i, G_FACTOR] = saved
