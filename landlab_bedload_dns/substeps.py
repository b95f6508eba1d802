"""Sub-step counts (numba; PHYSICS.md §5): how many sub-steps a step takes, its rounds, isolated free grains."""

import math
import numpy as np

from .bookkeeping import move_to
from .contacts import norm, sub, wrap_coordinate
from .layout import C_GRAIN_SUBSTEPS, C_ISOLATED, G_R, SLOW_TRAVEL, TOUCH_TOL
from .motion import force_on, image_near, integrate_free, is_stationary, translational_mass
from .neighbours import last_list, neighbours
from .options import P_SUBSTEP
from .states import FREE, ROLL1, ROLL2
from .unmanaged import njit_counted, njit_uncounted

# a free grain is isolated when every gap to a grain (and the floor) exceeds this many times what both
# can travel in the step (travel_bound: an estimate from the velocity and force at the step's start)
_ISOLATION_SAFETY = 2.0
# multi_rate rounds: two moving grains share a round when their gap is within this many times what both
# can travel in the step, plus a sub-step's travel (so grains that touch always do)
_MEET_SAFETY = 1.5


@njit_counted
def order_downstream_first(work, n_work, moving, nm, slot, listed, pos):
    """Write the ``nm`` moving grains into ``work``, the one farthest downstream (largest x) first.

    ``work[:n_work]`` holds the order of the last sub-step: the grains still
    moving keep it and new ones follow, then an insertion sort restores the
    order, which changes little from one sub-step to the next (ties keep the
    earlier order).  Many new grains (a run's first sub-step) are sorted in
    one go instead.  Returns ``nm``.
    """
    m = 0
    for q in range(n_work):
        g = work[q]
        if slot[g] >= 0 and not listed[g]:
            listed[g] = True
            work[m] = g
            m += 1
    kept = m
    for q in range(nm):
        g = moving[q]
        if not listed[g]:
            listed[g] = True
            work[m] = g
            m += 1
    for q in range(m):
        listed[work[q]] = False
    if m - kept > 16 + m // 16:
        keys = np.empty(m)
        for q in range(m):
            keys[q] = -pos[work[q], 0]
        order = np.argsort(keys, kind="mergesort")
        copy = work[:m].copy()
        for q in range(m):
            work[q] = copy[order[q]]
        return m
    for q in range(1, m):
        g = work[q]
        x = pos[g, 0]
        k = q - 1
        while k >= 0 and pos[work[k], 0] < x:
            work[k + 1] = work[k]
            k -= 1
        work[k + 1] = g
    return m


@njit_uncounted
def idle_in(g, tier, round_of):
    """Whether moving grain ``g`` sits out this sub-step: it belongs to another round than ``tier`` (-1: one round).

    ``round_of[g]`` is the round of the step that grain ``g`` takes its
    sub-steps in (:func:`mark_slow_movers`, :func:`assign_rounds`).
    """
    return tier >= 0 and round_of[g] != tier


@njit_uncounted
def travel_bound(i, h, pos, vel, gconst, par):
    """How far grain ``i`` can go in ``h`` from its velocity and present force: ``|v| h + |F|/m h**2/2``."""
    v = (vel[i, 0], vel[i, 1], vel[i, 2])
    f = force_on(i, (pos[i, 0], pos[i, 1], pos[i, 2]), v, gconst, par)
    return norm(v) * h + 0.5 * norm(f) / translational_mass(i, gconst) * h * h


@njit_uncounted
def substep_count(h, moving, nmov, pos, vel, gconst, par, d_min):
    """Sub-steps needed so that no moving grain travels more than ``c D_min`` in one."""
    worst = 0.0
    for q in range(nmov[0]):
        worst = max(worst, travel_bound(moving[q], h, pos, vel, gconst, par))
    return max(1, int(math.ceil(worst / (par[P_SUBSTEP] * d_min))))


@njit_uncounted
def mark_slow_movers(h, n_sub, moving, nmov, pos, vel, state, gconst, par, d_min, slow, levels, z0, head, nxt,
                     nbl, nbf, cand, demote, length, width):
    """``slow[i]`` 1 (the step's second round, of one sub-step) for each moving grain that travels at most
    ``SLOW_TRAVEL c D_min`` in ``h``, 0 (the first) for the others; returns how many are slow.

    A grain that a fast grain (one that is not slow) can reach within the
    step, ``n_sub c D_min``, is not slow: where moving grains crowd, a grain
    standing out the fast sub-steps would change their meetings.
    """
    limit = SLOW_TRAVEL * par[P_SUBSTEP] * d_min
    reach_fast = n_sub * par[P_SUBSTEP] * d_min
    n_slow = 0
    for q in range(nmov[0]):
        i = moving[q]
        slow[i] = travel_bound(i, h, pos, vel, gconst, par) <= limit
        if slow[i]:
            n_slow += 1
    n_demote = 0
    for q in range(nmov[0]):
        i = moving[q]
        if not slow[i]:
            continue
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        ri = gconst[i, G_R]
        nc = neighbours(i, x, ri + reach_fast, cand, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf)
        for c in range(nc):
            j = cand[c]
            sj = state[j]
            if j == i or slow[j] or not (sj == FREE or sj == ROLL1 or sj == ROLL2):
                continue
            cj = image_near(j, x, pos, length, width)
            if norm(sub(x, cj)) - ri - gconst[j, G_R] <= reach_fast:
                demote[n_demote] = i
                n_demote += 1
                break
    for q in range(n_demote):
        slow[demote[q]] = False
    return n_slow - n_demote


@njit_uncounted
def rate_for(b, n_sub, unit):
    """Sub-steps of the round a grain that travels ``b`` in the step takes (multi_rate): the fewest of
    ``n_sub``, ``n_sub / 2``, ... 1 (halved, rounded up) that keep it within ``unit`` (``c D_min``) a sub-step.

    >>> rate_for(0.9, 8, 0.25), rate_for(0.4, 8, 0.25), rate_for(0.1, 8, 0.25), rate_for(0.9, 7, 0.25)
    (4, 2, 1, 4)
    """
    need = max(1.0, math.ceil(b / unit))
    r = n_sub
    while r > 1 and (r + 1) // 2 >= need:
        r = (r + 1) // 2
    return r


@njit_counted
def assign_rounds(h, n_sub, moving, nmov, pos, vel, state, gconst, par, d_min, iso, round_of, round_rate, bound,
                  pair_a, pair_b, levels, z0, head, nxt, nbl, nbf, cand, length, width):
    """Rounds of the step ``h`` for ``substep_rates="multi_rate"``; returns their number.

    Each moving grain (not ``iso``) is given the sub-steps its travel bound
    ``b`` needs (:func:`travel_bound`, :func:`rate_for`).  Two grains that
    may meet within the step (a gap within ``1.5 (b_i + b_j) + c D_min``)
    take the larger of their counts, until no such pair differs: grains of
    different rounds then stand apart for the whole step.  Round ``k``
    (``round_rate[k]`` sub-steps, the rounds in falling order) is
    ``round_of[g]`` of each grain; ``bound`` gets the bounds,
    ``pair_a``/``pair_b`` the pairs (all grains share one round when they
    are too many to keep).
    """
    unit = par[P_SUBSTEP] * d_min
    n_rates = 1
    round_rate[0] = n_sub
    while round_rate[n_rates - 1] > 1:
        round_rate[n_rates] = (round_rate[n_rates - 1] + 1) // 2
        n_rates += 1
    b_max = 0.0
    for q in range(nmov[0]):
        i = moving[q]
        round_of[i] = 0
        if iso[i]:
            continue
        b = travel_bound(i, h, pos, vel, gconst, par)
        bound[i] = b
        b_max = max(b_max, b)
        r = rate_for(b, n_sub, unit)
        k = 0
        while round_rate[k] != r:
            k += 1
        round_of[i] = k
    # the pairs that may change a round: each has a grain slower than the fastest (found from its side)
    n_pairs = 0
    for q in range(nmov[0]):
        i = moving[q]
        if iso[i] or round_of[i] == 0:
            continue
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        ri = gconst[i, G_R]
        nc = neighbours(i, x, ri + _MEET_SAFETY * (bound[i] + b_max) + unit, cand, pos, gconst, length, width,
                        levels, z0, head, nxt, nbl, nbf)
        for c in range(nc):
            j = cand[c]
            sj = state[j]
            if j == i or (j < i and round_of[j] > 0) or iso[j] or not (sj == FREE or sj == ROLL1 or sj == ROLL2):
                continue        # (a pair of two slower grains is found from the side of the first)
            gap = norm(sub(x, image_near(j, x, pos, length, width))) - ri - gconst[j, G_R]
            if gap > _MEET_SAFETY * (bound[i] + bound[j]) + unit:
                continue
            if n_pairs == pair_a.shape[0]:
                for q2 in range(nmov[0]):
                    round_of[moving[q2]] = 0
                return 1
            pair_a[n_pairs] = i
            pair_b[n_pairs] = j
            n_pairs += 1
    changed = True
    while changed:
        changed = False
        for p in range(n_pairs):
            ga = pair_a[p]
            gb = pair_b[p]
            if round_of[ga] != round_of[gb]:
                k = min(round_of[ga], round_of[gb])
                round_of[ga] = k
                round_of[gb] = k
                changed = True
    # only the rounds some grain takes, renumbered in the same order
    used = np.zeros(n_rates, dtype=np.bool_)
    for q in range(nmov[0]):
        used[round_of[moving[q]]] = True
    new_index = np.empty(n_rates, dtype=np.int64)
    n_rounds = 0
    for k in range(n_rates):
        if used[k]:
            new_index[k] = n_rounds
            round_rate[n_rounds] = round_rate[k]
            n_rounds += 1
    for q in range(nmov[0]):
        i = moving[q]
        round_of[i] = new_index[round_of[i]]
    return n_rounds


@njit_uncounted
def is_isolated(i, own, others, pos, state, gconst, length, width, levels, z0, head, nxt, nbl, nbf, cand):
    """Whether free grain ``i`` is farther than ``own`` from the floor and every stationary grain, and farther
    than ``own + others`` from every moving one (surface gaps).

    ``own`` and ``others`` bound, with room to spare, how far grain ``i`` and any
    other moving grain travel within the step: then it meets none of them, and
    none meets it.
    """
    r = gconst[i, G_R]
    tol = TOUCH_TOL * r
    if pos[i, 2] - r <= own + tol:
        return False
    x = (pos[i, 0], pos[i, 1], pos[i, 2])
    reach = own + others + tol
    # a grain of its last list that is near settles it at once; only a full query shows that none is
    start, nl = last_list(i, nbl, nbf)
    for c in range(nl):
        if _too_near(i, nbl[start + c], x, r, own + tol, reach, pos, state, gconst, length, width):
            return False
    nc = neighbours(i, x, r + reach, cand, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf)
    for c in range(nc):
        if _too_near(i, cand[c], x, r, own + tol, reach, pos, state, gconst, length, width):
            return False
    return True


@njit_uncounted
def _too_near(i, j, x, r, need_stationary, need_moving, pos, state, gconst, length, width):
    """Whether grain ``j`` (not ``i``, at ``x``, radius ``r``) is within the gap :func:`is_isolated` asks of it."""
    if j == i:
        return False
    need = need_stationary if is_stationary(state[j]) else need_moving
    return norm(sub(x, image_near(j, x, pos, length, width))) - r - gconst[j, G_R] <= need


@njit_uncounted
def advance_isolated(i, n_sub, h, own, pos, vel, gconst, par, length, width, levels, z0, head, nxt, gclass, nbl,
                     nbf, path):
    """Take the ``n_sub`` sub-steps ``h`` of isolated free grain ``i`` (:func:`is_isolated`) in one go.

    Each is the midpoint step :func:`advance_grain` takes when it finds no
    event, and the grain is moved (``move_to``) after each as there, so the
    run is the same to the last bit.  The sub-steps are worked out first
    (``path`` holds where each ends); if the grain strays farther than
    ``own`` from its start it keeps its place and False is returned: its
    step goes through the sub-steps with the others.
    """
    x = (pos[i, 0], pos[i, 1], pos[i, 2])
    v = (vel[i, 0], vel[i, 1], vel[i, 2])
    dx = dy = dz = 0.0
    for k in range(n_sub):
        x1, v1 = integrate_free(i, x, v, force_on(i, x, v, gconst, par), h, gconst, par)
        dx += x1[0] - x[0]
        dy += x1[1] - x[1]
        dz += x1[2] - x[2]
        if not (dx * dx + dy * dy + dz * dz <= own * own and math.isfinite(v1[0]) and math.isfinite(v1[1])
                and math.isfinite(v1[2])):
            return False
        path[k, 0], path[k, 1], path[k, 2] = x1
        x = (wrap_coordinate(x1[0], length), wrap_coordinate(x1[1], width), x1[2])
        v = v1
    cell = -1
    for k in range(n_sub):
        cell = move_to(i, (path[k, 0], path[k, 1], path[k, 2]), pos, length, width, levels, z0, head, nxt, gclass,
                       nbl, nbf, cell)
    for a in range(3):
        vel[i, a] = v[a]
    return True


@njit_uncounted
def advance_isolated_grains(dt, n_sub, slow_limit, own_rate, d_min, moving, nmov, pos, vel, state, gconst, par, length,
                            width, levels, z0, head, nxt, gclass, nbl, nbf, cand, iso, iso_list, path, counts):
    """Advance every isolated free grain (:func:`is_isolated`) through the ``n_sub`` sub-steps of the step.

    This runs at the step's start, before the lists are made and the others move.

    A grain whose travel bound is within ``slow_limit`` may take the slow
    rate (:func:`mark_slow_movers`) and is left to the sub-steps.  With
    ``own_rate`` (multi_rate) a grain takes the sub-steps of its own round
    (:func:`rate_for`), as it would with the others: no grain is in its reach.
    Flags the grains advanced in ``iso`` (listed in ``iso_list``) for the
    sub-steps to pass over; returns how many.
    """
    others = _ISOLATION_SAFETY * n_sub * par[P_SUBSTEP] * d_min     # c D_min a sub-step bounds every grain's travel
    n_iso = 0
    for q in range(nmov[0]):
        g = moving[q]
        if state[g] != FREE:
            continue
        b = travel_bound(g, dt, pos, vel, gconst, par)
        if b <= slow_limit:
            continue
        own = _ISOLATION_SAFETY * b
        if not is_isolated(g, own, others, pos, state, gconst, length, width, levels, z0, head, nxt, nbl, nbf, cand):
            continue
        n_g = rate_for(b, n_sub, par[P_SUBSTEP] * d_min) if own_rate else n_sub
        if advance_isolated(g, n_g, dt / n_g, own, pos, vel, gconst, par, length, width, levels, z0, head, nxt,
                            gclass, nbl, nbf, path):
            iso[g] = True
            iso_list[n_iso] = g
            n_iso += 1
            counts[C_GRAIN_SUBSTEPS] += n_g
            counts[C_ISOLATED] += n_g
    return n_iso
