"""Pocket friction angles by the virtual tilt test (PHYSICS.md §6).

Examples
--------
A sphere on three touching spheres of its own size, tilted straight toward
one of them, pivots over it at 35.26 degrees (Kirchner et al. 1990):

>>> import numpy as np
>>> s = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, np.sqrt(0.75), 0.0]])
>>> c = s.mean(axis=0) + [0.0, 0.0, np.sqrt(2.0 / 3.0)]
>>> round(pocket_friction_angle(c, 1.0, s, np.ones(3), direction=(0.0, np.sqrt(0.75) - c[1], 0.0)), 2)
35.26
"""

import numpy as np
import xarray as xr

from ._validation import finite_array, positive
from .contacts import bed_tilt_angles, tilt_angle
from .flow import exposed_grains
from .states import REST

#: Edges of the D/D50 classes of the statistics: quarter-psi steps from 1/4 to 4.
DEFAULT_CLASS_EDGES = 2.0 ** np.arange(-2.0, 2.01, 0.25)


def _horizontal_direction(direction):
    dvec = finite_array("direction", direction, shape=(3,))
    h = np.hypot(dvec[0], dvec[1])
    if h == 0.0:
        raise ValueError(f"direction must have a horizontal component, got {tuple(dvec)!r}")
    return dvec[0] / h, dvec[1] / h


def pocket_friction_angle(center, diameter, support_centers, support_diameters, direction=(1, 0, 0),
                          tolerance=1e-6):
    """Pocket friction angle (degrees) of one grain resting on its supports.

    The virtual tilt test: gravity is tilted toward the horizontal part of
    ``direction`` until the supports, pushing along their contact normals
    only, can no longer hold the grain.  Exact to round-off.

    Parameters
    ----------
    center : (3,) array
        Grain centre; it must touch every support.
    diameter : float
        Grain diameter.
    support_centers : (k, 3) array
        Centres of the supporting grains (k >= 3).
    support_diameters : (k,) array
    direction : (3,) array
        Direction of the tilt (downstream); its vertical part is ignored.
    tolerance : float
        Allowed relative gap between the grain and a support.

    Returns
    -------
    float
        The angle in degrees; NaN when the supports do not hold the grain
        under vertical gravity, 180 when no tilt dislodges it.

    Examples
    --------
    >>> import numpy as np
    >>> s = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, np.sqrt(0.75), 0.0]])
    >>> c = s.mean(axis=0) + [0.0, 0.0, np.sqrt(2.0 / 3.0)]
    >>> round(pocket_friction_angle(c, 1.0, s, np.ones(3), direction=(0, -1, 0)), 2)
    19.47
    """
    c = finite_array("center", center, shape=(3,))
    d = positive("diameter", diameter)
    sc = finite_array("support_centers", support_centers, shape=(None, 3))
    k = sc.shape[0]
    if k < 3:
        raise ValueError(f"support_centers must hold at least 3 supports, got {k}")
    sd = finite_array("support_diameters", support_diameters, shape=(k,))
    if np.any(sd <= 0):
        raise ValueError(f"support_diameters must be positive, got {sd.min()!r}")
    dx, dy = _horizontal_direction(direction)
    offsets = c - sc
    dist = np.linalg.norm(offsets, axis=1)
    gap = dist - 0.5 * (d + sd)
    rel = np.abs(gap) / np.minimum(d, sd)
    if np.any(rel > tolerance):
        m = int(np.argmax(rel))
        raise ValueError(f"support_centers[{m}] does not touch the grain (gap {gap[m]:.3g})")
    normals = np.ascontiguousarray(offsets / dist[:, None])
    return float(tilt_angle(normals, k, dx, dy))


def bed_pocket_angles(bed, direction=(1, 0, 0), grains="exposed"):
    """Pocket friction angle (degrees) of grains of a bed, NaN for the others.

    ``grains`` is ``"exposed"`` (exposed resting grains, PHYSICS.md §6),
    ``"resting"`` (every REST grain) or a boolean mask.
    """
    dx, dy = _horizontal_direction(direction)
    if isinstance(grains, str):
        if grains not in ("exposed", "resting"):
            raise ValueError(f"grains must be 'exposed', 'resting' or a mask, got {grains!r}")
        mask = bed.state == REST
        if grains == "exposed":
            mask &= exposed_grains(bed)
    else:
        mask = np.asarray(grains, dtype=bool)
        if mask.shape != (bed.n_grains,):
            raise ValueError(f"grains mask must have shape ({bed.n_grains},), got {mask.shape}")
    return bed_tilt_angles(bed.positions, bed.radii, bed.supports, mask, bed.length, bed.width, dx, dy)


def pocket_angle_statistics(angles, diameters, d50, class_edges=DEFAULT_CLASS_EDGES):
    """Pocket-angle statistics by D/D50 class as an ``xarray.Dataset``.

    Parameters
    ----------
    angles : (n,) array
        Angles in degrees; NaN entries are left out.
    diameters : (n,) array
        Grain diameters (m).
    d50 : float
        Median diameter of the bed (m).
    class_edges : array
        Increasing D/D50 class edges.

    Examples
    --------
    >>> import numpy as np
    >>> ds = pocket_angle_statistics(np.array([10.0, 20.0, 30.0, np.nan]),
    ...                              np.array([1.0, 1.0, 1.0, 1.0]), 1.0, class_edges=[0.5, 2.0])
    >>> float(ds["median"][0]), int(ds["count"][0])
    (20.0, 3)
    """
    angles = np.asarray(angles, dtype=float)
    rel = np.asarray(diameters, dtype=float) / positive("d50", d50)
    edges = np.asarray(class_edges, dtype=float)
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError(f"class_edges must be increasing, got {edges!r}")
    ok = np.isfinite(angles)
    idx = np.digitize(rel[ok], edges) - 1
    a = angles[ok]
    nc = edges.size - 1
    stats = {name: np.full(nc, np.nan) for name in ("mean", "median", "p16", "p84")}
    count = np.zeros(nc, dtype=np.int64)
    for c in range(nc):
        sel = a[idx == c]
        count[c] = sel.size
        if sel.size:
            stats["mean"][c] = sel.mean()
            stats["median"][c], stats["p16"][c], stats["p84"][c] = np.percentile(sel, [50, 16, 84])
    centre = np.sqrt(edges[:-1] * edges[1:])
    coords = {"size_class": ("size_class", centre, {"long_name": "geometric centre of D/D50 class",
                                                   "units": "1"})}
    long = {"mean": "mean pocket friction angle", "median": "median pocket friction angle",
            "p16": "16th percentile of pocket friction angle",
            "p84": "84th percentile of pocket friction angle"}
    data = {k: ("size_class", v, {"units": "degree", "long_name": long[k]}) for k, v in stats.items()}
    data["count"] = ("size_class", count, {"units": "1", "long_name": "grains in class"})
    data["class_lower"] = ("size_class", edges[:-1], {"units": "1", "long_name": "lower D/D50 edge"})
    data["class_upper"] = ("size_class", edges[1:], {"units": "1", "long_name": "upper D/D50 edge"})
    return xr.Dataset(data, coords=coords, attrs={"d50": float(d50)})
