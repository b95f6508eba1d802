"""The kernel's array layout: columns of ``gconst``, counters, diagnostics, the event log and the paths.

Shared by every kernel module (numba reads them as compile-time constants), with the
event codes and tolerances more than one of them uses.
"""

from .flow import SHELTER_TERMS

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
FC_KEYS = 9
G_FC_F = G_FC_KEY + FC_KEYS
# the spin (rad/s) a free grain flies with (track_spin): set when it leaves its supports, read when it gains
# them; a rolling grain's spin follows from its velocity (:func:`rolling_spin`)
G_SPIN = G_FC_F + 3
# what the flow's loss to the moving grains does at the grain's height (fluid_feedback): the height above
# the datum, bin height and z0 the terms were worked out for, then :func:`.feedback.ratio_terms` (a resting
# grain keeps them from step to step)
G_VR_KEY = G_SPIN + 3
G_VR_TERMS = G_VR_KEY + 3
N_GCONST = G_VR_TERMS + 3

# diagnostic counters: entries of ``counts``
(C_REBOUND_STATIONARY, C_STICK_STATIONARY, C_REBOUND_MOVING, C_STICK_MOVING, C_FLOOR, C_RETESTS,
 C_SUBSTEPS, C_GRAIN_SUBSTEPS, C_BISECTIONS, C_STALLED, C_EVENTS_DROPPED, C_SETTLED, C_SEPARATING,
 C_LOSSES, C_WAITED, C_PRESSED, C_REWOUND, C_CARRIED, C_UNDONE, C_PROMOTED, C_NB_LISTED, C_NB_CELLS,
 C_SEPARATING_IDLE, C_ISOLATED, C_SEPARATED) = range(25)
N_COUNTS = 25
#: transition counts follow the counters: ``counts[N_COUNTS + 5 * from + to]``
N_COUNTS_ALL = N_COUNTS + 25
COUNT_NAMES = ("rebound_stationary", "stick_stationary", "rebound_moving", "stick_moving",
               "reached_floor", "rest_retests", "substeps", "grain_substeps", "event_bisections",
               "stalled_substeps", "events_not_logged", "settled", "separating_impacts", "contact_losses",
               "waited_substeps", "pressed_pairs", "rewound_partners",
               "carried_partners", "undone_substeps", "promoted_slow_grains", "neighbour_queries_listed",
               "neighbour_queries_cells", "separating_idle_partners", "isolated_grain_substeps",
               "separated_pairs")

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

# the events of a grain's step (:mod:`.events`) and how finely they are located
EV_IMPACT = 1
EV_FLOOR = 2
EV_LOSS = 3
BISECT_ITERS = 48
OVERLAP_EPS = 1e-9    # relative to the grain radius: deeper is an impact
UNDO_EPS = 10.0 * OVERLAP_EPS   # deeper, at the end of a sub-step, is put back (:func:`.moving_contacts.undo_overlaps`)
TOUCH_TOL = 1e-6      # relative to the grain radius: closer is a contact
# choose_moving_motion: held still for the rest of the sub-step, state kept
HELD = -2

# substep_rates="two_rate": a grain whose travel over the whole step stays within this share of
# c D_min takes one sub-step of the step (1: three-bed means of q* 1.13-1.55x the shared rate's at
# tau* = 0.15-0.3 on the reference bed; 0.25, with grains in reach of a fast one kept off the slow
# rate (mark_slow_movers): six-bed means 1.05-1.26x at tau* = 0.1-0.3; 0.1: 0.98-1.07x at tau* =
# 0.06-0.3, within 1.3 standard errors, at 1.2-1.6x less wall time than one rate; docs/validation.md 1e)
SLOW_TRAVEL = 0.1

# per-step series columns before the size fractions
N_SERIES = 6

# the path of each moving grain through the current sub-step (``traj``, ``traj_i``):
# the state its present smooth stretch starts from, the time then left in the
# sub-step, the time left where the grain now stands (0 once it is done), and
# the rates at the start of the stretch (:func:`initial_rate`; NaN until known)
T_LEFT, T_X, T_V, T_REM, T_STATIC, T_D0 = 0, 1, 4, 7, 8, 9
N_TRAJ = 12
TI_STATE, TI_CA, TI_CB, TI_STAMP, TI_TOUCHED, TI_PREV = range(6)
N_TRAJ_I = 6
