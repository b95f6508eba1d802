"""The time-step kernel and grain state machine (numba; PHYSICS.md §4-§5).

One step reads as a pipeline of stages, each a function of its own
(:func:`run_steps`):

1. :func:`retest_resting` — REST grains whose forcing or supports changed are
   re-tested; those that fail start moving (ROLL2, ROLL1 or FREE).
2. :func:`substep_count` — the step is split into sub-steps so that no grain
   moves more than ``c D_min`` in one.  Before both, :func:`update_factors`
   (turbulence) and :func:`compute_shelter` (moving grains) update the forcing.
   A free grain that nothing can meet within the step takes its sub-steps
   at once, without event search (:func:`advance_isolated_grains`).
3. Each sub-step: contact impulses between touching moving grains
   (:func:`press_moving_contacts`), then :func:`advance_grain` for every
   moving grain, downstream first: integrate its state (:func:`integrate`),
   locate the first event on the way (impact, contact loss, floor) by false
   position on its signed distance (:func:`locate_event`), resolve it
   (:func:`resolve_impact`, :func:`choose_moving_motion`) and go on with the
   rest of the sub-step.  How moving grains meet each other is the option
   ``moving_contacts``: where they stand (``"wait"``), or on their paths
   through the sub-step (``"paths"``: :func:`path_point`, grains put back to
   an impact and queued, :func:`undo_overlaps` as a safety net).
4. Wrap into the periodic box and keep the cell list current (:func:`move_to`).
5. :func:`settle_slow_grains`; bookkeeping: flux, diagnostics, event log.

Grains at REST or FIXED cost nothing unless flagged; buried grains are never
touched.  Every moving grain is integrated with the midpoint rule (second
order) in its own coordinates: Cartesian for FREE, on the support sphere with
parallel transport of the velocity for ROLL1, and in the angle about the
support axis for ROLL2 (the rotation of eqs 41-43), so constraints hold to
round-off.
"""

import math

import numpy as np
from numba import njit

from .cells import cell_move, cell_query, cell_query_box
from .contacts import (
    add_scaled,
    cross,
    dot,
    groove_frame,
    groove_normal_forces,
    groove_rotate,
    min_image,
    norm,
    quasi_static_motion,
    scale,
    sphere_project,
    sub,
    tangential_part,
    unit,
    wrap_coordinate,
)
from .costs import (PH_EVENT_LOCATION, PH_EVENT_RESOLUTION, PH_EVENT_SEARCH, PH_INTEGRATION, PH_ISOLATED, PH_LISTS,
                    PH_MOVING_CONTACTS, PH_NEIGHBOURS, PH_OVERLAP_UNDO, PH_PATH_SETUP, PH_REST_TESTS, PH_SERIES,
                    PH_SETTLING, PH_SHELTERING, PH_STANDING, PH_SUBSTEP_COUNT, PH_TURBULENCE, PH_TWO_RATES, lap)
from .flow import (FLOW_LOG_LAW, FLOW_UNIFORM, SHELTER_TERMS, highest_centre, profile_velocity, shelter_at,
                   shelter_terms)
from .feedback import FB_BINS, bin_of, relax, stress_profile, velocity_ratio
from .forces import QUADRATIC_IN_FACTOR, fluid_force, uniform_flow_force
from .neighbours import F_CELLS, F_LISTED, build_lists, last_list, neighbours, new_lists, note_move
from .unmanaged import borrowed, hold, njit_counted, njit_uncounted
from .options import (
    P_AMP,
    P_CD,
    P_CENTRE,
    P_CL,
    P_DECAY,
    P_DRAG_LAW,
    P_DRAG_ON,
    P_E_CONST,
    P_E_DRY,
    P_ETA_S,
    P_FB_DZ,
    P_FB_FLOOR,
    P_FB_MIN_SPEED,
    P_FB_TIME,
    P_FC_EPOCH,
    P_FEEDBACK,
    P_FL_DT,
    P_FL_ORIGIN,
    P_FL_T0,
    P_FLOW_KIND,
    P_FLUID_ACC,
    P_GX,
    P_GY,
    P_GZ,
    P_INV_UC,
    P_ISOLATED,
    P_MAX_SUBSTEPS,
    P_MODE,
    P_MU_IMPACT,
    P_NU,
    P_PATHS,
    P_NEIGHBOUR_LISTS,
    P_TWO_RATE,
    P_REACH,
    P_REST_MODEL,
    P_RETEST_ALL,
    P_RHO,
    P_RHO_S,
    P_S0,
    P_SHELTER,
    P_SPIN,
    P_ST_C,
    P_SUBSTEP,
    P_USTAR,
    P_UX,
    P_Z0,
    P_ZD,
)
from .states import FIXED, FREE, MAX_SUPPORTS, REST, ROLL1, ROLL2

# per-grain parameters: columns of ``gconst``.  Besides the constants (radius,
# volume, mass, added mass, rotational inertia) they hold the grain's forcing:
# exposed or not, the turbulent factor 1 + A f of this step, the range of
# factors a resting grain was shown to withstand, the factor's rate of change
# (for the fluid-acceleration force), where its sheltering was last computed,
# and its sheltering terms.
(G_R, G_VOL, G_MASS, G_MADD, G_INERT, G_EXPOSED, G_FACTOR, G_F_LO, G_F_HI, G_DFACTOR, G_SX, G_SY, G_SZ, G_NSHEL,
 G_SHEL) = range(15)
# the last non-contact force computed for the grain (:func:`force_on`): the epoch of
# run_steps it belongs to, what it depends on that changes within a run (position,
# velocity, turbulent factor and its rate, exposure), and the force
G_FC_EPOCH = G_SHEL + 3 * SHELTER_TERMS
G_FC_KEY = G_FC_EPOCH + 1
_FC_KEYS = 9
G_FC_F = G_FC_KEY + _FC_KEYS
# the spin (rad/s) a free grain flies with (track_spin): set when it leaves its supports, read when it gains
# them; a rolling grain's spin follows from its velocity (:func:`rolling_spin`)
G_SPIN = G_FC_F + 3
N_GCONST = G_SPIN + 3

# diagnostic counters: entries of ``counts``
(C_REBOUND_STATIONARY, C_STICK_STATIONARY, C_REBOUND_MOVING, C_STICK_MOVING, C_FLOOR, C_RETESTS,
 C_SUBSTEPS, C_GRAIN_SUBSTEPS, C_BISECTIONS, C_STALLED, C_EVENTS_DROPPED, C_SETTLED, C_SEPARATING,
 C_LOSSES, C_WAITED, C_PRESSED, C_REWOUND, C_CARRIED, C_UNDONE, C_PROMOTED, C_NB_LISTED, C_NB_CELLS,
 C_SEPARATING_IDLE, C_ISOLATED) = range(24)
N_COUNTS = 24
#: transition counts follow the counters: ``counts[N_COUNTS + 5 * from + to]``
N_COUNTS_ALL = N_COUNTS + 25
COUNT_NAMES = ("rebound_stationary", "stick_stationary", "rebound_moving", "stick_moving",
               "reached_floor", "rest_retests", "substeps", "grain_substeps", "event_bisections",
               "stalled_substeps", "events_not_logged", "settled", "separating_impacts", "contact_losses",
               "waited_substeps", "pressed_pairs", "rewound_partners",
               "carried_partners", "undone_substeps", "promoted_slow_grains", "neighbour_queries_listed",
               "neighbour_queries_cells", "separating_idle_partners", "isolated_grain_substeps")

# float diagnostics
F_MAX_OVERLAP, F_LOST_TIME, F_LOST_X, F_LOST_Y, F_LOST_Z = range(5)
# the streamwise momentum budget of the moving grains, (m + m_a) v_x summed (N s): the change of their
# momentum over the steps, and what each phase of a sub-step and each kind of event changed (the phases
# add up to the net change; the drag that fed it is the series' drag column)
(F_MB_NET, F_MB_ISOLATED, F_MB_PRESSED, F_MB_START, F_MB_ADVANCE, F_MB_UNDO, F_MB_SETTLING,
 F_MB_STATIONARY, F_MB_HOLDING, F_MB_PAIRS, F_MB_STALLS) = range(5, 16)
N_FDIAG = 16

# event log columns
E_TIME, E_GRAIN, E_FROM, E_TO, E_X, E_Y, E_Z, E_PARTNER = range(8)
N_ECOLS = 8

# return codes of run_steps
OK = 0
LOST = 1
TOO_MANY_SUBSTEPS = 2

_IMPACT = 1
_FLOOR = 2
_LOSS = 3
_BISECT_ITERS = 48
_MAX_EVENTS = 16
_OVERLAP_EPS = 1e-9    # relative to the grain radius: deeper is an impact
_UNDO_EPS = 10.0 * _OVERLAP_EPS     # deeper, at the end of a sub-step, is put back (:func:`undo_overlaps`)
# neighbour lists: room for this many entries a grain, and their skin in sub-step travels
# (c D_min): per sub-step of the step, and on top
_NB_ENTRIES = 64
_NB_SKIN_STEPS = 1.5
_NB_SKIN_SUBSTEPS = 3.0
_TOUCH_TOL = 1e-6      # relative to the grain radius: closer is a contact
_SETTLE_SPEED = 1e-3   # in sqrt(g D): a slower grain held by its stationary contacts is at rest
# substep_rates="two_rate": a grain whose travel over the whole step stays within this share of
# c D_min takes one sub-step of the step (1: three-bed means of q* 1.13-1.55x the shared rate's at
# tau* = 0.15-0.3 on the reference bed; 0.25, with grains in reach of a fast one kept off the slow
# rate (mark_slow_movers): six-bed means 1.05-1.26x at tau* = 0.1-0.3; 0.1: 0.98-1.07x at tau* =
# 0.06-0.3, within 1.3 standard errors, at 1.2-1.6x less wall time than one rate; docs/validation.md 1e)
_SLOW_TRAVEL = 0.1
_VISIBLE_SPEED = 0.1   # in u*: grains faster downstream count for the "visible" grain velocity
# a free grain is isolated when every gap to a grain (and the floor) exceeds this many times what both
# can travel in the step (travel_bound: an estimate from the velocity and force at the step's start)
_ISOLATION_SAFETY = 2.0
_SHELTER_MOVE = 0.05   # in D: a moving grain recomputes its sheltering once it moved this far
_PRESS_ITERS = 10      # Gauss-Seidel sweeps of the contact impulses between moving grains
HELD = -2              # choose_moving_motion: held still for the rest of the sub-step, state kept
_MEET_ALLOWED = 0.1    # meet_at_start: least share of the normal the grains' allowed motions keep
_N_SERIES = 6          # per-step series columns before the size fractions

# the path of each moving grain through the current sub-step (``traj``, ``traj_i``):
# the state its present smooth stretch starts from, the time then left in the
# sub-step, the time left where the grain now stands (0 once it is done), and
# the rates at the start of the stretch (:func:`initial_rate`; NaN until known)
T_LEFT, T_X, T_V, T_REM, T_STATIC, T_D0 = 0, 1, 4, 7, 8, 9
N_TRAJ = 12
TI_STATE, TI_CA, TI_CB, TI_STAMP, TI_TOUCHED, TI_PREV = range(6)
N_TRAJ_I = 6


# the holding range of a resting grain (:func:`holding_range`): triples of supports whose normals' determinant
# is at least _HOLD_DET count, and its ends stay a relative _HOLD_MARGIN inside
_HOLD_DET = 1e-6
_HOLD_MARGIN = 1e-9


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


# ------------------------------------------------------------------ paths through the sub-step
@njit_uncounted
def on_path(j, state, traj_i, stamp):
    """Whether grain ``j`` moves along a path recorded for this sub-step (never: ``stamp`` < 0)."""
    s = state[j]
    return has_path(j, traj_i, stamp) and (s == FREE or s == ROLL1 or s == ROLL2)


@njit_uncounted
def has_path(j, traj_i, stamp):
    """Whether grain ``j`` moved in this sub-step (it may have stopped since)."""
    return stamp >= 0 and traj_i[j, TI_STAMP] == stamp


@njit_uncounted
def path_stretch(j, t_rem, traj, traj_i):
    """Row of ``traj`` holding the stretch of grain ``j``'s path that runs when ``t_rem`` of the sub-step is left."""
    row = j
    while traj[row, T_LEFT] < t_rem and traj_i[row, TI_PREV] >= 0:
        row = traj_i[row, TI_PREV]
    return row


@njit_uncounted
def _on_path_at(j, t_rem, pos, traj, traj_i, gconst, par, length, width, with_velocity=True):
    """Position, velocity and time left of grain ``j`` on its recorded path when ``t_rem`` is left.

    ``with_velocity=False``: the velocity is not worked out (NaN where it would cost a force).
    """
    row = path_stretch(j, t_rem, traj, traj_i)
    t0 = traj[row, T_LEFT]
    x0 = (traj[row, T_X], traj[row, T_X + 1], traj[row, T_X + 2])
    v0 = (traj[row, T_V], traj[row, T_V + 1], traj[row, T_V + 2])
    if traj[row, T_STATIC] > 0.0:
        return x0, (0.0, 0.0, 0.0), min(t0, t_rem)
    if t0 <= t_rem:
        return x0, v0, t0
    st, ca, cb = traj_i[row, TI_STATE], traj_i[row, TI_CA], traj_i[row, TI_CB]
    if math.isnan(traj[row, T_D0]):
        traj[row, T_D0], traj[row, T_D0 + 1], traj[row, T_D0 + 2] = initial_rate(j, st, x0, v0, ca, cb, pos, gconst,
                                                                                par, length, width)
    d0 = (traj[row, T_D0], traj[row, T_D0 + 1], traj[row, T_D0 + 2])
    if not with_velocity:
        return position_from(j, st, x0, v0, d0, ca, cb, t0 - t_rem, pos, gconst, par, length, width), \
            (math.nan, math.nan, math.nan), t_rem
    x, v = integrate_from(j, st, x0, v0, d0, ca, cb, t0 - t_rem, pos, gconst, par, length, width)
    return x, v, t_rem


@njit_uncounted
def path_point(j, t_rem, pos, vel, traj, traj_i, stamp, gconst, par, length, width):
    """Position and velocity of grain ``j`` when ``t_rem`` of the sub-step is left, and the time left there.

    Grains advance one after another, so a moving grain may stand at the end
    of the sub-step, or at its start, while another asks where it is.  Its
    path is a chain of stretches, each from an event (state, contacts,
    velocity) to the next: the answer integrates the stretch that runs at the
    time asked, or is the place where it stands still.  Grains that did not
    move in this sub-step are where they stand.
    """
    if not has_path(j, traj_i, stamp) or t_rem == traj[j, T_REM]:
        return (pos[j, 0], pos[j, 1], pos[j, 2]), (vel[j, 0], vel[j, 1], vel[j, 2]), t_rem
    return _on_path_at(j, t_rem, pos, traj, traj_i, gconst, par, length, width)


@njit_uncounted
def path_centre(j, p, t_rem, pos, traj, traj_i, stamp, gconst, par, length, width):
    """Centre of grain ``j`` when ``t_rem`` of the sub-step is left (:func:`path_point`), nearest image to ``p``."""
    if not has_path(j, traj_i, stamp) or t_rem == traj[j, T_REM]:
        x = (pos[j, 0], pos[j, 1], pos[j, 2])
    else:
        x, _, _ = _on_path_at(j, t_rem, pos, traj, traj_i, gconst, par, length, width, False)
    return (p[0] + min_image(x[0] - p[0], length), p[1] + min_image(x[1] - p[1], width), x[2])


@njit_uncounted
def start_path(j, t_left, static, pos, vel, state, contacts, traj, traj_i, stamp):
    """Start a new stretch of grain ``j``'s path at its present state, ``t_left`` before the sub-step ends.

    ``static``: it stands still from then on.  Rows ``n`` on of ``traj`` and
    ``traj_i`` (``n`` grains) keep the earlier stretches of this sub-step
    (``traj_i[-1, 0]`` of them); when they are full, the earlier stretch is
    forgotten.
    """
    n = pos.shape[0]
    if traj_i[j, TI_STAMP] == stamp:
        used = traj_i[traj_i.shape[0] - 1, 0]
        if n + used < traj.shape[0] - 1:
            row = n + used
            for c in range(N_TRAJ):
                traj[row, c] = traj[j, c]
            for c in range(N_TRAJ_I):
                traj_i[row, c] = traj_i[j, c]
            traj_i[j, TI_PREV] = row
            traj_i[traj_i.shape[0] - 1, 0] = used + 1
    else:
        traj_i[j, TI_PREV] = -1
        traj_i[j, TI_TOUCHED] = -1
    traj[j, T_LEFT] = t_left
    traj[j, T_REM] = 0.0 if static else t_left
    traj[j, T_STATIC] = 1.0 if static else 0.0
    traj[j, T_D0] = math.nan        # its rates, once asked for (:func:`_on_path_at`)
    for a in range(3):
        traj[j, T_X + a] = pos[j, a]
        traj[j, T_V + a] = vel[j, a]
    traj_i[j, TI_STATE] = state[j]
    traj_i[j, TI_CA] = contacts[j, 0]
    traj_i[j, TI_CB] = contacts[j, 1]
    traj_i[j, TI_STAMP] = stamp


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
    tol = _UNDO_EPS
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
    reach = r * (1.0 + _TOUCH_TOL) + margin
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
    return code != _IMPACT and code != _FLOOR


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
    reach = r * (1.0 + _TOUCH_TOL) + margin
    ncand = neighbours(i, x, reach, cand, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf)
    for q in range(ncand):
        j = cand[q]
        if j == i or not on_path(j, state, traj_i, stamp) or traj[j, T_REM] >= t_hold or traj[j, T_STATIC] > 0.0:
            continue
        c = image_near(j, x, pos, length, width)
        if (norm(sub(x, c)) - r - gconst[j, G_R]) / r >= -_OVERLAP_EPS:
            continue
        xj, vj, t_j = path_point(j, t_hold, pos, vel, traj, traj_i, stamp, gconst, par, length, width)
        traj_i[j, TI_TOUCHED] = stamp
        if put_back(j, xj, t_j, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf, traj, queue, qinfo,
                    counts):
            start_path(j, t_j, False, pos, vel, state, contacts, traj, traj_i, stamp)
            for a in range(3):
                traj[j, T_V + a] = vj[a]
                vel[j, a] = vj[a]


# ------------------------------------------------------------------ events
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
        if -_UNDO_EPS < gap < -_OVERLAP_EPS:
            shift[j] = gap + _OVERLAP_EPS
            deepest = min(deepest, gap)
    return -deepest


@njit_uncounted
def _deeper(j, gap, worst, code, partner):
    """Keep the smallest relative gap; one below the overlap tolerance makes ``j`` the impact partner."""
    if gap < worst:
        worst = gap
        if gap < -_OVERLAP_EPS:
            code = _IMPACT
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
    if code == 0 and x[2] - r < -_OVERLAP_EPS * r:
        return _FLOOR, -1, worst, target_gap
    return code, partner, worst, target_gap


@njit_uncounted
def find_contact_loss(i, st, x, v, ca, cb, pos, gconst, par, length, width):
    """The part of :func:`find_event` that needs the velocity: ``(_LOSS, which)`` of a support whose normal
    force turned negative, ``(0, -1)`` if none did (and for a free grain)."""
    r = gconst[i, G_R]
    if st == ROLL1:
        c = image_near(ca, x, pos, length, width)
        if roll1_normal_force(i, x, v, c, r + gconst[ca, G_R], gconst, par) < 0.0:
            return _LOSS, 0
    elif st == ROLL2:
        c1 = image_near(ca, x, pos, length, width)
        c2 = image_near(cb, x, pos, length, width)
        n1, n2 = roll2_normal_forces(i, x, v, c1, c2, r + gconst[ca, G_R], r + gconst[cb, G_R], gconst, par)
        if n1 < 0.0 and n2 < 0.0:
            return _LOSS, 2
        if n1 < 0.0:
            return _LOSS, 0
        if n2 < 0.0:
            return _LOSS, 1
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
    if code == _IMPACT:
        if stamp >= 0:
            c = path_centre(partner, x, t_rem, pos, traj, traj_i, stamp, gconst, par, length, width)
        else:
            c = image_near(partner, x, pos, length, width)
        return (norm(sub(x, c)) - r - gconst[partner, G_R]) / r - _shift_of(partner, shift) + _OVERLAP_EPS
    if code == _FLOOR:
        return (x[2] - r) / r + _OVERLAP_EPS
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
    if code == _IMPACT:
        f_hi = gap1 + _OVERLAP_EPS
    else:
        f_hi = event_value(i, st, x1, v1, ca, cb, code, partner, pos, gconst, par, length, width, traj, traj_i, stamp,
                           0.0, shift)
    g_mag = math.sqrt(par[P_GX] ** 2 + par[P_GY] ** 2 + par[P_GZ] ** 2)
    weight = (par[P_RHO_S] - par[P_RHO]) * gconst[i, G_VOL] * g_mag + 1e-300
    side = 0
    width_min = 0.5**_BISECT_ITERS
    for _it in range(4 * _BISECT_ITERS):
        if hi - lo <= width_min:
            break
        tol = 2.0 * _OVERLAP_EPS if code != _LOSS else 1e-9 * weight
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
                                                      partner if code == _IMPACT else -1, cand, ncand, pos, gconst,
                                                      par, length, width, traj, traj_i, stamp, shift)
        if c_m == 0:
            lo = s
            xl, vl = xm, vm
            gap_lo = g_m
            if code == _IMPACT:
                f_lo = g_target + _OVERLAP_EPS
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
            if code == _IMPACT:
                f_hi = g_m + _OVERLAP_EPS
            else:
                f_hi = event_value(i, st, xm, vm, ca, cb, code, partner, pos, gconst, par, length, width,
                                   traj, traj_i, stamp, t_m, shift)
    if st == FREE and lo > 0.0:
        xl, vl = integrate_free(i, x0, v0, d0, lo * t_left, gconst, par)
    return lo, hi, xl, vl, gap_lo, code, partner


# ------------------------------------------------------------------ bookkeeping
@njit_uncounted
def log_event(events, nev, counts, t, i, st_from, st_to, x, partner):
    """Count a state transition and log it while the event log has room."""
    counts[N_COUNTS + 5 * st_from + st_to] += 1
    k = nev[0]
    if k >= events.shape[0]:
        counts[C_EVENTS_DROPPED] += 1
        return
    events[k, E_TIME] = t
    events[k, E_GRAIN] = i
    events[k, E_FROM] = st_from
    events[k, E_TO] = st_to
    events[k, E_X] = x[0]
    events[k, E_Y] = x[1]
    events[k, E_Z] = x[2]
    events[k, E_PARTNER] = partner
    nev[0] = k + 1


@njit_uncounted
def move_to(i, x, pos, length, width, levels, z0, head, nxt, gclass, nbl, nbf, cell=-1):
    """Set grain ``i``'s centre to ``x`` wrapped into the box; keep its cell current (and the lists' drift).

    Returns its cell (``cell``: the one it is in, if known; see ``cells.cell_move``).
    """
    note_move(i, x, pos, length, width, nbl, nbf)
    return cell_move(levels, z0, head, nxt, gclass, pos, i, wrap_coordinate(x[0], length),
                     wrap_coordinate(x[1], width), x[2], cell)


@njit_uncounted
def set_moving(i, on, moving, slot, nmov):
    if on and slot[i] < 0:
        moving[nmov[0]] = i
        slot[i] = nmov[0]
        nmov[0] += 1
    elif not on and slot[i] >= 0:
        last = moving[nmov[0] - 1]
        moving[slot[i]] = last
        slot[last] = slot[i]
        slot[i] = -1
        nmov[0] -= 1


@njit_uncounted
def mark_dirty(j, dirty, dirty_list, ndirty):
    """Queue REST grain ``j`` for a REST test at the next step."""
    if not dirty[j]:
        dirty[j] = True
        dirty_list[ndirty[0]] = j
        ndirty[0] += 1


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
        if norm(sub(x, c)) - big_r <= _TOUCH_TOL * r and k < ids.shape[0]:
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


# ------------------------------------------------------------------ spin (track_spin)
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


# ------------------------------------------------------------------ state choice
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


# ------------------------------------------------------------------ one grain, one sub-step
@njit_uncounted
def stands(j, state, traj, traj_i, stamp):
    """Whether grain ``j`` stands for the rest of the sub-step: stationary, or a moving grain holding still.

    A moving grain holds still once it stops for the rest of the sub-step
    (:func:`stand_still`); ``stamp`` < 0 asks for stationary grains only.
    """
    return is_stationary(state[j]) or (has_path(j, traj_i, stamp) and traj[j, T_STATIC] > 0.0)


@njit_uncounted
def rolls_on_moving(i, state, contacts, traj, traj_i, stamp):
    """Whether grain ``i`` rolls on a contact that moves (:func:`drop_moving_contacts`; :func:`stands`)."""
    st = state[i]
    if st != ROLL1 and st != ROLL2:
        return False
    ca = contacts[i, 0]
    cb = contacts[i, 1]
    return ((ca >= 0 and not stands(ca, state, traj, traj_i, stamp))
            or (cb >= 0 and not stands(cb, state, traj, traj_i, stamp)))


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


@njit_uncounted
def advance_grain(i, h, t, t_left0, pos, vel, state, contacts, supports, gconst, par, length, width, levels, z0,
                  head, nxt, gclass, nbl, nbf, cand, moving, slot, nmov, counts, fdiag, events, nev, ids, centres,
                  rsum, margin, traj, traj_i, stamp, queue, qinfo, clock, dirty, dirty_list, ndirty, shift):
    """Move grain ``i`` from where it stands, ``t_left0`` before the end of the sub-step ``[t, t + h]``, to its end.

    Events on the way are resolved in time order: other moving grains are met
    on their own paths through the sub-step (:func:`path_point`), ``margin``
    (m) being the farthest one can be from where it now stands.  The grain's
    own path is recorded in ``traj`` as it goes.  ``clock``: :mod:`.costs`.  A grain jammed at rest is
    queued for the REST test of the next step (``dirty``).  ``shift``: a work
    array of a float per grain (:func:`note_start_overlaps`).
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
        reach = r + 2.0 * norm(sub(x1, x0)) + _TOUCH_TOL * r + margin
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
        s_min = 0.5**_BISECT_ITERS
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
        if code == _FLOOR:
            state[i] = FIXED
            contacts[i, 0] = -1
            contacts[i, 1] = -1
            for a in range(3):
                vel[i, a] = 0.0
            set_moving(i, False, moving, slot, nmov)
            counts[C_FLOOR] += 1
            log_event(events, nev, counts, t_event, i, st, FIXED, x, -1)
            break
        partner_moving = code == _IMPACT and (state[partner] == FREE or state[partner] == ROLL1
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
        if code == _IMPACT and stalls > 0 and not partner_moving:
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
        elif code == _LOSS:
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
                                stamp, queue, qinfo, fdiag, shift[:0]):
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
                   head, nxt, gclass, nbl, nbf, margin, traj, traj_i, stamp, queue, qinfo, fdiag, no_shift):
    """Resolve the impact of moving grain ``i`` on grain ``m``, ``t_left`` before the sub-step ends (PHYSICS.md §4).

    A moving ``m`` is met where its path puts it at that time; if it has
    already gone past, it is put back there with its new velocity and queued
    (``queue``, ``qinfo``: length, capacity, whether a grain sitting out the
    sub-step joins it when met) to go on from there; if it has yet
    to get there, it is taken there when nothing is in the way (``cand`` is
    overwritten).  Returns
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
                counts[C_SEPARATING_IDLE] += 1      # m sits the sub-step out (substep_rates="two_rate")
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
        if qinfo[2] > 0 and stamp >= 0 and not has_path(m, traj_i, stamp) and qinfo[0] < qinfo[1]:
            # m sits out this sub-step (substep_rates="two_rate"): met where it stands, it
            # joins the sub-step from the impact on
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
def retest_resting(t, pos, vel, state, contacts, supports, gconst, par, length, width, levels, z0, head, nxt,
                   buf, moving, slot, nmov, dirty, dirty_list, ndirty, counts, events, nev, r_max):
    """REST test of every flagged grain; the ones that fail start moving from rest.

    Every test sees the bed as the step found it, so which grains fail does
    not depend on the order of the tests.  The failing grains then start
    moving in the order of their ids, each on the supports that still stand,
    and flag the grains resting on them for the test of the next step.  (Until
    2026-12-18 a failing grain's dependant was tested in the same step if it
    came later in the queue, else at the next step.)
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
        gconst[i, G_EXPOSED] = 1.0     # a moving grain is in the flow
        set_moving(i, True, moving, slot, nmov)
        log_event(events, nev, counts, t, i, REST, st, x, -1)
    for q in range(n_failed):
        if order[q] >= 0:
            flag_dependents(order[q], pos, gconst, state, supports, dirty, dirty_list, ndirty, levels, z0, head,
                            nxt, buf, length, width, r_max)


# ------------------------------------------------------------------ forcing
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
def update_factors(t, pos, state, gconst, par, fluct, dirty, dirty_list, ndirty, fed_back, phi, deficit):
    """Set ``1 + A f(t - x / Uc)`` on every exposed grain; queue resting grains it may move.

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
    for i in range(pos.shape[0]):
        if state[i] == FIXED or gconst[i, G_EXPOSED] == 0.0:
            continue
        f, df = f_t, df_t
        if inv_uc != 0.0 and amp != 0.0:
            tau = t - pos[i, 0] * inv_uc
            f = turbulence_at(tau, fluct, par)
            df = (turbulence_at(tau + dt, fluct, par) - f) / dt
        gconst[i, G_FACTOR] = 1.0 + amp * f
        if fed_back:
            gconst[i, G_FACTOR] *= velocity_ratio(pos[i, 2] - par[P_ZD], phi, deficit, par[P_FB_DZ], par[P_Z0])
        if accelerating:
            gconst[i, G_DFACTOR] = amp * df
        if state[i] != REST:
            continue
        if accelerating:
            forget_tested_range(i, gconst)   # two changing parameters: no range to trust
        if not (gconst[i, G_F_LO] <= gconst[i, G_FACTOR] <= gconst[i, G_F_HI]):
            mark_dirty(i, dirty, dirty_list, ndirty)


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
            n = cell_query_box(levels, z0, head, nxt, place[j, 0] + ext, place[j, 1], ext, rj, -1e300, 1e300, buf)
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
    ``datum_moved``) forget their tested range and are queued for a REST test.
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
        changed = datum_moved
        e = 1.0 if exposed[i] else 0.0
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


@njit_uncounted
def _held(i, pos, gconst, state, par, slow, length, width, levels, z0, head, nxt, cand, ids, centres, rsum, forces):
    """Number of carriers of slow grain ``i`` if they hold it at rest, else 0."""
    r = gconst[i, G_R]
    x = (pos[i, 0], pos[i, 1], pos[i, 2])
    reach = r * (1.0 + 2.0 * _TOUCH_TOL)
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


@njit_uncounted
def press_moving_contacts(h, pos, vel, state, contacts, gconst, par, length, width, levels, z0, head, nxt, nbl, nbf,
                          cand, moving, nmov, slow_mover, tier, iso, pi, pj, pn, pk, plam, counts):
    """Contact impulses between touching moving grains for one sub-step (projected Gauss-Seidel).

    Pairs of moving grains that touch and do not approach faster than their
    accelerations would close in ``h`` (resting contacts, not impacts) get
    non-negative impulses along their normals such that, at the middle of the
    sub-step, no pair approaches: ``u_n + a_n h / 2 >= 0``.  Each impulse acts on
    the motions the grain's constraints allow.  Impacts are left to the events.
    Grains that sit out the sub-step (:func:`idle_in`) are met by the events;
    isolated grains (``iso``, :func:`advance_isolated_grains`) touch none.
    """
    m_pairs = 0
    r_tol = _TOUCH_TOL
    for q in range(nmov[0]):
        i = moving[q]
        if iso[i] or idle_in(i, tier, slow_mover):
            continue
        x, ri, nc = near_grains(i, r_tol, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf, cand)
        for c in range(nc):
            j = cand[c]
            if (j <= i or is_stationary(state[j]) or m_pairs >= pi.shape[0] or iso[j]
                    or idle_in(j, tier, slow_mover)):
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
def idle_in(g, tier, slow_mover):
    """Whether moving grain ``g`` sits out this sub-step: ``tier`` -1 (one rate: none), 0 (the slow), 1 (the others)."""
    return tier >= 0 and slow_mover[g] != (tier == 1)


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
    """``slow[i]`` for each moving grain that travels at most ``_SLOW_TRAVEL c D_min`` in ``h``.

    A grain that a fast grain (one that is not slow) can reach within the
    step, ``n_sub c D_min``, is not slow: where moving grains crowd, a grain
    standing out the fast sub-steps would change their meetings.
    """
    limit = _SLOW_TRAVEL * par[P_SUBSTEP] * d_min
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
def is_isolated(i, own, others, pos, state, gconst, length, width, levels, z0, head, nxt, nbl, nbf, cand):
    """Whether free grain ``i`` is farther than ``own`` from the floor and every stationary grain, and farther
    than ``own + others`` from every moving one (surface gaps).

    ``own`` and ``others`` bound, with room to spare, how far grain ``i`` and any
    other moving grain travel within the step: then it meets none of them, and
    none meets it.
    """
    r = gconst[i, G_R]
    tol = _TOUCH_TOL * r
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
def advance_isolated_grains(dt, n_sub, slow_limit, d_min, moving, nmov, pos, vel, state, gconst, par, length, width,
                            levels, z0, head, nxt, gclass, nbl, nbf, cand, iso, iso_list, path, counts):
    """Advance every isolated free grain (:func:`is_isolated`) through the ``n_sub`` sub-steps of the step.

    This runs at the step's start, before the lists are made and the others move.

    A grain whose travel bound is within ``slow_limit`` may take the slow
    rate (:func:`mark_slow_movers`) and is left to the sub-steps.  Flags the
    grains advanced in ``iso`` (listed in ``iso_list``) for the sub-steps to
    pass over; returns how many.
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
        if advance_isolated(g, n_sub, dt / n_sub, own, pos, vel, gconst, par, length, width, levels, z0, head, nxt,
                            gclass, nbl, nbf, path):
            iso[g] = True
            iso_list[n_iso] = g
            n_iso += 1
            counts[C_GRAIN_SUBSTEPS] += n_sub
            counts[C_ISOLATED] += n_sub
    return n_iso


@njit(cache=True)
def end_run(owned, par, nbf, counts, clock):
    """What :func:`run_steps` does on every way out: keep its work arrays to the end, switch the force cache off,
    count the neighbour queries, end the phase running (:mod:`.costs`)."""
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
def run_steps(n_steps, dt, step0, pos, vel, state, contacts, supports, gconst, par, fluct, length, width, levels,
              z0, head, nxt, gclass, moving, slot, nmov, dirty, dirty_list, ndirty, counts, fdiag, events, nev,
              series, fraction, drag, d_min, r_max, clock):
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

    ``clock`` times the phases of the steps when profiling is on (:mod:`.costs`).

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
    max_pairs = 8 * n
    # the paths of this sub-step: a row per grain (its present stretch), then the
    # earlier stretches, then the count of those
    paths = par[P_PATHS] > 0.0
    n_earlier = 4 * n if paths else 0
    # work arrays, held to the end (``hold``) and used through borrowed views
    own_i = (np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64),
             np.empty(max_pairs, dtype=np.int64), np.empty(max_pairs, dtype=np.int64),
             np.empty(MAX_SUPPORTS, dtype=np.int64), np.empty(4 * n, dtype=np.int64), np.zeros(3, dtype=np.int64),
             np.empty(2 * n, dtype=np.int64), np.full(n, -1, dtype=np.int64), np.empty(n, dtype=np.int64))
    own_f = (np.empty(max_pairs), np.empty(MAX_SUPPORTS), np.zeros(n))
    own_2 = (np.empty((max_pairs, 3)), np.empty((max_pairs, 4)), np.empty((MAX_SUPPORTS, 3)),
             np.empty((n + n_earlier + 1, N_TRAJ)), np.empty((n, 6)), np.empty((n, 3)),
             np.empty((int(par[P_MAX_SUBSTEPS]), 3)))
    own_2i = (np.empty((n + n_earlier + 1, N_TRAJ_I), dtype=np.int64), np.empty((n, 3), dtype=np.int64))
    # a row per grain, cleared; the rows of earlier stretches are written before they are read
    # (start_path), so they are not (clearing them all cost 2 % of a run at tau* = 0.1)
    own_2[3][:n] = 0.0
    own_2i[0][:n] = -1
    own_2i[0][-1] = -1
    own_b = (np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_),
             np.zeros(n, dtype=np.bool_))
    # the fluid's loss to the moving grains (:mod:`.feedback`): this step's drag by bin, the stress profile
    own_fb = (np.zeros(FB_BINS), np.ones(FB_BINS), np.zeros(FB_BINS + 1))
    step_drag, phi, deficit = borrowed(own_fb[0]), borrowed(own_fb[1]), borrowed(own_fb[2])
    fed_back = par[P_FEEDBACK] > 0.0 and par[P_FLOW_KIND] == FLOW_LOG_LAW
    tau_bed = par[P_RHO] * par[P_USTAR] ** 2
    fb_weight = min(1.0, dt / par[P_FB_TIME]) if par[P_FB_TIME] > 0.0 else 1.0
    weight_x = (par[P_RHO_S] - par[P_RHO]) * par[P_GX]
    buf, cand, work = borrowed(own_i[0]), borrowed(own_i[1]), borrowed(own_i[2])
    pair_i, pair_j, ids, queue, qinfo, check = borrowed(own_i[3]), borrowed(own_i[4]), borrowed(own_i[5]), \
        borrowed(own_i[6]), borrowed(own_i[7]), borrowed(own_i[8])
    step_of, iso_list = borrowed(own_i[9]), borrowed(own_i[10])
    pair_lam, rsum, shift = borrowed(own_f[0]), borrowed(own_f[1]), borrowed(own_f[2])
    pair_n, pair_k, centres, traj, start, step_x = borrowed(own_2[0]), borrowed(own_2[1]), borrowed(own_2[2]), \
        borrowed(own_2[3]), borrowed(own_2[4]), borrowed(own_2[5])
    iso_path = borrowed(own_2[6])
    traj_i, start_i = borrowed(own_2i[0]), borrowed(own_2i[1])
    slow, listed, slow_mover, iso = borrowed(own_b[0]), borrowed(own_b[1]), borrowed(own_b[2]), borrowed(own_b[3])
    # the moving grains' neighbour lists, made anew each step (:mod:`.neighbours`)
    own_nb = new_lists(n, _NB_ENTRIES * n, par[P_NEIGHBOUR_LISTS] > 0.0)
    nbl, nbf = borrowed(own_nb[0]), borrowed(own_nb[1])
    n_work = 0
    stamp = 0 if paths else -1
    margin = 2.0 * par[P_SUBSTEP] * d_min if paths else 0.0
    two_rate = paths and par[P_TWO_RATE] > 0.0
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
            update_factors(t, pos, state, gconst, par, fluct, dirty, dirty_list, ndirty, fed_back, phi, deficit)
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
                       nxt, buf, moving, slot, nmov, dirty, dirty_list, ndirty, counts, events, nev, r_max)
        lap(clock, PH_SUBSTEP_COUNT)
        for q in range(nmov[0]):
            i = moving[q]
            step_of[i] = step0 + step
            for a in range(3):
                step_x[i, a] = pos[i, a]
        n_sub = substep_count(dt, moving, nmov, pos, vel, gconst, par, d_min)
        if n_sub > par[P_MAX_SUBSTEPS]:
            end_run((own_i, own_f, own_2, own_2i, own_b, own_nb, own_fb), par, nbf, counts, clock)
            return TOO_MANY_SUBSTEPS, step, n_sub
        h = dt / n_sub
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
            slow_limit = _SLOW_TRAVEL * par[P_SUBSTEP] * d_min if two_rate and n_sub > 1 else -1.0
            n_iso = advance_isolated_grains(dt, n_sub, slow_limit, d_min, moving, nmov, pos, vel, state, gconst, par,
                                            length, width, levels, z0, head, nxt, gclass, nbl, nbf, cand, iso,
                                            iso_list, iso_path, counts)
        fdiag[F_MB_ISOLATED] += _px(moving, nmov, vel, gconst, iso, False) - p_iso
        track = n_iso < nmov[0]     # some grain takes the sub-steps: keep their phases' budget (else none)
        lap(clock, PH_LISTS)
        build_lists(step0 + step, moving, nmov[0], iso, pos, gconst, skin, length, width, levels, z0, head, nxt, buf,
                    nbl, nbf)
        # two rates: grains that one sub-step of the whole step keeps within c D_min / 10,
        # and that no fast grain can reach, take that one, after the others' sub-steps
        lap(clock, PH_TWO_RATES)
        n_slow = 0
        if two_rate and n_sub > 1:
            n_slow = mark_slow_movers(dt, n_sub, moving, nmov, pos, vel, state, gconst, par, d_min, slow_mover,
                                      levels, z0, head, nxt, nbl, nbf, cand, buf, length, width)
        for sub_i in range(n_sub + (1 if n_slow > 0 else 0)):
            slow_round = sub_i == n_sub
            tier = -1 if n_slow == 0 else (1 if slow_round else 0)
            h_s = dt if slow_round else h
            t_sub = t if slow_round else t + sub_i * h
            if tier >= 0 and sub_i > 0:
                # a slow grain that joined the last sub-step when it was met stays with the others
                for q in range(nmov[0]):
                    g = moving[q]
                    if slow_mover[g] and has_path(g, traj_i, stamp):
                        slow_mover[g] = False
            counts[C_SUBSTEPS] += 1
            lap(clock, PH_MOVING_CONTACTS)
            p_a = _px(moving, nmov, vel, gconst, iso, True) if track else 0.0
            press_moving_contacts(h_s, pos, vel, state, contacts, gconst, par, length, width, levels, z0, head, nxt,
                                  nbl, nbf, cand, moving, nmov, slow_mover, tier, iso, pair_i, pair_j, pair_n,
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
            qinfo[2] = 1 if tier == 0 else 0
            # grains ahead first: a grain that follows another mostly meets it
            # after it has gone its way
            for q in range(nm):
                g = moving[q]
                if iso[g]:
                    continue        # it went its whole step (advance_isolated_grains)
                idle = idle_in(g, tier, slow_mover)     # it stands, and is met, where it is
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
                                     queue, qinfo, clock, dirty, dirty_list, ndirty, shift)
                if code != OK:
                    end_run((own_i, own_f, own_2, own_2i, own_b, own_nb, own_fb), par, nbf, counts, clock)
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
        for c in range(_N_SERIES, series.shape[1]):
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
            series[step, _N_SERIES + fraction[i]] += qi
        series[step, 0] = q_sum
        series[step, 1] = nmov[0]
        series[step, 2] = v_sum
        series[step, 3] = n_fast
        series[step, 4] = v_fast
        series[step, 5] = drag_sum
        fdiag[F_MB_NET] += _px(moving, nmov, vel, gconst, iso, False) - p_step
        if fed_back:
            relax(drag, step_drag, fb_weight)
    end_run((own_i, own_f, own_2, own_2i, own_b, own_nb, own_fb), par, nbf, counts, clock)
    return OK, n_steps, -1
