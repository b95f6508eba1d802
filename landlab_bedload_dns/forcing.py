"""The flow forcing of the grains (numba; PHYSICS.md §3): turbulent factors, exposure and sheltering at a refresh."""

import math
import numpy as np

from numba import njit

from .bookkeeping import mark_dirty
from .cells import cell_query_box
from .contacts import min_image
from .feedback import ratio_from_terms, ratio_terms
from .flow import FLOW_LOG_LAW, highest_centre, SHELTER_TERMS, shelter_terms
from .layout import (
    G_DFACTOR, G_EXPOSED, G_F_HI, G_F_LO, G_FACTOR, G_NSHEL, G_R, G_SHEL, G_SX, G_SY, G_SZ, G_VR_KEY, G_VR_TERMS,
)
from .motion import is_stationary
from .options import (
    P_AMP, P_DECAY, P_ETA_S, P_FB_DZ, P_FL_DT, P_FL_ORIGIN, P_FL_T0, P_FLOW_KIND, P_FLUID_ACC, P_INV_UC, P_REACH, P_S0,
    P_SHELTER, P_Z0, P_ZD,
)
from .resting import forget_tested_range
from .states import FIXED, FREE, REST
from .unmanaged import njit_uncounted


@njit_uncounted
def turbulence_at(t, fluct, par):
    """Normalised fluctuation ``f`` at time ``t`` from the record on its grid.

    The grid is ``par[P_FL_T0] + j par[P_FL_DT]``; ``fluct[0]`` holds grid
    point ``j = par[P_FL_ORIGIN]``.  Position and weight are taken on the
    whole grid, so they do not depend on how much of the record was dropped,
    and a time within 1e-9 steps of a grid point reads that point: a run
    split in pieces reads exactly what one run reads.
    """
    u = (t - par[P_FL_T0]) / par[P_FL_DT]
    nearest = math.floor(u + 0.5)
    if abs(u - nearest) < 1e-9:
        u = nearest
    j = math.floor(u)
    w = u - j
    m = fluct.shape[0]
    k = j - int(par[P_FL_ORIGIN])
    if k < 0:
        k, w = 0, 0.0
    elif k > m - 2:
        k, w = m - 2, 1.0
    return (1.0 - w) * fluct[k] + w * fluct[k + 1]


@njit_uncounted
def update_factors(t, exposed, n_exposed, pos, state, gconst, par, fluct, dirty, dirty_list, ndirty, fed_back, phi,
                   deficit):
    """Set ``1 + A f(t - x / Uc)`` on every exposed grain; queue resting grains it may move.

    ``exposed[:n_exposed]`` holds the grains that may be exposed (:func:`.bookkeeping.list_exposed`), in order.
    With ``fed_back`` (``fluid_feedback`` in a log-law flow) the factor is
    also scaled by ``U / U0`` at the grain's centre
    (:func:`.feedback.velocity_ratio` of ``phi`` and ``deficit``).  A REST
    grain is re-tested only when its factor leaves the range it was already
    shown to withstand (see :func:`widen_tested_range`).
    """
    amp = par[P_AMP]
    inv_uc = par[P_INV_UC]
    dt = par[P_FL_DT]
    accelerating = par[P_FLUID_ACC] > 0.0
    # without advection every grain reads the record at t: once per step
    f_t = df_t = 0.0
    if amp != 0.0:
        f_t = turbulence_at(t, fluct, par)
        df_t = (turbulence_at(t + dt, fluct, par) - f_t) / dt
    for q in range(n_exposed):
        i = exposed[q]
        if state[i] == FIXED or gconst[i, G_EXPOSED] == 0.0:
            continue
        f, df = f_t, df_t
        if inv_uc != 0.0 and amp != 0.0:
            tau = t - pos[i, 0] * inv_uc
            f = turbulence_at(tau, fluct, par)
            df = (turbulence_at(tau + dt, fluct, par) - f) / dt
        gconst[i, G_FACTOR] = 1.0 + amp * f
        if fed_back:
            gconst[i, G_FACTOR] *= _velocity_ratio_kept(i, pos[i, 2] - par[P_ZD], phi, deficit, par[P_FB_DZ],
                                                        par[P_Z0], gconst)
        if accelerating:
            gconst[i, G_DFACTOR] = amp * df
        if state[i] != REST:
            continue
        if accelerating:
            forget_tested_range(i, gconst)   # two changing parameters: no range to trust
        if not (gconst[i, G_F_LO] <= gconst[i, G_FACTOR] <= gconst[i, G_F_HI]):
            mark_dirty(i, dirty, dirty_list, ndirty)


@njit_uncounted
def _velocity_ratio_kept(i, s, phi, deficit, dz, z0, gconst):
    """:func:`.feedback.velocity_ratio` of grain ``i``, whose terms from its height are kept in ``gconst``."""
    if not (gconst[i, G_VR_KEY] == s and gconst[i, G_VR_KEY + 1] == dz and gconst[i, G_VR_KEY + 2] == z0):
        gconst[i, G_VR_KEY], gconst[i, G_VR_KEY + 1], gconst[i, G_VR_KEY + 2] = s, dz, z0
        log_u0, b, log_in_bin = ratio_terms(s, dz, z0)
        gconst[i, G_VR_TERMS], gconst[i, G_VR_TERMS + 1], gconst[i, G_VR_TERMS + 2] = log_u0, b, log_in_bin
    return ratio_from_terms(gconst[i, G_VR_TERMS], int(gconst[i, G_VR_TERMS + 1]), gconst[i, G_VR_TERMS + 2], phi,
                            deficit)


@njit(cache=True)
def compute_shelter(i, pos, gconst, state, par, length, width, levels, z0, head, nxt, buf, row, off, z_cap):
    """Sheltering terms of grain ``i`` into ``row[off:]``; returns their number.

    ``z_cap``: the highest centre of a grain that can shelter another, one that is not flying
    (``highest_centre(pos, state != FREE)``).
    """
    r = gconst[i, G_R]
    z_lo = max(pos[i, 2] - r, par[P_ZD] + par[P_Z0])
    return shelter_terms(i, pos, gconst[:, G_R], state, length, width, levels, z0, head, nxt, buf, z_lo,
                         par[P_S0], par[P_ETA_S], par[P_DECAY], par[P_REACH], row, off, SHELTER_TERMS, z_cap)


@njit(cache=True)
def shelter_neighbourhood(changed, old_pos, pos, gconst, par, length, width, levels, z0, head, nxt, near):
    """Mark in ``near`` every grain whose sheltering a grain of ``changed`` can affect, and those grains.

    Grain ``i`` is sheltered by upstream grains ``j`` with
    ``0 < x_i - x_j <= reach D_j``, lateral overlap and a top above the
    lowest point of ``i`` the flow reaches (``shelter_terms``): the grains
    of the strip downstream of ``j`` for which ``j`` counts so, at the place
    it had at the last refresh (``old_pos``) or at the place it has now, are
    marked (:func:`_may_shelter`).  The datum is the one of the last refresh.
    """
    buf = np.empty(pos.shape[0], dtype=np.int64)
    z_flow = par[P_ZD] + par[P_Z0]
    for q in range(changed.shape[0]):
        j = changed[q]
        near[j] = True
        rj = gconst[j, G_R]
        ext = par[P_REACH] * rj          # half the strip's length, reach D_j / 2
        moved = old_pos[j, 0] != pos[j, 0] or old_pos[j, 1] != pos[j, 1] or old_pos[j, 2] != pos[j, 2]
        # the new place, and the old one if it moved (not: it only changed state)
        for k in range(2 if moved else 1):
            place = pos if k == 0 else old_pos
            # the query widens the strip by the largest radius of each size class: r_i is covered
            # and in height: j counts for a grain whose lowest point in the flow is below j's top, and only
            # exposed grains (a top above z_flow) are sheltered (``refresh_forcing``)
            n = cell_query_box(levels, z0, head, nxt, place[j, 0] + ext, place[j, 1], ext, rj, z_flow,
                               place[j, 2] + rj, buf)
            for a in range(n):
                i = buf[a]
                if not near[i] and _may_shelter(place[j, 0], place[j, 1], place[j, 2], rj, i, pos, gconst, par,
                                                z_flow, length, width):
                    near[i] = True


@njit_uncounted
def _may_shelter(xj, yj, zj, rj, i, pos, gconst, par, z_flow, length, width):
    """Whether a grain of radius ``rj`` at ``(xj, yj, zj)`` passes the tests of ``shelter_terms`` for grain ``i``
    (the same expressions), its state aside."""
    ri = gconst[i, G_R]
    if zj + rj <= max(pos[i, 2] - ri, z_flow):
        return False
    dx = min_image(pos[i, 0] - xj, length)
    if dx <= 0.0 or dx > par[P_REACH] * (2.0 * rj):
        return False
    dy = abs(min_image(pos[i, 1] - yj, width))
    return (min(ri, dy + rj) - max(-ri, dy - rj)) / (2.0 * ri) > 0.0


@njit(cache=True)
def refresh_forcing(exposed, datum_moved, pos, state, gconst, par, length, width, levels, z0, head, nxt, dirty,
                    dirty_list, ndirty, near):
    """Bring the exposure and sheltering of stationary grains up to date.

    REST grains whose forcing changed (exposure, sheltering, or the datum when
    ``datum_moved`` and they are exposed) forget their tested range and are
    queued for a REST test.
    Sheltering is recomputed for exposed REST grains with ``near`` set (a grain
    around them moved or changed state since the last refresh; see
    ``shelter_neighbourhood``), for newly exposed ones, and for all when the
    datum moved: it cannot have changed elsewhere.  Returns the number queued.
    """
    n = pos.shape[0]
    buf = np.empty(n, dtype=np.int64)
    tmp = np.empty(3 * SHELTER_TERMS)
    sheltered = par[P_SHELTER] > 0.0 and par[P_FLOW_KIND] == FLOW_LOG_LAW
    z_cap = highest_centre(pos, state != FREE) if sheltered else math.inf
    queued = 0
    for i in range(n):
        if not is_stationary(state[i]):
            continue
        e = 1.0 if exposed[i] else 0.0
        changed = datum_moved and e > 0.0       # (a buried grain feels its weight alone)
        if e != gconst[i, G_EXPOSED]:
            gconst[i, G_EXPOSED] = e
            changed = True
        if state[i] == REST and e > 0.0 and sheltered and (near[i] or changed or math.isnan(gconst[i, G_SX])):
            k = compute_shelter(i, pos, gconst, state, par, length, width, levels, z0, head, nxt, buf, tmp, 0,
                                z_cap)
            if k != int(gconst[i, G_NSHEL]):
                changed = True
            else:
                for a in range(3 * k):
                    if tmp[a] != gconst[i, G_SHEL + a]:
                        changed = True
                        break
            gconst[i, G_NSHEL] = k
            for a in range(3 * k):
                gconst[i, G_SHEL + a] = tmp[a]
            gconst[i, G_SX], gconst[i, G_SY], gconst[i, G_SZ] = pos[i, 0], pos[i, 1], pos[i, 2]
        if changed and state[i] == REST:
            forget_tested_range(i, gconst)
            if not dirty[i]:
                queued += 1
            mark_dirty(i, dirty, dirty_list, ndirty)
    return queued
