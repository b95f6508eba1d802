"""The flow's reference levels over a grain bed (PHYSICS.md §3.1).

The log-law datum sits ``datum_offset * D50`` below the mean crest ``z_c`` of
the surface grains, those whose top point no other grain covers.  A grain is
*exposed* when its top stands above ``z_d + z0`` (``z0 = ks / 30``,
``ks = 2 D50``); a resting grain that is not exposed is *buried*.

Examples
--------
>>> from landlab_bedload_dns import GrainBed
>>> bed = GrainBed.deposit(length=0.1, width=0.05, d50=0.005, sigma_phi=0.5, layers=2, seed=3)
>>> zd = flow_datum(bed)
>>> bool(zd < bed.positions[:, 2].max())
True
"""

import math

import numpy as np
from numba import njit

from .cells import CellList, cell_query

#: Datum depth below the mean crest of the surface grains, in D50 [choice].
DATUM_OFFSET = 0.25
#: Nikuradse roughness in D50 [choice]; ``z0 = ks / 30``.
KS_OVER_D50 = 2.0


@njit(cache=True)
def _surface_kernel(positions, radii, length, width, levels, z0, head, nxt):
    n = positions.shape[0]
    buf = np.empty(n, dtype=np.int64)
    surface = np.ones(n, dtype=np.bool_)
    for i in range(n):
        top = positions[i, 2] + radii[i]
        cnt = cell_query(levels, z0, head, nxt, positions[i, 0], positions[i, 1], 0.0, top, 1e300, buf)
        for q in range(cnt):
            j = buf[q]
            if j == i:
                continue
            dx = positions[j, 0] - positions[i, 0]
            dx -= length * math.floor(dx / length + 0.5)
            dy = positions[j, 1] - positions[i, 1]
            dy -= width * math.floor(dy / width + 0.5)
            rho2 = dx * dx + dy * dy
            rj2 = radii[j] * radii[j]
            if rho2 < rj2 and positions[j, 2] + math.sqrt(rj2 - rho2) > top:
                surface[i] = False
                break
    return surface


def surface_grains(bed):
    """Mask of the grains whose top point is not covered by another grain."""
    cl = CellList.build(bed.positions, bed.diameters, bed.length, bed.width)
    return _surface_kernel(bed.positions, bed.radii, bed.length, bed.width, cl.levels, cl.z0,
                           cl.head, cl.next)


def mean_crest(bed):
    """Mean top elevation ``z_c`` (m) of the surface grains."""
    s = surface_grains(bed)
    return float(np.mean(bed.positions[s, 2] + bed.radii[s]))


def flow_datum(bed, datum_offset=DATUM_OFFSET):
    """Log-law datum ``z_d = z_c - datum_offset * D50`` (m)."""
    return mean_crest(bed) - datum_offset * bed.d50


def exposed_grains(bed, datum_offset=DATUM_OFFSET, ks_over_d50=KS_OVER_D50):
    """Mask of grains whose top stands above ``z_d + z0``."""
    z0 = ks_over_d50 * bed.d50 / 30.0
    return bed.positions[:, 2] + bed.radii > flow_datum(bed, datum_offset) + z0
