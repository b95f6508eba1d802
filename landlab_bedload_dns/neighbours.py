"""Neighbour lists of the moving grains, one per step (numba).

Within a step a moving grain asks several times a sub-step which grains are
near it (its event search, the contact impulses between moving grains, the
safety net, a grain that stops).  A cell query answers each time by walking
the cells around it (about 40 grains where 4 are near, on the reference bed).
Here each grain that moves at the start of a step gets, once, the list of the
grains whose surface lies within a ``skin`` of its own (by index), and the
queries of that step filter the list instead.

A list built at ``x_o`` answers a query at ``x`` for the grains within
``reach`` of it (centre distance at most ``reach + r_j``) as long as

    |x - x_o| + (reach - r_o) + drift <= skin  (less a sliver of 1e-9 skin),

``drift`` being the farthest any grain has moved since the lists were built
(:func:`note_move`, called wherever a grain is moved within the step): every
grain the query wants was then within ``r_o + skin + r_j`` of ``x_o`` when the
list was made.  A query the list cannot answer, or one for a grain without a
list, falls back to a cell query.  Both ways return the same grains in the same
order (by index), so a run gives the same result to the last bit with the
lists as without them (``Patch.set_skips(neighbour_lists=False)``).

The lists live in two arrays made by :func:`new_lists`: ``nbl`` (int: per grain
the start and length of its list and the step it was made in, then the lists)
and ``nbf`` (float: the skin, the drift, the step, whether lists are used,
the counts of queries answered by a list and by cells, then per grain where
its list was made).

Examples
--------
>>> import numpy as np
>>> from landlab_bedload_dns.cells import CellList
>>> pos = np.array([[0.5, 0.5, 0.5], [0.62, 0.5, 0.5], [0.9, 0.5, 0.5]])
>>> gconst = np.zeros((3, 1)); gconst[:, 0] = 0.05          # radii in column 0
>>> cl = CellList.build(pos, 2.0 * gconst[:, 0], 1.0, 1.0)
>>> nbl, nbf = new_lists(3, 3, True)
>>> n = build_lists(0, np.array([0]), 1, np.zeros(3, bool), pos, gconst, 0.1, 1.0, 1.0, cl.levels, cl.z0,
...                 cl.head, cl.next, np.empty(3, dtype=np.int64), nbl, nbf)      # grain 0's list, skin 0.1
>>> cand = np.empty(3, dtype=np.int64)
>>> k = neighbours(0, (0.5, 0.5, 0.5), 0.1, cand, pos, gconst, 1.0, 1.0, cl.levels, cl.z0, cl.head, cl.next,
...                nbl, nbf)      # the grains within 0.05 of grain 0's surface (its radius + 0.05)
>>> cand[:k].tolist()            # grain 2's surface is 0.3 away
[0, 1]
>>> int(nbf[F_LISTED]), int(nbf[F_CELLS])      # answered by the list
(1, 0)
"""

import math

import numpy as np

from .cells import cell_query
from .contacts import min_image
from .unmanaged import njit_counted, njit_uncounted

#: column of the radius in the per-grain table (integrator.G_R)
R_COLUMN = 0
# entries of nbf before the per-grain positions (F_LISTED, F_CELLS: queries answered each way)
F_SKIN, F_DRIFT, F_STEP, F_ON, F_LISTED, F_CELLS = range(6)
_F_POS = 6


@njit_counted
def new_lists(n, capacity, on):
    """``(nbl, nbf)`` for ``n`` grains with room for ``capacity`` list entries in all, none made yet.

    ``on`` False: every query is a cell query (the lists are never made).
    """
    nbl = np.empty(3 * n + capacity, dtype=np.int64)
    nbf = np.empty(_F_POS + 3 * n)
    reset_lists(nbl, nbf, n, on)
    return nbl, nbf


@njit_uncounted
def reset_lists(nbl, nbf, n, on):
    """Forget the lists of ``nbl``, ``nbf`` (:func:`new_lists`, ``on`` as there)."""
    nbl[2 * n:3 * n] = -1
    nbf[:] = 0.0
    nbf[F_STEP] = -1.0
    nbf[F_ON] = 1.0 if on else 0.0


@njit_uncounted
def within_reach(x, reach, src, start, ncand, cand, pos, gconst, length, width):
    """Write into ``cand`` the grains of ``src[start:start + ncand]`` whose surface is within ``reach`` of ``x``,
    in their order; returns how many.

    ``src`` may be ``cand`` itself (``start`` 0: filtered in place).  A cell
    query returns whole cells, a list the grains within its skin; the grains
    kept here are all a grain moving from ``x`` can meet, so the event search
    tests fewer.
    """
    k = 0
    for q in range(ncand):
        j = src[start + q]
        rr = reach + gconst[j, R_COLUMN]
        dx = min_image(pos[j, 0] - x[0], length)
        dy = min_image(pos[j, 1] - x[1], width)
        dz = pos[j, 2] - x[2]
        if dx * dx + dy * dy + dz * dz <= rr * rr:
            cand[k] = j
            k += 1
    return k


@njit_uncounted
def sort_indices(a, n):
    """Sort ``a[:n]`` in place (insertion sort: the lists are short)."""
    for q in range(1, n):
        v = a[q]
        p = q - 1
        while p >= 0 and a[p] > v:
            a[p + 1] = a[p]
            p -= 1
        a[p + 1] = v


@njit_uncounted
def _cell_neighbours(x, reach, cand, pos, gconst, length, width, levels, z0, head, nxt):
    n = cell_query(levels, z0, head, nxt, x[0], x[1], reach, x[2] - reach, x[2] + reach, cand)
    n = within_reach(x, reach, cand, 0, n, cand, pos, gconst, length, width)
    sort_indices(cand, n)
    return n


@njit_uncounted
def build_lists(step, moving, nm, skip, pos, gconst, skin, length, width, levels, z0, head, nxt, buf, nbl, nbf):
    """Make the lists of the ``nm`` grains ``moving[:nm]`` for step ``step``; returns the entries used.

    A grain flagged in ``skip`` (one that will not ask), or whose list does
    not fit, gets none (its queries are cell queries), but where it stands is
    kept, so that its moves count in the drift.
    """
    n = pos.shape[0]
    cap = nbl.shape[0] - 3 * n
    used = 0
    for q in range(nm):
        i = moving[q]
        x = (pos[i, 0], pos[i, 1], pos[i, 2])
        nbl[2 * n + i] = step
        for a in range(3):
            nbf[_F_POS + 3 * i + a] = x[a]
        if nbf[F_ON] == 0.0 or skip[i]:
            nbl[n + i] = -1
            continue
        k = _cell_neighbours(x, gconst[i, R_COLUMN] + skin, buf, pos, gconst, length, width, levels, z0, head, nxt)
        if used + k > cap:
            nbl[n + i] = -1
            continue
        nbl[i] = used
        nbl[n + i] = k
        for c in range(k):
            nbl[3 * n + used + c] = buf[c]
        used += k
    nbf[F_SKIN] = skin
    nbf[F_DRIFT] = 0.0
    nbf[F_STEP] = step
    return used


@njit_uncounted
def note_move(i, x, pos, length, width, nbl, nbf):
    """Grain ``i`` goes to ``x`` (from ``pos[i]``): widen the drift of this step's lists.

    A grain that had no place noted at the lists' making (it was not moving)
    makes every list useless for the rest of the step.
    """
    n = pos.shape[0]
    if nbf[F_STEP] < 0.0:
        return
    if nbl[2 * n + i] != int(nbf[F_STEP]):
        nbf[F_DRIFT] = math.inf
        return
    dx = min_image(x[0] - nbf[_F_POS + 3 * i], length)
    dy = min_image(x[1] - nbf[_F_POS + 3 * i + 1], width)
    dz = x[2] - nbf[_F_POS + 3 * i + 2]
    d2 = dx * dx + dy * dy + dz * dz
    drift = nbf[F_DRIFT]
    if d2 > drift * drift:
        nbf[F_DRIFT] = math.sqrt(d2)


@njit_uncounted
def last_list(o, nbl, nbf):
    """Where the list grain ``o`` got at the last making of the lists is in ``nbl``: ``(start, length)``.

    The length is -1 if it got none.  Its grains are real grains, but no
    longer all those within the skin once anything moved: a list made at an
    earlier step can show that a grain is near, not that none is.
    """
    n = (nbf.shape[0] - _F_POS) // 3
    if nbf[F_STEP] < 0.0 or nbl[2 * n + o] != int(nbf[F_STEP]) or nbl[n + o] < 0:
        return 0, -1
    return 3 * n + nbl[o], nbl[n + o]


@njit_uncounted
def neighbours(o, x, reach, cand, pos, gconst, length, width, levels, z0, head, nxt, nbl, nbf):
    """The grains within ``reach`` of ``x`` (centre distance at most ``reach + r_j``), by index, into ``cand``.

    ``x`` lies on the way of grain ``o`` through the step: its list answers
    when it can, a cell query otherwise.  Returns how many.
    """
    start, cnt = last_list(o, nbl, nbf)
    if cnt >= 0:
        dx = min_image(x[0] - nbf[_F_POS + 3 * o], length)
        dy = min_image(x[1] - nbf[_F_POS + 3 * o + 1], width)
        dz = x[2] - nbf[_F_POS + 3 * o + 2]
        # (less a sliver, so that rounding in the three distances cannot lose a grain at the edge)
        spare = (1.0 - 1e-9) * nbf[F_SKIN] - (reach - gconst[o, R_COLUMN]) - nbf[F_DRIFT]
        if spare >= 0.0 and dx * dx + dy * dy + dz * dz <= spare * spare:
            nbf[F_LISTED] += 1.0
            return within_reach(x, reach, nbl, start, cnt, cand, pos, gconst, length, width)
    nbf[F_CELLS] += 1.0
    return _cell_neighbours(x, reach, cand, pos, gconst, length, width, levels, z0, head, nxt)
