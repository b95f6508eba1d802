"""Moving grains that touch (numba): contact impulses between them, overlaps, the safety net, waiting.

The model has no sustained contact force between moving grains; these are the
ways the kernel keeps them apart (option ``moving_contacts``).
"""

from .bookkeeping import log_event, move_to, set_moving
from .collisions import choose_moving_motion, pair_response, restitution, stokes_number
from .contacts import dot, norm, scale, sub, unit, wrap_coordinate
from .events import find_event
from .layout import (
    C_PRESSED, C_REWOUND, C_SEPARATED, C_UNDONE, EV_FLOOR, EV_IMPACT, G_R, OVERLAP_EPS, T_REM, T_STATIC, T_V, TI_STAMP,
    TI_STATE, TI_TOUCHED, TOUCH_TOL, UNDO_EPS,
)
from .motion import allowed_motion, effective_mass, force_on, image_near, is_stationary
from .neighbours import neighbours
from .paths import has_path, on_path, path_point, rolls_on_moving, stands, start_path
from .resting import flag_dependents
from .spin import note_spin
from .states import REST
from .substeps import idle_in
from .unmanaged import njit_uncounted

_PRESS_ITERS = 10      # Gauss-Seidel sweeps of the contact impulses between moving grains
_MEET_ALLOWED = 0.1    # meet_at_start: least share of the normal the grains' allowed motions keep


# ---------------------------------------------------------- meetings at a sub-step's start, the safety net, waiting
@njit_uncounted
def near_grains(g, tol, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf, cand):
    """The grains (in ``cand``, by index) within ``2 tol`` of its radius of grain ``g``.

    Returns its centre, its radius and their number.
    """
    x = (pos[g, 0], pos[g, 1], pos[g, 2])
    rg = gconst[g, G_R]
    reach = rg * (1.0 + 2.0 * tol)
    return x, rg, neighbours(g, x, reach, cand, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf)


@njit_uncounted
def meet_at_start(k, p, pos, vel, state, contacts, gconst, par, length, width):
    """Grain ``k``, put back to its sub-step start, meets grain ``p`` (where it stands) if they approach.

    The safety net found them overlapping: they met within the sub-step, and
    from the same start with the same velocities they would meet so again
    in every sub-step.  The impact is resolved where they are now (the
    normal impulse of PHYSICS.md §4 with the restitution of its Stokes
    number, on the motions each state allows; a stationary ``p`` does not
    move).
    """
    if contacts[k, 0] == p or contacts[k, 1] == p or contacts[p, 0] == k or contacts[p, 1] == k:
        return          # one carries the other: their constraint, not an impact
    x = (pos[k, 0], pos[k, 1], pos[k, 2])
    cp = image_near(p, x, pos, length, width)
    n = unit(sub(x, cp))
    vk = (vel[k, 0], vel[k, 1], vel[k, 2])
    vp = (vel[p, 0], vel[p, 1], vel[p, 2])
    vn = -dot(sub(vk, vp), n)
    if not vn > 0.0:
        return
    st = state[k]
    if is_stationary(state[p]):
        pn_k = allowed_motion(k, st, x, n, pos, contacts, gconst, length, width)
        if dot(pn_k, n) < _MEET_ALLOWED:
            return
        e = restitution(stokes_number(vn, 2.0 * gconst[k, G_R], par), par)
        dv = scale((1.0 + e) * vn / dot(pn_k, n), pn_k)
        for a in range(3):
            vel[k, a] += dv[a]
        return
    mk, mp, pn_k, pn_p, w, e = pair_response(k, st, x, contacts[k, 0], contacts[k, 1], p, state[p], cp, n, vn, pos,
                                             contacts, gconst, par, length, width)
    if w < _MEET_ALLOWED * (1.0 / mk + 1.0 / mp):
        return          # nearly square to the motions both may take: an impulse without bound
    j_imp = (1.0 + e) * vn / w
    for a in range(3):
        vel[k, a] += j_imp / mk * pn_k[a]
        vel[p, a] -= j_imp / mp * pn_p[a]


@njit_uncounted
def undo_overlaps(movers, n_movers, start, start_i, pos, vel, state, contacts, supports, gconst, par, length, width,
                  levels, z0, head, nxt, gclass, nbl, nbf, cand, check, moving, slot, nmov, traj_i, stamp, counts,
                  dirty, dirty_list, ndirty, buf, r_max):
    """Safety net at the end of a sub-step: a grain that moved and overlaps another goes back to its start.

    Moving grains meet each other on their paths (:func:`path_point`), but a
    partner's path ahead of where it stands is a prediction without its own
    events, so after moving grains met (``traj_i[:, TI_TOUCHED] == stamp``) an
    overlap can be left.
    The grain (or, if it is already back, the other, if that one moved) is put
    back where and as it was at the start of the sub-step (``start``,
    ``start_i``), until none overlaps: all back is the start, free of
    overlaps.  There it meets the grain it overlapped (:func:`meet_at_start`),
    or the same start would give the same overlap in the next sub-step.  A
    round tests the grains put back in the round before (only they have
    moved since), the first one every grain that met another;
    ``check`` (two halves of at least ``n`` entries) holds those lists.
    A grain put back that had come to rest in the sub-step moves again: the
    grains resting on it are flagged for the REST test (``dirty``; ``buf`` a
    work array of ``n`` entries).  Returns the number of grains put back.
    """
    n_undone = 0
    tol = UNDO_EPS
    half = check.shape[0] // 2
    cur = 0
    n_cur = 0
    for q in range(n_movers):
        g = movers[q]
        if traj_i[g, TI_TOUCHED] == stamp:
            check[n_cur] = g
            n_cur += 1
    for _round in range(n_movers + 1):
        if n_cur == 0:
            break
        nxt_off = half - cur
        n_next = 0
        for q in range(n_cur):
            g = check[cur + q]
            x, rg, nc = near_grains(g, tol, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf, cand)
            for c in range(nc):
                j = cand[c]
                if j == g:
                    continue
                cj = image_near(j, x, pos, length, width)
                if norm(sub(x, cj)) - rg - gconst[j, G_R] >= -tol * min(rg, gconst[j, G_R]):
                    continue
                if traj_i[g, TI_STAMP] == stamp and traj_i[g, TI_STATE] >= 0:
                    k = g
                elif traj_i[j, TI_STAMP] == stamp and traj_i[j, TI_STATE] >= 0:
                    k = j
                else:
                    continue
                if state[k] == REST:
                    # it came to rest in the sub-step, and grains may have come to rest on it since
                    flag_dependents(k, pos, gconst, state, supports, dirty, dirty_list, ndirty, levels, z0, head,
                                    nxt, buf, length, width, r_max)
                move_to(k, (start[k, 0], start[k, 1], start[k, 2]), pos, length, width, levels, z0, head, nxt,
                        gclass, nbl, nbf)
                state[k] = start_i[k, 0]
                contacts[k, 0] = start_i[k, 1]
                contacts[k, 1] = start_i[k, 2]
                for a in range(3):
                    vel[k, a] = start[k, 3 + a]
                for a in range(supports.shape[1]):
                    supports[k, a] = -1
                set_moving(k, True, moving, slot, nmov)
                meet_at_start(k, j if k == g else g, pos, vel, state, contacts, gconst, par, length, width)
                traj_i[k, TI_STATE] = -1        # back at its start (so never put back twice)
                traj_i[k, TI_TOUCHED] = stamp
                counts[C_UNDONE] += 1
                n_undone += 1
                check[nxt_off + n_next] = k
                n_next += 1
                if k == g:
                    break
        cur = nxt_off
        n_cur = n_next
    return n_undone


@njit_uncounted
def put_back(m, xm, t_m, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf, traj, queue, qinfo, counts):
    """Put moving grain ``m`` back to ``xm``, where it was ``t_m`` before the sub-step ends, and queue it to go on.

    Returns False, changing nothing, when the queue is full.
    """
    if qinfo[0] >= qinfo[1]:
        return False
    move_to(m, xm, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf)
    traj[m, T_REM] = t_m
    queue[qinfo[0]] = m
    qinfo[0] += 1
    counts[C_REWOUND] += 1
    return True


@njit_uncounted
def path_is_clear(m, xm, vm, t_m, other, margin, pos, vel, state, contacts, gconst, par, length, width, levels, z0,
                  head, nxt, nbl, nbf, cand, traj, traj_i, stamp, no_shift):
    """Whether grain ``m`` at ``xm`` overlaps no grain but ``other``, nor the floor.

    Each grain stands where it is ``t_m`` before the sub-step ends; gaps count
    from ``no_shift`` (an empty array: from zero).
    """
    r = gconst[m, G_R]
    reach = r * (1.0 + TOUCH_TOL) + margin
    nc = neighbours(m, (wrap_coordinate(xm[0], length), wrap_coordinate(xm[1], width), xm[2]), reach, cand, pos,
                    gconst, length, width, levels, z0, head, nxt, nbl, nbf)
    k = 0
    for q in range(nc):
        if cand[q] != other:
            cand[k] = cand[q]
            k += 1
    nc = k
    code, _, _, _ = find_event(m, state[m], xm, vm, contacts[m, 0], contacts[m, 1], cand, nc, pos, gconst, par,
                               length, width, traj, traj_i, stamp, t_m, -1, no_shift)
    return code != EV_IMPACT and code != EV_FLOOR


@njit_uncounted
def stand_still(i, t_hold, margin, cand, pos, vel, state, contacts, gconst, par, length, width, levels, z0, head, nxt,
                gclass, nbl, nbf, traj, traj_i, stamp, queue, qinfo, counts):
    """Grain ``i`` stands where it is, from ``t_hold`` before the end of the sub-step to the end.

    It holds still (a moving grain) or has stopped (at rest, or fixed on the
    floor).  Moving grains (within ``margin``) that have already gone past and
    now overlap it are put back to where they were at ``t_hold`` (a time at
    which they did not touch it), to go on from there and meet it standing.
    ``cand`` is overwritten.
    """
    if stamp < 0:
        return
    if has_path(i, traj_i, stamp):
        start_path(i, t_hold, True, pos, vel, state, contacts, traj, traj_i, stamp)
    traj_i[i, TI_TOUCHED] = stamp
    x = (pos[i, 0], pos[i, 1], pos[i, 2])
    r = gconst[i, G_R]
    reach = r * (1.0 + TOUCH_TOL) + margin
    ncand = neighbours(i, x, reach, cand, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf)
    for q in range(ncand):
        j = cand[q]
        if j == i or not on_path(j, state, traj_i, stamp) or traj[j, T_REM] >= t_hold or traj[j, T_STATIC] > 0.0:
            continue
        c = image_near(j, x, pos, length, width)
        if (norm(sub(x, c)) - r - gconst[j, G_R]) / r >= -OVERLAP_EPS:
            continue
        xj, vj, t_j = path_point(j, t_hold, pos, vel, traj, traj_i, stamp, gconst, par, length, width)
        traj_i[j, TI_TOUCHED] = stamp
        if put_back(j, xj, t_j, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf, traj, queue, qinfo,
                    counts):
            start_path(j, t_j, False, pos, vel, state, contacts, traj, traj_i, stamp)
            for a in range(3):
                traj[j, T_V + a] = vj[a]
                vel[j, a] = vj[a]


# ------------------------------------------------------------------ contacts on moving grains
@njit_uncounted
def drop_moving_contacts(i, t, h, pos, vel, state, contacts, supports, gconst, par, length, width, ids, counts,
                         events, nev, traj, traj_i, stamp):
    """Contacts of rolling grain ``i`` that move no longer carry it: its motion on the rest.

    A moving grain holding still for the rest of the sub-step (:func:`stands`,
    ``stamp``) goes on carrying it; at the start of a sub-step (``stamp`` -1)
    only stationary contacts do.  Returns whether it had such a contact (its
    state is then new).
    """
    if not rolls_on_moving(i, state, contacts, traj, traj_i, stamp):
        return False
    st = state[i]
    ca = contacts[i, 0]
    cb = contacts[i, 1]
    x = (pos[i, 0], pos[i, 1], pos[i, 2])
    v = (vel[i, 0], vel[i, 1], vel[i, 2])
    m0 = effective_mass(i, st, x, ca, cb, pos, gconst, par, length, width)
    note_spin(i, st, x, v, ca, cb, pos, gconst, par, length, width)
    k = 0
    for j in (ca, cb):
        if j >= 0 and stands(j, state, traj, traj_i, stamp):
            ids[k] = j
            k += 1
    new = choose_moving_motion(i, x, v, ids, k, m0, pos, gconst, state, contacts, vel, supports, par, length, width,
                               h)
    log_event(events, nev, counts, t, i, st, new, x, -1)
    return True


# ------------------------------------------------------------------ contact impulses between touching moving grains
@njit_uncounted
def separate_pair(i, j, x, n, overlap, mi, mj, pos, state, contacts, gconst, length, width, levels, z0, head, nxt,
                  gclass, nbl, nbf):
    """Move moving grains ``i`` (at ``x``) and ``j`` apart along their normal ``n`` by ``overlap``; returns i's centre.

    Each takes a share of the overlap in inverse proportion to its inertia along ``n``,
    along the motion its constraints allow (PHYSICS.md §5: constraints re-projected).
    """
    pi_ = allowed_motion(i, state[i], x, n, pos, contacts, gconst, length, width)
    xj = (pos[j, 0], pos[j, 1], pos[j, 2])
    mn = scale(-1.0, n)
    pj_ = allowed_motion(j, state[j], xj, mn, pos, contacts, gconst, length, width)
    wi = dot(pi_, n) / mi
    wj = dot(pj_, mn) / mj
    if not wi + wj > 1e-12 * (1.0 / mi + 1.0 / mj):
        return x
    s = overlap / (wi + wj)
    xi_new = (x[0] + s / mi * pi_[0], x[1] + s / mi * pi_[1], x[2] + s / mi * pi_[2])
    xj_new = (xj[0] + s / mj * pj_[0], xj[1] + s / mj * pj_[1], xj[2] + s / mj * pj_[2])
    move_to(i, xi_new, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf)
    move_to(j, xj_new, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf)
    return (pos[i, 0], pos[i, 1], pos[i, 2])


@njit_uncounted
def press_moving_contacts(h, pos, vel, state, contacts, gconst, par, length, width, levels, z0, head, nxt, gclass, nbl,
                          nbf, cand, moving, nmov, round_of, tier, iso, pi, pj, pn, pk, plam, counts):
    """Contact impulses between touching moving grains for one sub-step (projected Gauss-Seidel).

    Pairs of moving grains that touch and do not approach faster than their
    accelerations would close in ``h`` (resting contacts, not impacts) get
    non-negative impulses along their normals such that, at the middle of the
    sub-step, no pair approaches: ``u_n + a_n h / 2 >= 0``.  Each impulse acts on
    the motions the grain's constraints allow.  Impacts are left to the events.
    Grains that sit out the sub-step (:func:`idle_in`) are met by the events;
    isolated grains (``iso``, :func:`advance_isolated_grains`) touch none.
    First, every touching pair that overlaps deeper than the event tolerance
    (a partner's path ended short of its prediction) is moved apart to touch
    (:func:`separate_pair`, counted as ``separated_pairs``): counted from
    zero, every motion of either would be an impact at its very start, and
    the pair would stand still for good.
    """
    m_pairs = 0
    r_tol = TOUCH_TOL
    for q in range(nmov[0]):
        i = moving[q]
        if iso[i] or idle_in(i, tier, round_of):
            continue
        x, ri, nc = near_grains(i, r_tol, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf, cand)
        for c in range(nc):
            j = cand[c]
            if (j <= i or is_stationary(state[j]) or m_pairs >= pi.shape[0] or iso[j]
                    or idle_in(j, tier, round_of)):
                continue
            cj = image_near(j, x, pos, length, width)
            d = sub(x, cj)
            dist = norm(d)
            if dist - ri - gconst[j, G_R] > r_tol * min(ri, gconst[j, G_R]):
                continue
            n = scale(1.0 / dist, d)
            xj = (pos[j, 0], pos[j, 1], pos[j, 2])
            vi = (vel[i, 0], vel[i, 1], vel[i, 2])
            vj = (vel[j, 0], vel[j, 1], vel[j, 2])
            mi = effective_mass(i, state[i], x, contacts[i, 0], contacts[i, 1], pos, gconst, par, length, width)
            mj = effective_mass(j, state[j], xj, contacts[j, 0], contacts[j, 1], pos, gconst, par, length, width)
            overlap = ri + gconst[j, G_R] - dist
            if overlap > OVERLAP_EPS * min(ri, gconst[j, G_R]):
                x = separate_pair(i, j, x, n, overlap, mi, mj, pos, state, contacts, gconst, length, width, levels,
                                  z0, head, nxt, gclass, nbl, nbf)
                xj = (pos[j, 0], pos[j, 1], pos[j, 2])
                counts[C_SEPARATED] += 1
            ai = scale(1.0 / mi, allowed_motion(i, state[i], x, force_on(i, x, vi, gconst, par), pos, contacts,
                                                gconst, length, width))
            aj = scale(1.0 / mj, allowed_motion(j, state[j], xj, force_on(j, xj, vj, gconst, par), pos, contacts,
                                                gconst, length, width))
            a_n = dot(sub(ai, aj), n)
            u_n = dot(sub(vi, vj), n)
            if u_n < -abs(a_n) * h - 1e-9:
                continue                # an impact: the events handle it, with restitution
            wi = dot(allowed_motion(i, state[i], x, n, pos, contacts, gconst, length, width), n) / mi
            wj = dot(allowed_motion(j, state[j], xj, n, pos, contacts, gconst, length, width), n) / mj
            if wi + wj <= 1e-9 * (1.0 / mi + 1.0 / mj):
                continue        # neither can move along the normal (round-off): no impulse to find
            pi[m_pairs] = i
            pj[m_pairs] = j
            pn[m_pairs, 0], pn[m_pairs, 1], pn[m_pairs, 2] = n
            pk[m_pairs, 0] = 0.5 * a_n * h
            pk[m_pairs, 1] = mi
            pk[m_pairs, 2] = mj
            pk[m_pairs, 3] = wi + wj
            plam[m_pairs] = 0.0
            m_pairs += 1
    for _it in range(_PRESS_ITERS):
        for p in range(m_pairs):
            i = pi[p]
            j = pj[p]
            n = (pn[p, 0], pn[p, 1], pn[p, 2])
            u = (vel[i, 0] - vel[j, 0]) * n[0] + (vel[i, 1] - vel[j, 1]) * n[1] + (vel[i, 2] - vel[j, 2]) * n[2]
            lam = max(0.0, plam[p] - (u + pk[p, 0]) / pk[p, 3])
            dl = lam - plam[p]
            if dl == 0.0:
                continue
            plam[p] = lam
            xi_ = (pos[i, 0], pos[i, 1], pos[i, 2])
            xj_ = (pos[j, 0], pos[j, 1], pos[j, 2])
            di = scale(dl / pk[p, 1], allowed_motion(i, state[i], xi_, n, pos, contacts, gconst, length, width))
            dj = scale(-dl / pk[p, 2], allowed_motion(j, state[j], xj_, n, pos, contacts, gconst, length, width))
            for a in range(3):
                vel[i, a] += di[a]
                vel[j, a] += dj[a]
    counts[C_PRESSED] += m_pairs
