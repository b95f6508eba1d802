"""The paths of moving grains through a sub-step (numba): where another moving grain is met.

Each moving grain's path is recorded in ``traj``/``traj_i`` as smooth stretches
(:data:`.layout.T_LEFT` ...); :func:`path_point` reads it at any time left.
"""

import math

from .contacts import min_image
from .layout import (
    N_TRAJ, N_TRAJ_I, T_D0, T_LEFT, T_REM, T_STATIC, T_V, T_X, TI_CA, TI_CB, TI_PREV, TI_STAMP, TI_STATE, TI_TOUCHED,
)
from .motion import initial_rate, integrate_from, is_stationary, position_from
from .states import FREE, ROLL1, ROLL2
from .unmanaged import njit_uncounted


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
        traj[row, T_D0], traj[row, T_D0 + 1], traj[row, T_D0 + 2] = initial_rate(j, st, x0, v0, ca, cb, pos,
                                                                                 gconst, par, length, width)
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


# ------------------------------------------------------------------ grains that stand on their path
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
