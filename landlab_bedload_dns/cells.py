"""Periodic cell lists for mixed grain sizes (numba).

One cell grid per size class (the hierarchical grid of Ogarko & Luding 2012):
class ``l`` holds the grains with diameter in ``(d_max / 2**(l+1), d_max / 2**l]``
in cells at least that class's largest diameter wide.  A query for a sphere of
radius ``q`` visits, in each class grid, the cells within ``q`` plus that
class's largest radius.  A cell therefore never holds many more grains than a
few of its own size, however wide the size distribution, and a small grain's
query does not sweep the large cells a single-grid list would need.

The grids are periodic in x and y and bounded in z (grains above the top
or below the bottom layer of cells are kept in that layer).  Grains are
added one at a time (:func:`cell_insert`), so the same structure serves
deposition, where the bed grows grain by grain, and the integrator.

Examples
--------
>>> import numpy as np
>>> pos = np.array([[0.1, 0.1, 0.1], [0.9, 0.1, 0.1], [0.5, 0.5, 0.5]])
>>> cl = CellList.build(pos, np.array([0.2, 0.2, 0.1]), 1.0, 1.0)
>>> sorted(cl.query_sphere((0.02, 0.1, 0.1), 0.1).tolist())   # grain 1 is across the periodic edge
[0, 1]
"""

import math

import numpy as np
from numba import njit

from .unmanaged import njit_uncounted

# columns of the per-class parameter table
_CWX, _CWY, _CWZ, _NX, _NY, _NZ, _OFF, _RMAX = range(8)


@njit(cache=True)
def _class_of(d, d_max, n_levels):
    lev = 0
    lim = 0.5 * d_max
    while lev < n_levels - 1 and d <= lim:
        lev += 1
        lim *= 0.5
    return lev


@njit_uncounted
def _wrap_index(i, n):
    if 0 <= i < n:          # the common case: no integer division
        return i
    i = i % n
    return i + n if i < 0 else i


@njit_uncounted
def _cell_index(levels, lev, x, y, z, z0):
    nx = int(levels[lev, _NX])
    ny = int(levels[lev, _NY])
    nz = int(levels[lev, _NZ])
    ix = _wrap_index(int(math.floor(x / levels[lev, _CWX])), nx)
    iy = _wrap_index(int(math.floor(y / levels[lev, _CWY])), ny)
    iz = int(min(max((z - z0) / levels[lev, _CWZ], 0.0), nz - 1.0))
    return int(levels[lev, _OFF]) + (iz * ny + iy) * nx + ix


@njit_uncounted
def cell_insert(levels, z0, head, nxt, grain_class, positions, i):
    """Add grain ``i`` (its class already in ``grain_class[i]``) to its cell."""
    c = _cell_index(levels, grain_class[i], positions[i, 0], positions[i, 1], positions[i, 2], z0)
    nxt[i] = head[c]
    head[c] = i


@njit_uncounted
def cell_remove(levels, z0, head, nxt, grain_class, positions, i):
    """Take grain ``i`` out of the cell of its current position."""
    c = _cell_index(levels, grain_class[i], positions[i, 0], positions[i, 1], positions[i, 2], z0)
    j = head[c]
    if j == i:
        head[c] = nxt[i]
        nxt[i] = -1
        return
    while j >= 0:
        if nxt[j] == i:
            nxt[j] = nxt[i]
            nxt[i] = -1
            return
        j = nxt[j]


@njit_uncounted
def cell_move(levels, z0, head, nxt, grain_class, positions, i, x, y, z, old=-1):
    """Move grain ``i`` to ``(x, y, z)``, changing cells only if it leaves its own; returns its cell.

    ``old``, if given (not negative), is the cell it is in: a caller moving
    the same grain again passes what the last move returned.
    """
    lev = grain_class[i]
    if old < 0:
        old = _cell_index(levels, lev, positions[i, 0], positions[i, 1], positions[i, 2], z0)
    new = _cell_index(levels, lev, x, y, z, z0)
    if new != old:
        cell_remove(levels, z0, head, nxt, grain_class, positions, i)
        positions[i, 0], positions[i, 1], positions[i, 2] = x, y, z
        cell_insert(levels, z0, head, nxt, grain_class, positions, i)
    else:
        positions[i, 0], positions[i, 1], positions[i, 2] = x, y, z
    return new


@njit_uncounted
def _axis_range(lo, hi, width, n):
    """First cell and count of cells covering [lo, hi] on a periodic axis."""
    i0 = int(math.floor(lo / width))
    i1 = int(math.floor(hi / width))
    count = i1 - i0 + 1
    if count >= n:
        return 0, n
    return i0, count


@njit_uncounted
def cell_query(levels, z0, head, nxt, x, y, reach, zlo, zhi, out):
    """Grains whose cells overlap a box around ``(x, y)``.

    In class ``l`` the box spans ``reach + r_max_l`` about ``(x, y)``
    horizontally (periodic) and ``[zlo - r_max_l, zhi + r_max_l]`` vertically,
    so every grain of radius ``r_j`` whose centre is within ``reach + r_j``
    horizontally and inside the widened z range is returned (plus some that
    are farther: callers test distances).  Writes indices into ``out`` and
    returns their number; each grain appears once.
    """
    return cell_query_box(levels, z0, head, nxt, x, y, reach, reach, zlo, zhi, out)


@njit_uncounted
def cell_query_box(levels, z0, head, nxt, x, y, half_x, half_y, zlo, zhi, out):
    """:func:`cell_query` with its own half-widths in x and y."""
    count = 0
    for lev in range(levels.shape[0]):
        rmax = levels[lev, _RMAX]
        ex = half_x + rmax
        ey = half_y + rmax
        count = _query_level(levels, lev, z0, head, nxt, x - ex, x + ex, y - ey, y + ey, zlo - rmax, zhi + rmax, out,
                             count)
    return count


@njit_uncounted
def cell_query_upstream(levels, z0, head, nxt, x, y, reach, half_y, zlo, zhi, out):
    """Grains whose centre may lie upstream of ``x`` by at most ``reach`` of their own diameter.

    In class ``l`` (largest radius ``r_l``) the strip of centres runs from
    ``x - 2 reach r_l`` to ``x`` (both ends widened by ``0.01 r_l`` against
    rounding), ``half_y`` about ``y``; its y and z edges widen by ``r_l`` as
    in :func:`cell_query`.  Each class's strip is only as long
    as its largest grain reaches, so a query for the sheltering of a grain
    sweeps the small grains' fine cells over a short strip.  The grains come
    in the order :func:`cell_query_box` would list them.
    """
    count = 0
    for lev in range(levels.shape[0]):
        rmax = levels[lev, _RMAX]
        ey = half_y + rmax
        count = _query_level(levels, lev, z0, head, nxt, x - (2.0 * reach + 0.01) * rmax, x + 0.01 * rmax, y - ey,
                             y + ey, zlo - rmax, zhi + rmax, out, count)
    return count


@njit_uncounted
def _query_level(levels, lev, z0, head, nxt, x_lo, x_hi, y_lo, y_hi, z_lo, z_hi, out, count):
    """Append to ``out[count:]`` the grains of class ``lev`` in the cells that overlap the box; new count."""
    cwx = levels[lev, _CWX]
    cwy = levels[lev, _CWY]
    cwz = levels[lev, _CWZ]
    nx = int(levels[lev, _NX])
    ny = int(levels[lev, _NY])
    nz = int(levels[lev, _NZ])
    off = int(levels[lev, _OFF])
    ix0, cx = _axis_range(x_lo, x_hi, cwx, nx)
    iy0, cy = _axis_range(y_lo, y_hi, cwy, ny)
    # clamp in floating point before truncating: z_lo, z_hi may be +-1e300
    # (numba's math.floor returns an int64, which such values overflow)
    iz0 = int(min(max((z_lo - z0) / cwz, 0.0), nz - 1.0))
    iz1 = int(min(max((z_hi - z0) / cwz, 0.0), nz - 1.0))
    ix_first = _wrap_index(ix0, nx)
    iy_first = _wrap_index(iy0, ny)
    for iz in range(iz0, iz1 + 1):
        iy = iy_first
        for jy in range(cy):
            base = off + (iz * ny + iy) * nx
            ix = ix_first
            for jx in range(cx):
                j = head[base + ix]
                while j >= 0:
                    out[count] = j
                    count += 1
                    j = nxt[j]
                ix += 1
                if ix == nx:
                    ix = 0
            iy += 1
            if iy == ny:
                iy = 0
    return count


def class_table(d_max, d_min, length, width, z_top, z_bottom=0.0, max_levels=8):
    """Parameter table of the class grids for sizes in ``[d_min, d_max]``.

    ``max_levels=1`` gives a plain single grid sized for the largest grain.

    Returns ``(levels, n_cells)``: a float array with one row per class
    (cell widths, cell counts, offset into the head array, largest radius)
    and the total number of cells.
    """
    n_levels = 1
    while d_max / 2.0**n_levels >= d_min and n_levels < max_levels:
        n_levels += 1
    levels = np.zeros((n_levels, 8))
    offset = 0
    height = max(z_top - z_bottom, d_max)
    for lev in range(n_levels):
        h = d_max / 2.0**lev
        nx = max(1, int(length // h))
        ny = max(1, int(width // h))
        nz = max(1, int(height // h))
        levels[lev] = (length / nx, width / ny, height / nz, nx, ny, nz, offset, 0.5 * h)
        offset += nx * ny * nz
    return levels, offset


class CellList:
    """Hierarchical periodic cell list over grain centres.

    Parameters
    ----------
    diameters : (n,) array
        Grain diameters; they fix each grain's size class.
    length, width : float
        Periodic box in x and y.
    z_top, z_bottom : float
        Vertical range of the cells (grains outside it are kept in the
        outermost layer, which stays correct but slower).
    max_levels : int, optional
        Cap on the number of size classes (1: a single grid).

    Examples
    --------
    >>> import numpy as np
    >>> cl = CellList(np.array([1.0, 0.25]), 8.0, 8.0, z_top=4.0)
    >>> cl.n_levels
    3
    """

    def __init__(self, diameters, length, width, z_top, z_bottom=0.0, max_levels=None):
        diameters = np.asarray(diameters, dtype=float)
        self.length = float(length)
        self.width = float(width)
        self.z0 = float(z_bottom)
        d_max = float(diameters.max())
        d_min = float(diameters.min())
        self.levels, n_cells = class_table(d_max, d_min, length, width, z_top, z_bottom,
                                           8 if max_levels is None else max_levels)
        self.head = np.full(n_cells, -1, dtype=np.int64)
        self.next = np.full(diameters.size, -1, dtype=np.int64)
        self.grain_class = np.array(
            [_class_of(d, d_max, self.levels.shape[0]) for d in diameters], dtype=np.int64
        )
        self._out = np.empty(diameters.size, dtype=np.int64)

    @property
    def n_levels(self):
        """Number of size classes (one grid each)."""
        return self.levels.shape[0]

    @classmethod
    def build(cls, positions, diameters, length, width):
        """A cell list holding every grain of ``positions``."""
        positions = np.ascontiguousarray(positions, dtype=float)
        z = positions[:, 2]
        cl = cls(diameters, length, width, z_top=float(z.max()) + 1e-12, z_bottom=float(z.min()))
        for i in range(positions.shape[0]):
            cl.insert(positions, i)
        return cl

    def insert(self, positions, i):
        """Add grain ``i`` at ``positions[i]``."""
        cell_insert(self.levels, self.z0, self.head, self.next, self.grain_class, positions, i)

    def query_sphere(self, centre, radius):
        """Indices of grains that may touch a sphere of ``radius`` at ``centre``.

        A superset: every grain ``j`` with centre distance below
        ``radius + r_j`` is in it.
        """
        x, y, z = centre
        n = cell_query(self.levels, self.z0, self.head, self.next, x, y, radius,
                       z - radius, z + radius, self._out)
        return self._out[:n].copy()


@njit(cache=True)
def touching_pairs(positions, radii, length, width, levels, z0, head, nxt, tol_rel):
    """Every pair ``i < j`` closer than contact plus ``tol_rel`` of the smaller diameter.

    Returns ``(i, j, gap)`` arrays; ``gap = distance - (r_i + r_j)`` (negative
    for overlaps), distances taken to the nearest periodic image.
    """
    n = positions.shape[0]
    buf = np.empty(n, dtype=np.int64)
    cap = 16 * n + 16
    pi = np.empty(cap, dtype=np.int64)
    pj = np.empty(cap, dtype=np.int64)
    gap = np.empty(cap)
    m = 0
    for i in range(n):
        reach = radii[i] * (1.0 + 2.0 * tol_rel)
        cnt = cell_query(levels, z0, head, nxt, positions[i, 0], positions[i, 1], reach,
                         positions[i, 2] - reach, positions[i, 2] + reach, buf)
        for q in range(cnt):
            j = buf[q]
            if j <= i:
                continue
            dx = positions[j, 0] - positions[i, 0]
            dx -= length * math.floor(dx / length + 0.5)
            dy = positions[j, 1] - positions[i, 1]
            dy -= width * math.floor(dy / width + 0.5)
            dz = positions[j, 2] - positions[i, 2]
            g = math.sqrt(dx * dx + dy * dy + dz * dz) - radii[i] - radii[j]
            if g <= 2.0 * tol_rel * min(radii[i], radii[j]):
                if m == cap:
                    cap *= 2
                    pi2 = np.empty(cap, dtype=np.int64)
                    pj2 = np.empty(cap, dtype=np.int64)
                    g2 = np.empty(cap)
                    pi2[:m] = pi[:m]
                    pj2[:m] = pj[:m]
                    g2[:m] = gap[:m]
                    pi, pj, gap = pi2, pj2, g2
                pi[m] = i
                pj[m] = j
                gap[m] = g
                m += 1
    return pi[:m], pj[:m], gap[:m]
