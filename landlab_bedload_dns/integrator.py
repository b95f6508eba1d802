"""The time-step kernel (numba; PHYSICS.md §4-§5): :func:`run_steps`, and one grain's sub-step.

One step reads as a pipeline of stages, each a function of its own
(:func:`run_steps`):

1. :func:`.resting.retest_resting` — REST grains whose forcing or supports
   changed are re-tested; those that fail start moving (ROLL2, ROLL1 or FREE).
2. :func:`.substeps.substep_count` — the step is split into sub-steps so that
   no grain moves more than ``c D_min`` in one.  Before both,
   :func:`.forcing.update_factors` (turbulence) and
   :func:`.forcing.compute_shelter` (moving grains) update the forcing.  A
   free grain that nothing can meet within the step takes its sub-steps at
   once, without event search (:func:`.substeps.advance_isolated_grains`).
3. Each sub-step: contact impulses between touching moving grains
   (:func:`.moving_contacts.press_moving_contacts`), then
   :func:`advance_grain` for every moving grain, downstream first: integrate
   its state (:mod:`.motion`), locate the first event on the way (impact,
   contact loss, floor) by false position on its signed distance
   (:func:`.events.locate_event`), resolve it (:func:`resolve_impact`,
   :func:`.collisions.choose_moving_motion`) and go on with the rest of the
   sub-step.  Moving grains meet each other on their paths through the
   sub-step (:mod:`.paths`; option ``moving_contacts``), grains put back to an
   impact are queued, and :func:`.moving_contacts.undo_overlaps` is the
   safety net.
4. Wrap into the periodic box and keep the cell list current
   (:func:`.bookkeeping.move_to`).
5. :func:`.resting.settle_slow_grains`; bookkeeping: flux, diagnostics, event log.

Grains at REST or FIXED cost nothing unless flagged; buried grains are never
touched.  The kernel's modules, one concept each: :mod:`.layout` (array
columns, counters, tolerances), :mod:`.motion` (forces and the midpoint
integrators of each state), :mod:`.paths`, :mod:`.events`,
:mod:`.collisions`, :mod:`.moving_contacts`, :mod:`.resting`, :mod:`.spin`,
:mod:`.forcing`, :mod:`.substeps` and :mod:`.bookkeeping`.
"""

import math
import numpy as np

from numba import njit

from .bookkeeping import list_exposed, log_event, mark_dirty, move_to, set_moving
from .collisions import (
    choose_moving_motion, friction_impulse, pair_response, project_out_of_contacts, restitution, stokes_number,
)
from .contacts import add_scaled, dot, min_image, norm, scale, sub, tangential_part, unit
from .costs import (
    lap, PH_EVENT_LOCATION, PH_EVENT_RESOLUTION, PH_EVENT_SEARCH, PH_INTEGRATION, PH_ISOLATED, PH_LISTS,
    PH_MOVING_CONTACTS, PH_NEIGHBOURS, PH_OVERLAP_UNDO, PH_PATH_SETUP, PH_REST_TESTS, PH_SERIES, PH_SETTLING,
    PH_SHELTERING, PH_STANDING, PH_SUBSTEP_COUNT, PH_TURBULENCE, PH_TWO_RATES,
)
from .events import find_event, locate_event, note_start_overlaps, trial_event
from .feedback import bin_of, FB_BINS, relax, stress_profile
from .flow import FLOW_LOG_LAW, highest_centre
from .forcing import compute_shelter, turbulence_at, update_factors
from .layout import (
    BISECT_ITERS, C_BISECTIONS, C_CARRIED, C_FLOOR, C_GRAIN_SUBSTEPS, C_LOSSES, C_NB_CELLS, C_NB_LISTED, C_PROMOTED,
    C_REBOUND_MOVING, C_REBOUND_STATIONARY, C_SEPARATING, C_SEPARATING_IDLE, C_STALLED, C_STICK_MOVING,
    C_STICK_STATIONARY, C_SUBSTEPS, C_WAITED, EV_FLOOR, EV_IMPACT, EV_LOSS, F_LOST_TIME, F_LOST_X, F_LOST_Y, F_LOST_Z,
    F_MAX_OVERLAP, F_MB_ADVANCE, F_MB_HOLDING, F_MB_ISOLATED, F_MB_NET, F_MB_PAIRS, F_MB_PRESSED, F_MB_SETTLING,
    F_MB_STALLS, F_MB_START, F_MB_STATIONARY, F_MB_UNDO, G_EXPOSED, G_FC_EPOCH, G_INERT, G_NSHEL, G_R, G_SHEL, G_SX,
    G_SY, G_SZ, G_VOL, HELD, LOST, N_SERIES, N_TRAJ, N_TRAJ_I, OK, SLOW_TRAVEL, T_D0, T_REM, T_STATIC, TI_TOUCHED,
    TOO_MANY_SUBSTEPS, TOUCH_TOL,
)
from .motion import (
    allowed_motion, effective_mass, force_on, initial_rate, integrate_from, is_stationary, translational_mass,
)
from .moving_contacts import (
    drop_moving_contacts, path_is_clear, press_moving_contacts, put_back, stand_still, undo_overlaps,
)
from .neighbours import build_lists, F_CELLS, F_LISTED, neighbours, new_lists, reset_lists
from .options import (
    P_AMP, P_FB_DZ, P_FB_FLOOR, P_FB_MIN_SPEED, P_FB_TIME, P_FC_EPOCH, P_FEEDBACK, P_FLOW_KIND, P_GX, P_ISOLATED,
    P_MAX_SUBSTEPS, P_MU_IMPACT, P_NEIGHBOUR_LISTS, P_PATHS, P_RATES, P_RETEST_ALL, P_RHO, P_RHO_S, P_SHELTER,
    P_SUBSTEP, P_USTAR, P_Z0, P_ZD, RATES_MULTI, RATES_SHARED, RATES_TWO,
)
from .paths import has_path, on_path, path_centre, path_point, rolls_on_moving, start_path
from .resting import come_to_rest, forget_tested_range, retest_resting, settle_slow_grains, stationary_touching
from .spin import note_spin, set_spin
from .states import FIXED, FREE, MAX_SUPPORTS, REST, ROLL1, ROLL2
from .substeps import (
    advance_isolated_grains, assign_rounds, idle_in, mark_slow_movers, order_downstream_first, substep_count,
)
from .unmanaged import borrowed, hold, njit_uncounted

_MAX_EVENTS = 16
_MAX_ROUNDS = 64      # rounds of a step (multi_rate: n_sub halved down to 1)
# neighbour lists: room for this many entries a grain, and their skin in sub-step travels
# (c D_min): per sub-step of the step, and on top
_NB_ENTRIES = 64
_NB_SKIN_STEPS = 1.5
_NB_SKIN_SUBSTEPS = 3.0
_VISIBLE_SPEED = 0.1   # in u*: grains faster downstream count for the "visible" grain velocity
_SHELTER_MOVE = 0.05   # in D: a moving grain recomputes its sheltering once it moved this far
_FRESH_GRID_MOVING = 150    # moving grains at a call's start from which its 2-D work arrays are made anew


# ------------------------------------------------------------------ one grain, one sub-step
@njit_uncounted
def advance_grain(i, h, t, t_left0, pos, vel, state, contacts, supports, gconst, par, length, width, levels, z0,
                  head, nxt, gclass, nbl, nbf, cand, moving, slot, nmov, counts, fdiag, events, nev, ids, centres,
                  rsum, margin, traj, traj_i, stamp, queue, qinfo, clock, dirty, dirty_list, ndirty, shift, round_of):
    """Move grain ``i`` from where it stands, ``t_left0`` before the end of the sub-step ``[t, t + h]``, to its end.

    Events on the way are resolved in time order: other moving grains are met
    on their own paths through the sub-step (:func:`path_point`), ``margin``
    (m) being the farthest one can be from where it now stands.  The grain's
    own path is recorded in ``traj`` as it goes.  ``clock``: :mod:`.costs`.  A grain jammed at rest is
    queued for the REST test of the next step (``dirty``).  ``shift``: a work
    array of a float per grain (:func:`note_start_overlaps`); ``round_of``: the
    round of the step each grain takes its sub-steps in (:func:`resolve_impact`).
    """
    lap(clock, PH_INTEGRATION)
    t_left = t_left0
    stalls = 0
    ncand = 0
    met_1 = -1              # the moving grains it met at its last two events (-1: none)
    met_2 = -1
    for _ in range(_MAX_EVENTS):
        st = state[i]
        if st != FREE and st != ROLL1 and st != ROLL2:
            break
        if t_left <= 0.0:
            traj[i, T_REM] = 0.0
            return OK
        if drop_moving_contacts(i, t, h, pos, vel, state, contacts, supports, gconst, par, length, width, ids,
                                counts, events, nev, traj, traj_i, stamp):
            continue
        ca = contacts[i, 0]
        cb = contacts[i, 1]
        if stamp >= 0:
            start_path(i, t_left, False, pos, vel, state, contacts, traj, traj_i, stamp)
        x0 = (pos[i, 0], pos[i, 1], pos[i, 2])
        v0 = (vel[i, 0], vel[i, 1], vel[i, 2])
        d0 = initial_rate(i, st, x0, v0, ca, cb, pos, gconst, par, length, width)
        if stamp >= 0:
            traj[i, T_D0], traj[i, T_D0 + 1], traj[i, T_D0 + 2] = d0
        x1, v1 = integrate_from(i, st, x0, v0, d0, ca, cb, t_left, pos, gconst, par, length, width)
        if not (math.isfinite(x1[0]) and math.isfinite(x1[1]) and math.isfinite(x1[2])
                and math.isfinite(v1[0]) and math.isfinite(v1[1]) and math.isfinite(v1[2])):
            fdiag[F_LOST_TIME] = t
            fdiag[F_LOST_X], fdiag[F_LOST_Y], fdiag[F_LOST_Z] = x0
            return LOST
        r = gconst[i, G_R]
        reach = r + 2.0 * norm(sub(x1, x0)) + TOUCH_TOL * r + margin
        lap(clock, PH_NEIGHBOURS)
        ncand = neighbours(i, x0, reach, cand, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf)
        lap(clock, PH_EVENT_SEARCH)
        code, partner, gap, _ = find_event(i, st, x1, v1, ca, cb, cand, ncand, pos, gconst, par, length, width,
                                           traj, traj_i, stamp, 0.0, -1, shift[:0])
        if code != 0:
            # an event counted from zero: count the gaps from where the stretch starts (shifts only
            # remove events, so where there is none from zero there is none from them either)
            overlap0 = note_start_overlaps(i, x0, ca, cb, cand, ncand, pos, gconst, par, length, width, traj,
                                           traj_i, stamp, t_left, shift)
            if overlap0 > 0.0:
                fdiag[F_MAX_OVERLAP] = max(fdiag[F_MAX_OVERLAP], overlap0 * r)     # (gaps below count from shift)
                code, partner, gap, _ = find_event(i, st, x1, v1, ca, cb, cand, ncand, pos, gconst, par, length,
                                                   width, traj, traj_i, stamp, 0.0, -1, shift)
        if code == 0:
            lap(clock, PH_INTEGRATION)
            move_to(i, x1, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf)
            for a in range(3):
                vel[i, a] = v1[a]
            traj[i, T_REM] = 0.0
            fdiag[F_MAX_OVERLAP] = max(fdiag[F_MAX_OVERLAP], -gap * r)
            return OK
        # locate the event: the largest fraction of t_left that is still event-free
        lap(clock, PH_EVENT_LOCATION)
        counts[C_BISECTIONS] += 1
        lo = 0.0
        hi = 1.0
        xl, vl = x0, v0
        # an event already at the smallest fraction resolved needs no search
        s_min = 0.5**BISECT_ITERS
        c_m, p_m, _, _, _, _ = trial_event(i, st, x0, v0, d0, ca, cb, s_min * t_left, (1.0 - s_min) * t_left, -1,
                                           cand, ncand, pos, gconst, par, length, width, traj, traj_i, stamp, shift)
        if c_m != 0:
            code, partner = c_m, p_m
        else:
            lo, hi, xl, vl, gap, code, partner = locate_event(i, st, x0, v0, d0, x1, v1, gap, ca, cb, code, partner,
                                                              t_left, cand, ncand, pos, gconst, par, length, width,
                                                              traj, traj_i, stamp, shift)
        lap(clock, PH_EVENT_RESOLUTION)
        if lo == 0.0:
            counts[C_STALLED] += 1
            stalls += 1
        move_to(i, xl, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf)
        for a in range(3):
            vel[i, a] = vl[a]
        if lo > 0.0:
            fdiag[F_MAX_OVERLAP] = max(fdiag[F_MAX_OVERLAP], -gap * r)
        t_event = t + (h - t_left) + lo * t_left
        t_left -= lo * t_left
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        v = vl
        m0 = effective_mass(i, st, x, ca, cb, pos, gconst, par, length, width)
        note_spin(i, st, x, v, ca, cb, pos, gconst, par, length, width)
        if code == EV_FLOOR:
            state[i] = FIXED
            contacts[i, 0] = -1
            contacts[i, 1] = -1
            for a in range(3):
                vel[i, a] = 0.0
            set_moving(i, False, moving, slot, nmov)
            counts[C_FLOOR] += 1
            log_event(events, nev, counts, t_event, i, st, FIXED, x, -1)
            break
        partner_moving = code == EV_IMPACT and (state[partner] == FREE or state[partner] == ROLL1
                                                or state[partner] == ROLL2)
        if partner_moving and (stalls > 1 or partner == met_1 or partner == met_2):
            # pressed against moving grains with no room to move (it stalls, or meets
            # one of the last two again straight after their exchange): the model has
            # no contact force between moving grains, so the grain waits out the rest
            # of the sub-step rather than exchanging impulses without end
            counts[C_WAITED] += 1
            break
        met_2 = met_1
        met_1 = partner if partner_moving else -1
        if code == EV_IMPACT and stalls > 0 and not partner_moving:
            # no room to move with this velocity: the grain stops among the grains it
            # touches and starts again from rest, if the REST test lets it; a second
            # stall in one sub-step means it is jammed, and it rests
            fdiag[F_MB_STALLS] -= translational_mass(i, gconst) * v[0]      # it starts again from rest, or rests
            set_spin(i, (0.0, 0.0, 0.0), gconst)
            k = stationary_touching(i, x, cand, ncand, pos, gconst, state, length, width, ids, centres, rsum)
            if stalls > 1:
                come_to_rest(i, ids, k, state, contacts, vel, supports, gconst, par)
                # (it rests without passing the REST test: no factor is known to hold it, and the test of the
                # next step decides, as it would with every resting grain tested)
                forget_tested_range(i, gconst)
                mark_dirty(i, dirty, dirty_list, ndirty)
                new = REST
            else:
                new = choose_moving_motion(i, x, (0.0, 0.0, 0.0), ids, k, m0, pos, gconst, state, contacts, vel,
                                           supports, par, length, width, h)
            log_event(events, nev, counts, t_event, i, st, new, x, partner)
        elif code == EV_LOSS:
            counts[C_LOSSES] += 1
            k = 0
            if partner == 1:
                ids[0] = ca
                k = 1
            elif partner == 0:
                ids[0] = cb
                k = 1 if cb >= 0 else 0
            new = choose_moving_motion(i, x, v, ids, k, m0, pos, gconst, state, contacts, vel, supports,
                                       par, length, width, h)
            log_event(events, nev, counts, t_event, i, st, new, x, -1)
        elif not resolve_impact(i, partner, st, x, v, ca, cb, m0, t_event, t_left, h, pos, vel, state, contacts,
                                supports, gconst, par, length, width, cand, ncand, moving, slot, nmov, counts, events,
                                nev, ids, centres, rsum, levels, z0, head, nxt, gclass, nbl, nbf, margin, traj, traj_i,
                                stamp, queue, qinfo, fdiag, shift[:0], round_of):
            counts[C_WAITED] += 1
            break           # the partner moves away, or holds it: wait, the rest of this sub-step
        if is_stationary(state[i]):
            set_moving(i, False, moving, slot, nmov)
            break
        lap(clock, PH_INTEGRATION)
    else:
        counts[C_STALLED] += 1
    lap(clock, PH_STANDING)
    # it stops (rest, floor), waits or is stuck where it is for the rest of the sub-step
    stand_still(i, t_left, margin, cand, pos, vel, state, contacts, gconst, par, length, width, levels, z0, head,
                nxt, gclass, nbl, nbf, traj, traj_i, stamp, queue, qinfo, counts)
    return OK


@njit_uncounted
def resolve_impact(i, m, st, x, v, ca, cb, m0, t, t_left, h, pos, vel, state, contacts, supports, gconst, par,
                   length, width, cand, ncand, moving, slot, nmov, counts, events, nev, ids, centres, rsum, levels, z0,
                   head, nxt, gclass, nbl, nbf, margin, traj, traj_i, stamp, queue, qinfo, fdiag, no_shift, round_of):
    """Resolve the impact of moving grain ``i`` on grain ``m``, ``t_left`` before the sub-step ends (PHYSICS.md §4).

    A moving ``m`` is met where its path puts it at that time; if it has
    already gone past, it is put back there with its new velocity and queued
    (``queue``, ``qinfo``: length, capacity, whether a grain sitting out the
    sub-step joins it when met) to go on from there; if it has yet
    to get there, it is taken there when nothing is in the way (``cand`` is
    overwritten); a partner sitting out the sub-step joins it from the impact on
    when it belongs to a round still to come (``qinfo[2]`` is the first such
    round plus one, 0 for none; ``round_of``).  Returns
    False, changing nothing, when the pair separates (an overlap within the
    tolerance of the event search), and False when a holding partner and the
    grain's stationary contacts hold it still (:data:`HELD`, velocity zero).
    ``no_shift`` (an empty array) is what a partner's own overlap test counts
    its gaps from (:func:`path_is_clear`).
    """
    moving_partner = state[m] == FREE or state[m] == ROLL1 or state[m] == ROLL2
    # a partner that holds still for the rest of the sub-step (pressed where it
    # stands) does not give way: grain i meets it as it would a stationary grain
    # (the partner keeps the velocity it goes on with in the next sub-step)
    m_holds = moving_partner and on_path(m, state, traj_i, stamp) and traj[m, T_STATIC] > 0.0
    if moving_partner and not m_holds:
        xm, vm, t_m = path_point(m, t_left, pos, vel, traj, traj_i, stamp, gconst, par, length, width)
        cm = (x[0] + min_image(xm[0] - x[0], length), x[1] + min_image(xm[1] - x[1], width), xm[2])
        n = unit(sub(x, cm))
        vn = -dot(sub(v, vm), n)
        # each grain answers on the motions its state allows: no energy is made
        mi, mm, pn_i, pn_m, w, e = pair_response(i, st, x, ca, cb, m, state[m], xm, n, vn, pos, contacts, gconst,
                                                 par, length, width)
        # two moving grains pressed together by their forces: the impulse also leaves
        # them separating at the rate at which those forces would close the gap
        # within the rest of the sub-step
        a_i = scale(1.0 / mi, allowed_motion(i, st, x, force_on(i, x, v, gconst, par), pos, contacts, gconst, length,
                                             width))
        a_m = scale(1.0 / mm, allowed_motion(m, state[m], xm, force_on(m, xm, vm, gconst, par), pos, contacts,
                                             gconst, length, width))
        closing = -dot(sub(a_i, a_m), n) * t_left
        v_sep = max(e * max(vn, 0.0), closing, 0.0)
        if vn + v_sep <= 1e-3 * v_sep or w <= 1e-300:
            # already separating (to within 0.1 % of the rate asked): nothing to exchange
            counts[C_SEPARATING] += 1
            if stamp >= 0 and not has_path(m, traj_i, stamp):
                counts[C_SEPARATING_IDLE] += 1      # m sits the sub-step out (substep_rates)
            return False
        j_imp = (vn + v_sep) / w
        vi_new = add_scaled(v, j_imp / mi, pn_i)
        vm_new = add_scaled(vm, -j_imp / mm, pn_m)
        if par[P_MU_IMPACT] > 0.0:
            # Coulomb friction: equal and opposite along the contact's slip, on the allowed motions
            u_t = tangential_part(sub(vi_new, vm_new), n)
            slip = norm(u_t)
            if slip > 0.0:
                t_hat = scale(1.0 / slip, u_t)
                pt_i = allowed_motion(i, st, x, t_hat, pos, contacts, gconst, length, width)
                pt_m = allowed_motion(m, state[m], xm, t_hat, pos, contacts, gconst, length, width)
                w_t = dot(pt_i, t_hat) / mi + 1.0 / gconst[i, G_INERT] + dot(pt_m, t_hat) / mm + \
                    1.0 / gconst[m, G_INERT]
                j_t = friction_impulse(slip, w_t, par[P_MU_IMPACT], j_imp)
                vi_new = add_scaled(vi_new, -j_t / mi, pt_i)
                vm_new = add_scaled(vm_new, j_t / mm, pt_m)
        counts[C_REBOUND_MOVING if e > 0.0 else C_STICK_MOVING] += 1
        # (momentum the pair loses through the supports: the impulse acts on the motions they allow)
        fdiag[F_MB_PAIRS] += (translational_mass(i, gconst) * (vi_new[0] - v[0])
                              + translational_mass(m, gconst) * (vm_new[0] - vm[0]))
        if (qinfo[2] > 0 and stamp >= 0 and not has_path(m, traj_i, stamp) and round_of[m] >= qinfo[2]
                and qinfo[0] < qinfo[1]):
            # m sits out this sub-step in a later round (substep_rates): met where it
            # stands, it joins the sub-step from the impact on
            traj[m, T_REM] = t_left
            start_path(m, t_left, False, pos, vel, state, contacts, traj, traj_i, stamp)
            queue[qinfo[0]] = m
            qinfo[0] += 1
            counts[C_PROMOTED] += 1
        m_left = traj[m, T_REM]
        traj_i[i, TI_TOUCHED] = stamp
        traj_i[m, TI_TOUCHED] = stamp
        if on_path(m, state, traj_i, stamp):
            if m_left < t_m:
                # m went on past the impact: back to where it was then, to go on from there
                if put_back(m, xm, t_m, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf, traj, queue, qinfo,
                            counts):
                    m_left = t_m
            elif m_left > t_m and path_is_clear(m, xm, vm, t_m, i, margin, pos, vel, state, contacts, gconst, par,
                                                length, width, levels, z0, head, nxt, nbl, nbf, cand, traj, traj_i,
                                                stamp, no_shift):
                # m has yet to get there: take it along its path to the impact, to go on from there
                move_to(m, xm, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf)
                m_left = t_m
                counts[C_CARRIED] += 1
        for a in range(3):
            vel[i, a] = vi_new[a]
            vel[m, a] = vm_new[a]
        # rolling grains keep their constraints: drop velocity into their supports
        for g in (i, m):
            sg = state[g]
            if sg == ROLL1 or sg == ROLL2:
                xg = (pos[g, 0], pos[g, 1], pos[g, 2])
                vg = (vel[g, 0], vel[g, 1], vel[g, 2])
                mg = effective_mass(g, sg, xg, contacts[g, 0], contacts[g, 1], pos, gconst, par, length, width)
                # the impulse acts on the rolling motion (its inertia includes the spin): the spin follows it
                note_spin(g, sg, xg, vg, contacts[g, 0], contacts[g, 1], pos, gconst, par, length, width)
                k = 0
                for c in (contacts[g, 0], contacts[g, 1]):
                    if c >= 0:
                        ids[k] = c
                        k += 1
                vg = project_out_of_contacts(vg, xg, ids, k, pos, length, width)
                new = choose_moving_motion(g, xg, vg, ids, k, mg, pos, gconst, state, contacts, vel, supports,
                                           par, length, width, h)
                if new != sg:
                    log_event(events, nev, counts, t, g, sg, new, xg, i if g == m else m)
                if new == REST:
                    set_moving(g, False, moving, slot, nmov)
                    if g == m:
                        stand_still(m, m_left, margin, cand, pos, vel, state, contacts, gconst, par, length, width,
                                    levels, z0, head, nxt, gclass, nbl, nbf, traj, traj_i, stamp, queue, qinfo, counts)
        if on_path(m, state, traj_i, stamp):
            start_path(m, m_left, False, pos, vel, state, contacts, traj, traj_i, stamp)
        return True
    vx_in = v[0]
    n = unit(sub(x, path_centre(m, x, t_left, pos, traj, traj_i, stamp, gconst, par, length, width)))
    vn = -dot(v, n)
    if vn < 0.0:
        vn = 0.0
    e = restitution(stokes_number(vn, 2.0 * gconst[i, G_R], par), par)
    if m_holds:
        traj_i[i, TI_TOUCHED] = stamp
        traj_i[m, TI_TOUCHED] = stamp
    if e > 0.0:
        # rebound off m; other contacts met at the same time are inelastic
        v = add_scaled(v, (1.0 + e) * vn, n)
    if par[P_MU_IMPACT] > 0.0 and (e > 0.0 or m_holds):
        # friction at a rebound, and at every meeting of a (holding) moving grain
        m_t = translational_mass(i, gconst)
        u_t = tangential_part(v, n)
        slip = norm(u_t)
        j_t = friction_impulse(slip, 1.0 / m_t + 1.0 / gconst[i, G_INERT], par[P_MU_IMPACT],
                               m_t * (1.0 + e) * vn)
        if j_t > 0.0:
            v = add_scaled(v, -j_t / (m_t * slip), u_t)
    k = 0
    for c in (ca, cb):
        if c >= 0:
            ids[k] = c
            k += 1
    # every stationary grain it touches now: m, and any other met at the same time
    nt = stationary_touching(i, x, cand, ncand, pos, gconst, state, length, width, ids[k:], centres, rsum)
    k2 = k
    for q in range(nt):
        j = ids[k + q]
        dup = False
        for s in range(k):
            if ids[s] == j:
                dup = True
        if not dup and (e == 0.0 or j != m):
            ids[k2] = j
            k2 += 1
    k = k2
    if m_holds and e == 0.0 and k < ids.shape[0]:
        # the holding partner stands for the rest of the sub-step: like a stationary
        # grain it may carry the grain from now on (PHYSICS.md §2: the grains a moving
        # grain touches are treated as stationary during that contact)
        ids[k] = m
        k += 1
    v = project_out_of_contacts(v, x, ids, k, pos, length, width)
    if m_holds:
        counts[C_REBOUND_MOVING if e > 0.0 else C_STICK_MOVING] += 1
    elif e > 0.0:
        counts[C_REBOUND_STATIONARY] += 1
    else:
        counts[C_STICK_STATIONARY] += 1
    new = choose_moving_motion(i, x, v, ids, k, m0, pos, gconst, state, contacts, vel, supports, par, length,
                               width, h)
    # momentum the grain leaves with the grain it met (a holding partner gains none of it: §2's rule)
    fdiag[F_MB_HOLDING if m_holds else F_MB_STATIONARY] += translational_mass(i, gconst) * (vel[i, 0] - vx_in)
    if new == HELD:
        return False        # it stands, against the holding partner, for the rest of the sub-step
    log_event(events, nev, counts, t, i, st, new, x, m)
    return True


# ------------------------------------------------------------------ the step
@njit(cache=True)
def end_run(owned, par, nbf, counts, clock):
    """What :func:`run_steps` does on every way out: keep the work arrays it made (``owned``) to the end, switch
    the force cache off, count the neighbour queries, end the phase running (:mod:`.costs`)."""
    lap(clock, -1)
    hold(owned)
    counts[C_NB_LISTED] += int(nbf[F_LISTED])
    counts[C_NB_CELLS] += int(nbf[F_CELLS])
    par[P_FC_EPOCH] = -par[P_FC_EPOCH]


@njit_uncounted
def _px(moving, nmov, vel, gconst, iso, skip_isolated):
    """Streamwise momentum of the moving grains, ``sum (m + m_a) v_x`` (N s).

    With ``skip_isolated``, less that of the grains that went their step isolated (``iso``): the
    sub-steps pass them over, so differences across a sub-step's phases need them not.
    """
    p = 0.0
    for q in range(nmov[0]):
        i = moving[q]
        if not (skip_isolated and iso[i]):
            p += translational_mass(i, gconst) * vel[i, 0]
    return p


@njit(cache=True)
def new_work(n, par):
    """The work arrays of :func:`run_steps` for ``n`` grains and the options ``par`` (paths, ``max_substeps``).

    Examples
    --------
    >>> from landlab_bedload_dns.options import N_PARAMS, P_MAX_SUBSTEPS
    >>> par = np.zeros(N_PARAMS); par[P_MAX_SUBSTEPS] = 8
    >>> work = new_work(10, par)
    >>> len(work), work[2][6].shape
    (7, (8, 3))
    """
    max_pairs = 8 * n
    own_i = (np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64),
             np.empty(max_pairs, dtype=np.int64), np.empty(max_pairs, dtype=np.int64),
             np.empty(MAX_SUPPORTS, dtype=np.int64), np.empty(4 * n, dtype=np.int64), np.empty(3, dtype=np.int64),
             np.empty(2 * n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64),
             np.empty(n, dtype=np.int64), np.empty(1, dtype=np.int64), np.empty(n, dtype=np.int64),
             np.empty(_MAX_ROUNDS, dtype=np.int64))
    own_f = (np.empty(max_pairs), np.empty(MAX_SUPPORTS), np.empty(n), np.empty(n))
    own_2, own_2i = new_grid_arrays(n, par)
    own_b = (np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_))
    own_nb = new_lists(n, _NB_ENTRIES * n, True)
    # the fluid's loss to the moving grains (:mod:`.feedback`): this step's drag by bin, the stress profile
    own_fb = (np.empty(FB_BINS), np.empty(FB_BINS), np.empty(FB_BINS + 1))
    return own_i, own_f, own_2, own_2i, own_b, own_nb, own_fb


@njit(cache=True)
def new_grid_arrays(n, par):
    """The two-dimensional work arrays of :func:`run_steps` (:func:`new_work`): pairs, paths, starts."""
    max_pairs = 8 * n
    # the paths of a sub-step: a row per grain (its present stretch), then the
    # earlier stretches, then the count of those
    n_earlier = 4 * n if par[P_PATHS] > 0.0 else 0
    own_2 = (np.empty((max_pairs, 3)), np.empty((max_pairs, 4)), np.empty((MAX_SUPPORTS, 3)),
             np.empty((n + n_earlier + 1, N_TRAJ)), np.empty((n, 6)), np.empty((n, 3)),
             np.empty((int(par[P_MAX_SUBSTEPS]), 3)))
    own_2i = (np.empty((n + n_earlier + 1, N_TRAJ_I), dtype=np.int64), np.empty((n, 3), dtype=np.int64))
    return own_2, own_2i


@njit_uncounted
def reset_work(work, n, par):
    """Clear what :func:`run_steps` reads before it writes, as a call starts (the rest it writes first; the
    paths it clears itself)."""
    own_i, own_f, _, _, own_b, own_nb, own_fb = work
    own_i[7][:] = 0             # qinfo
    own_i[9][:] = -1            # step_of
    own_i[12][:] = 0            # n_exposed
    own_i[13][:] = 0            # round_of
    own_f[2][:] = 0.0           # shift
    for b in own_b:
        b[:] = False
    own_fb[0][:] = 0.0
    own_fb[1][:] = 1.0
    own_fb[2][:] = 0.0
    reset_lists(own_nb[0], own_nb[1], n, par[P_NEIGHBOUR_LISTS] > 0.0)


@njit(cache=True)
def run_steps(n_steps, dt, step0, pos, vel, state, contacts, supports, gconst, par, fluct, length, width, levels,
              z0, head, nxt, gclass, moving, slot, nmov, dirty, dirty_list, ndirty, counts, fdiag, events, nev,
              series, fraction, drag, d_min, r_max, work_arrays, clock):
    """Advance the patch ``n_steps`` steps of ``dt``, from step ``step0`` of its life.

    Step ``k`` of the patch starts at ``t = k dt`` exactly (a product, not a
    running sum), so a run split into calls meets the same times as one call.

    After step k, ``series[k]`` holds the flux ``q = sum V_i v_x,i / (L W)``
    (m**2/s), the number of moving grains and the sum of their ``v_x`` (m/s),
    the same two for the grains moving downstream faster than ``0.1 u*``
    (what a camera sees moving), the streamwise drag of the moving grains
    per bed area (Pa: the momentum the flow gives them) and, from column 6
    on, ``q`` of each size fraction (``fraction[i]`` the fraction of grain
    ``i``).

    ``drag`` holds the drag per bed area of the moving grains in the bins of
    :mod:`.feedback`, relaxed over ``par[P_FB_TIME]``; with ``fluid_feedback``
    the flow of the next step loses it.

    ``fluct`` is the turbulence record on the grid ``par[P_FL_T0] + k par[P_FL_DT]``
    (read only when the amplitude ``par[P_AMP]`` is not zero).

    ``work_arrays``: from :func:`new_work` for these grains and ``par``
    (kept over the calls of a run: made anew for each call of ten steps they
    cost 0.8 ms of the call's time on 6234 grains; the two-dimensional ones are
    made anew where :data:`_FRESH_GRID_MOVING` grains or more move).  ``clock`` times the phases
    of the steps when profiling is on (:mod:`.costs`).

    Returns ``(code, steps_done, grain)``: OK, LOST (grain's position or
    velocity became non-finite) or TOO_MANY_SUBSTEPS.
    """
    # the arrays of the caller, without reference counting (see :mod:`.unmanaged`)
    pos, vel, state, contacts, supports = borrowed(pos), borrowed(vel), borrowed(state), borrowed(contacts), \
        borrowed(supports)
    gconst, par, fluct, levels, head, nxt, gclass = borrowed(gconst), borrowed(par), borrowed(fluct), \
        borrowed(levels), borrowed(head), borrowed(nxt), borrowed(gclass)
    moving, slot, nmov, dirty, dirty_list, ndirty = borrowed(moving), borrowed(slot), borrowed(nmov), \
        borrowed(dirty), borrowed(dirty_list), borrowed(ndirty)
    counts, fdiag, events, nev, series, fraction = borrowed(counts), borrowed(fdiag), borrowed(events), \
        borrowed(nev), borrowed(series), borrowed(fraction)
    drag = borrowed(drag)
    clock = borrowed(clock)
    # a new epoch of the force cache (par and gconst may have changed since the last call)
    par[P_FC_EPOCH] = abs(par[P_FC_EPOCH]) + 1.0
    n = pos.shape[0]
    paths = par[P_PATHS] > 0.0
    # the caller's work arrays (:func:`new_work`), cleared where a call starts from cleared ones
    reset_work(work_arrays, n, par)
    own_i, own_f, own_2, own_2i, own_b, own_nb, own_fb = work_arrays
    if nmov[0] >= _FRESH_GRID_MOVING:
        # the loops over many moving grains run faster on two-dimensional arrays made for the call than
        # on kept ones (why is not known); making them costs 0.6 ms a call on 6234 grains
        own_2, own_2i = new_grid_arrays(n, par)
    # a row per grain, cleared; the rows of earlier stretches are written before they are read
    # (start_path), so they are not (clearing them all cost 2 % of a run at tau* = 0.1)
    own_2[3][:n] = 0.0
    own_2i[0][:n] = -1
    own_2i[0][-1] = -1
    step_drag, phi, deficit = borrowed(own_fb[0]), borrowed(own_fb[1]), borrowed(own_fb[2])
    fed_back = par[P_FEEDBACK] > 0.0 and par[P_FLOW_KIND] == FLOW_LOG_LAW
    tau_bed = par[P_RHO] * par[P_USTAR] ** 2
    fb_weight = min(1.0, dt / par[P_FB_TIME]) if par[P_FB_TIME] > 0.0 else 1.0
    weight_x = (par[P_RHO_S] - par[P_RHO]) * par[P_GX]
    buf, cand, work = borrowed(own_i[0]), borrowed(own_i[1]), borrowed(own_i[2])
    pair_i, pair_j, ids, queue, qinfo, check = borrowed(own_i[3]), borrowed(own_i[4]), borrowed(own_i[5]), \
        borrowed(own_i[6]), borrowed(own_i[7]), borrowed(own_i[8])
    step_of, iso_list = borrowed(own_i[9]), borrowed(own_i[10])
    # the grains whose turbulent factor is set each step (:func:`.bookkeeping.list_exposed`)
    exposed, n_exposed = borrowed(own_i[11]), borrowed(own_i[12])
    # the round of the step each moving grain takes its sub-steps in, and each round's count of them
    round_of, round_rate = borrowed(own_i[13]), borrowed(own_i[14])
    n_exposed[0] = list_exposed(state, gconst, exposed)
    pair_lam, rsum, shift, bound = borrowed(own_f[0]), borrowed(own_f[1]), borrowed(own_f[2]), borrowed(own_f[3])
    pair_n, pair_k, centres, traj, start, step_x = borrowed(own_2[0]), borrowed(own_2[1]), borrowed(own_2[2]), \
        borrowed(own_2[3]), borrowed(own_2[4]), borrowed(own_2[5])
    iso_path = borrowed(own_2[6])
    traj_i, start_i = borrowed(own_2i[0]), borrowed(own_2i[1])
    slow, listed, iso = borrowed(own_b[0]), borrowed(own_b[1]), borrowed(own_b[2])
    # the moving grains' neighbour lists, made anew each step (:mod:`.neighbours`)
    nbl, nbf = borrowed(own_nb[0]), borrowed(own_nb[1])
    n_work = 0
    stamp = 0 if paths else -1
    margin = 2.0 * par[P_SUBSTEP] * d_min if paths else 0.0
    rates = int(par[P_RATES]) if paths else RATES_SHARED        # (the other rates need the paths)
    area = length * width
    sheltered = par[P_SHELTER] > 0.0 and par[P_FLOW_KIND] == FLOW_LOG_LAW
    v_visible = _VISIBLE_SPEED * par[P_USTAR]
    v_lost2 = (par[P_FB_MIN_SPEED] * par[P_USTAR]) ** 2      # the flow loses the drag of grains at least this fast
    t = step0 * dt
    for step in range(n_steps):
        p_step = _px(moving, nmov, vel, gconst, iso, False)
        lap(clock, PH_TURBULENCE)
        if fed_back:
            # the moving layer's drag against the stress the flow brings now: tau (1 + A f)^2 (the record at
            # t; with frozen advection the patch-mean flow is taken as the record's value at t)
            gust = 1.0 + par[P_AMP] * turbulence_at(t, fluct, par) if par[P_AMP] != 0.0 else 1.0
            stress_profile(drag, max(tau_bed * gust * gust, 1e-12 * tau_bed), par[P_FB_DZ], par[P_Z0], phi, deficit)
        if par[P_AMP] != 0.0 or fed_back:
            update_factors(t, exposed, n_exposed[0], pos, state, gconst, par, fluct, dirty, dirty_list, ndirty,
                           fed_back, phi, deficit)
        lap(clock, PH_SHELTERING)
        if sheltered:
            z_cap = math.nan            # worked out for the first grain that needs it
            for q in range(nmov[0]):
                i = moving[q]
                dx = min_image(pos[i, 0] - gconst[i, G_SX], length)
                dy = min_image(pos[i, 1] - gconst[i, G_SY], width)
                dz = pos[i, 2] - gconst[i, G_SZ]
                if dx * dx + dy * dy + dz * dz < (_SHELTER_MOVE * 2.0 * gconst[i, G_R]) ** 2:
                    continue
                if math.isnan(z_cap):
                    z_cap = highest_centre(pos, state != FREE)
                gconst[i, G_NSHEL] = compute_shelter(i, pos, gconst, state, par, length, width, levels, z0, head,
                                                     nxt, buf, gconst[i], G_SHEL, z_cap)
                gconst[i, G_FC_EPOCH] = 0.0         # its kept force had the old sheltering
                gconst[i, G_SX], gconst[i, G_SY], gconst[i, G_SZ] = pos[i, 0], pos[i, 1], pos[i, 2]
        lap(clock, PH_REST_TESTS)
        if par[P_RETEST_ALL] > 0.0:         # the skip of unchanged resting grains switched off
            for i in range(pos.shape[0]):
                if state[i] == REST:
                    forget_tested_range(i, gconst)
                    mark_dirty(i, dirty, dirty_list, ndirty)
        retest_resting(t, pos, vel, state, contacts, supports, gconst, par, length, width, levels, z0, head,
                       nxt, buf, moving, slot, nmov, dirty, dirty_list, ndirty, counts, events, nev, r_max, exposed,
                       n_exposed)
        lap(clock, PH_SUBSTEP_COUNT)
        for q in range(nmov[0]):
            i = moving[q]
            step_of[i] = step0 + step
            for a in range(3):
                step_x[i, a] = pos[i, a]
        n_sub = substep_count(dt, moving, nmov, pos, vel, gconst, par, d_min)
        if n_sub > par[P_MAX_SUBSTEPS]:
            end_run((own_2, own_2i), par, nbf, counts, clock)
            return TOO_MANY_SUBSTEPS, step, n_sub
        # the lists hold the grains within the skin of each moving grain's surface: 1.5 times what
        # the fastest travels in the step (the query's offset and the others' drift share it) and
        # three sub-step travels (a query's reach beyond the radius)
        skin = (_NB_SKIN_STEPS * n_sub + _NB_SKIN_SUBSTEPS) * par[P_SUBSTEP] * d_min
        # free grains that nothing can meet within the step take their sub-steps now, in one go
        # (and need no list); grains that may take the slow rate are left to it
        lap(clock, PH_ISOLATED)
        p_iso = _px(moving, nmov, vel, gconst, iso, False)
        n_iso = 0
        if par[P_ISOLATED] > 0.0:
            slow_limit = SLOW_TRAVEL * par[P_SUBSTEP] * d_min if rates != RATES_SHARED and n_sub > 1 else -1.0
            n_iso = advance_isolated_grains(dt, n_sub, slow_limit, rates == RATES_MULTI, d_min, moving, nmov, pos,
                                            vel, state, gconst, par, length, width, levels, z0, head, nxt, gclass, nbl,
                                            nbf, cand, iso, iso_list, iso_path, counts)
        fdiag[F_MB_ISOLATED] += _px(moving, nmov, vel, gconst, iso, False) - p_iso
        track = n_iso < nmov[0]     # some grain takes the sub-steps: keep their phases' budget (else none)
        lap(clock, PH_LISTS)
        build_lists(step0 + step, moving, nmov[0], iso, pos, gconst, skin, length, width, levels, z0, head, nxt, buf,
                    nbl, nbf)
        # two rates: grains that one sub-step of the whole step keeps within c D_min / 10,
        # and that no fast grain can reach, take that one, after the others' sub-steps;
        # multi_rate: each group of grains that may meet takes the sub-steps its fastest needs
        lap(clock, PH_TWO_RATES)
        n_rounds = 1
        round_rate[0] = n_sub
        if rates == RATES_MULTI and n_sub > 1:
            n_rounds = assign_rounds(dt, n_sub, moving, nmov, pos, vel, state, gconst, par, d_min, iso, round_of,
                                     round_rate, bound, pair_i, pair_j, levels, z0, head, nxt, nbl, nbf, cand, length,
                                     width)
        elif rates == RATES_TWO and n_sub > 1:
            if mark_slow_movers(dt, n_sub, moving, nmov, pos, vel, state, gconst, par, d_min, round_of, levels, z0,
                                head, nxt, nbl, nbf, cand, buf, length, width) > 0:
                n_rounds = 2
                round_rate[1] = 1
        n_total = 0
        for k in range(n_rounds):
            n_total += round_rate[k]
        rnd = 0             # the round of this sub-step, and its sub-step in the round
        sub_k = 0
        for sub_i in range(n_total):
            if sub_k == round_rate[rnd]:
                rnd += 1
                sub_k = 0
            tier = -1 if n_rounds == 1 else rnd
            h_s = dt / round_rate[rnd]
            t_sub = t + sub_k * h_s
            sub_k += 1
            if tier >= 0 and sub_i > 0:
                # a grain of a later round that joined the last sub-step when it was met stays in that one's round
                prev = rnd if sub_k > 1 else rnd - 1
                for q in range(nmov[0]):
                    g = moving[q]
                    if round_of[g] > prev and has_path(g, traj_i, stamp):
                        round_of[g] = prev
            counts[C_SUBSTEPS] += 1
            lap(clock, PH_MOVING_CONTACTS)
            p_a = _px(moving, nmov, vel, gconst, iso, True) if track else 0.0
            press_moving_contacts(h_s, pos, vel, state, contacts, gconst, par, length, width, levels, z0, head, nxt,
                                  gclass, nbl, nbf, cand, moving, nmov, round_of, tier, iso, pair_i, pair_j, pair_n,
                                  pair_k, pair_lam, counts)
            p_b = _px(moving, nmov, vel, gconst, iso, True) if track else 0.0
            fdiag[F_MB_PRESSED] += p_b - p_a
            lap(clock, PH_PATH_SETUP)
            nm = nmov[0]
            if paths:
                stamp += 1
                traj_i[traj_i.shape[0] - 1, 0] = 0
            qinfo[0] = 0
            qinfo[1] = min(queue.shape[0], 4 * nm + 16)
            qinfo[2] = tier + 1 if 0 <= tier < n_rounds - 1 else 0     # later rounds' grains join when met
            # grains ahead first: a grain that follows another mostly meets it
            # after it has gone its way
            for q in range(nm):
                g = moving[q]
                if iso[g]:
                    continue        # it went its whole step (advance_isolated_grains)
                idle = idle_in(g, tier, round_of)       # it stands, and is met, where it is
                if not idle:
                    traj[g, T_REM] = h_s
                if paths:
                    if not idle:
                        # the path each grain is seen on starts from its motion on stationary contacts
                        drop_moving_contacts(g, t_sub, h_s, pos, vel, state, contacts, supports, gconst, par,
                                             length, width, ids, counts, events, nev, traj, traj_i, -1)
                        start_path(g, h_s, is_stationary(state[g]), pos, vel, state, contacts, traj, traj_i, stamp)
                    for a in range(3):
                        start[g, a] = pos[g, a]
                        start[g, 3 + a] = vel[g, a]
                    start_i[g, 0] = state[g]
                    start_i[g, 1] = contacts[g, 0]
                    start_i[g, 2] = contacts[g, 1]
            p_c = _px(moving, nmov, vel, gconst, iso, True) if track else 0.0
            fdiag[F_MB_START] += p_c - p_b
            n_work = order_downstream_first(work, n_work, moving, nm, slot, listed, pos)
            n_queued = 0
            q = 0
            while q < nm or n_queued < qinfo[0]:
                if q < nm:
                    i = work[q]
                    q += 1
                else:
                    i = queue[n_queued]     # grains put back to an impact go on from there
                    n_queued += 1
                if (slot[i] < 0 or iso[i] or (paths and not on_path(i, state, traj_i, stamp))
                        or traj[i, T_REM] <= 0.0):
                    continue        # (a grain that sits out the sub-step has no path in it)
                counts[C_GRAIN_SUBSTEPS] += 1
                code = advance_grain(i, h_s, t_sub, traj[i, T_REM], pos, vel, state, contacts, supports, gconst, par,
                                     length, width, levels, z0, head, nxt, gclass, nbl, nbf, cand, moving, slot, nmov,
                                     counts, fdiag, events, nev, ids, centres, rsum, margin, traj, traj_i, stamp,
                                     queue, qinfo, clock, dirty, dirty_list, ndirty, shift, round_of)
                if code != OK:
                    end_run((own_2, own_2i), par, nbf, counts, clock)
                    return code, step, i
            lap(clock, PH_OVERLAP_UNDO)
            p_d = _px(moving, nmov, vel, gconst, iso, True) if track else 0.0
            fdiag[F_MB_ADVANCE] += p_d - p_c
            if paths:
                undo_overlaps(work, nm, start, start_i, pos, vel, state, contacts, supports, gconst, par, length,
                              width, levels, z0, head, nxt, gclass, nbl, nbf, cand, check, moving, slot, nmov, traj_i,
                              stamp, counts, dirty, dirty_list, ndirty, buf, r_max)
                # a moving grain that held still carried others for this sub-step only
                for q in range(nmov[0]):
                    g = moving[q]
                    if rolls_on_moving(g, state, contacts, traj, traj_i, -1):
                        drop_moving_contacts(g, t_sub + h_s, h_s, pos, vel, state, contacts, supports, gconst, par,
                                             length, width, ids, counts, events, nev, traj, traj_i, -1)
                fdiag[F_MB_UNDO] += (_px(moving, nmov, vel, gconst, iso, True) if track else 0.0) - p_d
        lap(clock, PH_SETTLING)
        p_f = _px(moving, nmov, vel, gconst, iso, False)
        for q in range(n_iso):
            iso[iso_list[q]] = False
        t = (step0 + step + 1) * dt
        settle_slow_grains(t, pos, vel, state, contacts, supports, gconst, par, length, width, levels, z0, head, nxt,
                           cand, moving, slot, nmov, slow, counts, events, nev, ids, centres, rsum, step_x, step_of,
                           step0 + step, dt)
        fdiag[F_MB_SETTLING] += _px(moving, nmov, vel, gconst, iso, False) - p_f
        lap(clock, PH_SERIES)
        q_sum = 0.0
        v_sum = 0.0
        n_fast = 0
        v_fast = 0.0
        for c in range(N_SERIES, series.shape[1]):
            series[step, c] = 0.0
        drag_sum = 0.0
        for q in range(nmov[0]):
            i = moving[q]
            qi = gconst[i, G_VOL] * vel[i, 0] / area
            q_sum += qi
            if gconst[i, G_EXPOSED] > 0.0:
                # the drag the flow gives it (the force less its weight), per bed area
                f_x = force_on(i, (pos[i, 0], pos[i, 1], pos[i, 2]), (vel[i, 0], vel[i, 1], vel[i, 2]), gconst,
                               par)[0]
                d_i = (f_x - weight_x * gconst[i, G_VOL]) / area
                drag_sum += d_i
                s_i = pos[i, 2] - par[P_ZD]
                if fed_back and s_i > par[P_FB_FLOOR] and vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2 >= v_lost2:
                    step_drag[bin_of(s_i, par[P_FB_DZ])] += d_i
            v_sum += vel[i, 0]
            if vel[i, 0] > v_visible:
                n_fast += 1
                v_fast += vel[i, 0]
            series[step, N_SERIES + fraction[i]] += qi
        series[step, 0] = q_sum
        series[step, 1] = nmov[0]
        series[step, 2] = v_sum
        series[step, 3] = n_fast
        series[step, 4] = v_fast
        series[step, 5] = drag_sum
        fdiag[F_MB_NET] += _px(moving, nmov, vel, gconst, iso, False) - p_step
        if fed_back:
            relax(drag, step_drag, fb_weight)
    end_run((own_2, own_2i), par, nbf, counts, clock)
    return OK, n_steps, -1
