"""Kernel bookkeeping (numba): the event log, the cell list, the lists of moving and exposed grains, the REST-test
queue."""

from .cells import cell_move
from .contacts import wrap_coordinate
from .layout import C_EVENTS_DROPPED, E_FROM, E_GRAIN, E_PARTNER, E_TIME, E_TO, E_X, E_Y, E_Z, G_EXPOSED, N_COUNTS
from .neighbours import note_move
from .states import FIXED
from .unmanaged import njit_uncounted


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
def list_exposed(state, gconst, out):
    """Write the ids of the exposed grains that are not FIXED into ``out``, in order; returns their number.

    :func:`.forcing.update_factors` visits these alone: a row of ``gconst`` per grain
    read every step is a cache miss per grain, and most grains are buried.
    Within a kernel call a grain becomes exposed only when it starts moving
    (:func:`add_exposed`).
    """
    k = 0
    for i in range(state.shape[0]):
        if state[i] != FIXED and gconst[i, G_EXPOSED] != 0.0:
            out[k] = i
            k += 1
    return k


@njit_uncounted
def add_exposed(i, exposed, n_exposed):
    """Put grain ``i`` into the ordered list ``exposed[:n_exposed[0]]`` of :func:`list_exposed` (rare: a
    buried grain that starts moving).

    Examples
    --------
    >>> import numpy as np
    >>> exposed, n_exposed = np.array([2, 5, 9, -1]), np.array([3])
    >>> add_exposed(7, exposed, n_exposed)
    >>> exposed[:n_exposed[0]].tolist()
    [2, 5, 7, 9]
    """
    k = n_exposed[0]
    while k > 0 and exposed[k - 1] > i:
        exposed[k] = exposed[k - 1]
        k -= 1
    exposed[k] = i
    n_exposed[0] += 1
