"""Collisions and the state they leave (numba; PHYSICS.md §4): the Stokes rule, restitution, impulses, and the
moving state a grain takes after an impact or a contact loss (:func:`choose_moving_motion`).
"""

import math
import numpy as np

from .contacts import add_scaled, cross, dot, groove_frame, norm, quasi_static_motion, scale, sub, tangential_part, unit
from .layout import G_R, HELD
from .motion import (
    allowed_motion, effective_mass, force_on, image_near, is_stationary, roll1_mass, roll1_normal_force,
    roll2_normal_forces, translational_mass,
)
from .options import P_E_CONST, P_E_DRY, P_GX, P_GY, P_GZ, P_MODE, P_NU, P_REST_MODEL, P_RHO, P_RHO_S, P_SPIN, P_ST_C
from .resting import come_to_rest, write_supports
from .spin import set_spin, spun_velocity
from .states import FREE, MAX_SUPPORTS, REST, ROLL1, ROLL2
from .unmanaged import njit_counted, njit_uncounted


@njit_counted
def choose_moving_motion(i, x, v, ids, k, m_before, pos, gconst, state, contacts, vel, supports, par,
                         length, width, h):
    """Set the state, contacts and velocity of moving grain ``i`` touching ``ids[:k]``.

    ``v`` has no component into any of the contacts.  Contacts it separates
    from are dropped.  With three or more contacts the grain stops and the
    REST test decides (the motion it starts from rest otherwise); with two it
    rolls in their groove if both normal forces are non-negative, else on the
    one that holds, else it flies free; with one it rolls on it if it is
    pressed on, else flies.  Entering a state of larger inertia (spin-up of a
    rolling grain) keeps ``(inertia * speed)``, so kinetic energy never rises.
    Moving grains among ``ids`` hold still for the rest of the sub-step
    (:func:`stands`): they carry a rolling grain like stationary ones, and
    three contacts that pass the REST test with one of them among them stop
    the grain for the rest of the sub-step, without a change of state (it is
    no resting grain).  Returns the new state, or ``HELD`` for that stop.
    """
    r = gconst[i, G_R]
    # separation threshold: round-off of projections, on the scale of the speed
    # or of the settling speed sqrt(g D)
    g_mag = math.sqrt(par[P_GX] ** 2 + par[P_GY] ** 2 + par[P_GZ] ** 2)
    sep_tol = 1e-9 * (norm(v) + math.sqrt(2.0 * r * g_mag)) + 1e-300
    keep = np.empty(MAX_SUPPORTS, dtype=np.int64)
    centres = np.empty((MAX_SUPPORTS, 3))
    rsum = np.empty(MAX_SUPPORTS)
    # stationary contacts first: only they can hold a resting grain
    order = np.empty(max(k, 1), dtype=np.int64)
    n_stat = 0
    for q in range(k):
        if is_stationary(state[ids[q]]):
            order[n_stat] = ids[q]
            n_stat += 1
    n_all = n_stat
    for q in range(k):
        if not is_stationary(state[ids[q]]):
            order[n_all] = ids[q]
            n_all += 1
    if n_stat >= 3:
        # a grain that meets its third contact without rebounding stops there if
        # the contacts hold it (PHYSICS.md §4, cessation)
        forces = np.empty(n_stat)
        for q in range(n_stat):
            c = image_near(order[q], x, pos, length, width)
            for a in range(3):
                centres[q, a] = c[a]
            rsum[q] = r + gconst[order[q], G_R]
        f = force_on(i, x, (0.0, 0.0, 0.0), gconst, par)
        st, a, b = quasi_static_motion(x, centres, rsum, n_stat, f, forces)
        if st == REST:
            come_to_rest(i, order, n_stat, state, contacts, vel, supports, gconst, par)
            return REST
    f_rest = force_on(i, x, v, gconst, par)
    m_trans = translational_mass(i, gconst)
    nk = 0
    n_stat_kept = 0
    for q in range(n_all):
        j = order[q]
        c = image_near(j, x, pos, length, width)
        n = unit(sub(x, c))
        # separating, unless the forces would bring it back within the sub-step
        # (no endless train of ever smaller inelastic bounces)
        pull_back = max(0.0, -dot(f_rest, n)) / m_trans * h
        if dot(v, n) > sep_tol + pull_back:
            continue
        if nk == MAX_SUPPORTS:
            break
        keep[nk] = j
        for a in range(3):
            centres[nk, a] = c[a]
        rsum[nk] = r + gconst[j, G_R]
        nk += 1
        if q < n_stat:
            n_stat_kept += 1
    new_state = FREE
    ca = -1
    cb = -1
    new_v = v
    if nk >= 3:
        forces = np.empty(nk)
        f = force_on(i, x, (0.0, 0.0, 0.0), gconst, par)
        st, a, b = quasi_static_motion(x, centres, rsum, nk, f, forces)
        new_v = (0.0, 0.0, 0.0)
        set_spin(i, (0.0, 0.0, 0.0), gconst)     # it stops, or starts again from rest
        if (st == REST or st < 0) and n_stat_kept < nk:
            # held by grains that stand only for the rest of the sub-step
            for ax in range(3):
                vel[i, ax] = 0.0
            return HELD
        if st == REST or st < 0:
            new_state = REST
            write_supports(i, keep, nk, supports)
        elif st == ROLL2:
            new_state, ca, cb = ROLL2, keep[a], keep[b]
        elif st == ROLL1:
            new_state, ca = ROLL1, keep[a]
    elif nk == 2:
        c1 = (centres[0, 0], centres[0, 1], centres[0, 2])
        c2 = (centres[1, 0], centres[1, 1], centres[1, 2])
        xo, a_hat, xi, _ = groove_frame(c1, c2, rsum[0], rsum[1])
        t_hat = cross(a_hat, scale(1.0 / xi, sub(x, xo)))
        vt = scale(dot(v, t_hat), t_hat)
        n1, n2 = roll2_normal_forces(i, x, vt, c1, c2, rsum[0], rsum[1], gconst, par)
        # the two-contact complementarity problem: exactly one active set is
        # consistent (both, one or none); a contact left inactive must open, its
        # gap accelerating apart: gap'' = n . x'' + |v|**2 / R >= 0
        new_state, ca, cb, new_v = ROLL2, keep[0], keep[1], vt
        if not (n1 >= 0.0 and n2 >= 0.0):
            m_free = translational_mass(i, gconst)
            f = force_on(i, x, vt, gconst, par)
            na = unit(sub(x, c1))
            nb = unit(sub(x, c2))
            v2 = dot(vt, vt)
            found = False
            for s in range(2):
                c = c1 if s == 0 else c2
                n_on = na if s == 0 else nb
                n_off = nb if s == 0 else na
                if roll1_normal_force(i, x, vt, c, rsum[s], gconst, par) < 0.0:
                    continue
                acc = add_scaled(scale(1.0 / roll1_mass(i, gconst, par), tangential_part(f, n_on)), -v2 / rsum[s],
                                 n_on)
                if dot(n_off, acc) + v2 / rsum[1 - s] >= 0.0:
                    new_state, ca, cb, new_v = ROLL1, keep[s], -1, vt
                    found = True
                    break
            if not found:
                acc = scale(1.0 / m_free, f)
                if dot(na, acc) + v2 / rsum[0] >= 0.0 and dot(nb, acc) + v2 / rsum[1] >= 0.0:
                    new_state, ca, cb, new_v = FREE, -1, -1, vt
    elif nk == 1:
        c = (centres[0, 0], centres[0, 1], centres[0, 2])
        vt1 = tangential_part(v, unit(sub(x, c)))
        if roll1_normal_force(i, x, vt1, c, rsum[0], gconst, par) >= 0.0:
            new_state, ca, new_v = ROLL1, keep[0], vt1
    if new_state != REST:
        write_supports(i, keep, 0, supports)
        if par[P_SPIN] > 0.0 and par[P_MODE] == 0 and (new_state == ROLL1 or new_state == ROLL2):
            # the spin it comes with (kept by note_spin, zero from rest) and the contact impulses at the contacts
            new_v = spun_velocity(i, new_state, x, new_v, ca, cb, pos, gconst, length, width)
        else:
            m_after = effective_mass(i, new_state, x, ca, cb, pos, gconst, par, length, width)
            if m_after > m_before:
                new_v = scale(m_before / m_after, new_v)
    state[i] = new_state
    contacts[i, 0] = ca
    contacts[i, 1] = cb
    for a in range(3):
        vel[i, a] = new_v[a]
    return new_state


@njit_uncounted
def _feasible(v, nn, k, tol):
    for q in range(k):
        if v[0] * nn[q, 0] + v[1] * nn[q, 1] + v[2] * nn[q, 2] < -tol:
            return False
    return True


@njit_counted
def project_out_of_contacts(v, x, ids, k, pos, length, width):
    """The velocity nearest to ``v`` that enters none of the contacts ``ids[:k]``.

    An inelastic multi-contact impact: ``v' = v + sum_a lambda_a n_a`` with
    ``lambda >= 0`` on an active set of at most three contacts, found by trying
    every active set (exact; impacts are rare).  Three independent active
    contacts give ``v' = 0``.
    """
    nn = np.empty((max(k, 1), 3))
    for q in range(k):
        n = unit(sub(x, image_near(ids[q], x, pos, length, width)))
        nn[q, 0], nn[q, 1], nn[q, 2] = n
    tol = 1e-12 * (norm(v) + 1e-300)
    if _feasible(v, nn, k, tol):
        return v
    best = (0.0, 0.0, 0.0)
    best_d = 1e300
    for a in range(k):
        na = (nn[a, 0], nn[a, 1], nn[a, 2])
        la = -dot(v, na)
        if la >= 0.0:
            w = add_scaled(v, la, na)
            d = la * la
            if d < best_d and _feasible(w, nn, k, tol):
                best, best_d = w, d
        for b in range(a + 1, k):
            nb = (nn[b, 0], nn[b, 1], nn[b, 2])
            c = dot(na, nb)
            det = 1.0 - c * c
            if det > 1e-12:
                ra, rb = -dot(v, na), -dot(v, nb)
                l1 = (ra - c * rb) / det
                l2 = (rb - c * ra) / det
                if l1 >= 0.0 and l2 >= 0.0:
                    w = add_scaled(add_scaled(v, l1, na), l2, nb)
                    d = norm(sub(w, v)) ** 2
                    if d < best_d and _feasible(w, nn, k, tol):
                        best, best_d = w, d
            for m in range(b + 1, k):
                nm = (nn[m, 0], nn[m, 1], nn[m, 2])
                det3 = dot(na, cross(nb, nm))
                if abs(det3) > 1e-9:
                    # all three active: v' . n = 0 for each independent normal, so v' = 0;
                    # admissible when -v is a non-negative combination of them
                    mv = scale(-1.0, v)
                    l1 = dot(mv, cross(nb, nm)) / det3
                    l2 = dot(na, cross(mv, nm)) / det3
                    l3 = dot(na, cross(nb, mv)) / det3
                    if l1 >= 0.0 and l2 >= 0.0 and l3 >= 0.0:
                        d = dot(v, v)
                        if d < best_d:
                            best, best_d = (0.0, 0.0, 0.0), d
    return best


@njit_uncounted
def restitution(st_number, par):
    """Coefficient of restitution at Stokes number ``st_number`` (0 at or below St_c)."""
    st_c = par[P_ST_C]
    if st_number <= st_c:
        return 0.0
    if par[P_REST_MODEL] == 1:
        return par[P_E_CONST]
    return par[P_E_DRY] * (1.0 - st_c / st_number)


@njit_uncounted
def stokes_number(vn, diameter, par):
    """``St = (rho_s / rho) v_n D / (9 nu)``."""
    return par[P_RHO_S] / par[P_RHO] * vn * diameter / (9.0 * par[P_NU])


@njit_uncounted
def pair_response(i, st, x, ca, cb, m, st_m, xm, n, vn, pos, contacts, gconst, par, length, width):
    """How moving grains ``i`` (at ``x``) and ``m`` (at ``xm``) answer an impulse along the normal ``n``.

    Each answers with the inertia and along the motions its state allows (a
    rolling grain's supports take the rest).  Returns their masses, the
    allowed parts of ``n``, the inverse inertia of the pair along ``n`` and
    the restitution of the approach speed ``vn`` (the pair's Stokes number
    taken with the harmonic mean diameter, symmetric in ``i`` and ``m``).
    """
    mi = effective_mass(i, st, x, ca, cb, pos, gconst, par, length, width)
    mm = effective_mass(m, st_m, xm, contacts[m, 0], contacts[m, 1], pos, gconst, par, length, width)
    pn_i = allowed_motion(i, st, x, n, pos, contacts, gconst, length, width)
    pn_m = allowed_motion(m, st_m, xm, n, pos, contacts, gconst, length, width)
    w = dot(pn_i, n) / mi + dot(pn_m, n) / mm
    d_pair = 4.0 * gconst[i, G_R] * gconst[m, G_R] / (gconst[i, G_R] + gconst[m, G_R])
    e = restitution(stokes_number(max(vn, 0.0), d_pair, par), par)
    return mi, mm, pn_i, pn_m, w, e


@njit_uncounted
def friction_impulse(slip, w_slip, mu, j_normal):
    """Tangential impulse of an impact: what stops a contact slipping at speed ``slip``, at most ``mu j_normal``.

    ``w_slip`` is the change of slip speed per unit impulse (the inverse
    masses and spin inertias of the grains that answer it).
    """
    if mu <= 0.0 or slip <= 0.0 or w_slip <= 0.0:
        return 0.0
    return min(slip / w_slip, mu * j_normal)
