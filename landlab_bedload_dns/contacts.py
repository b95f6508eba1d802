"""Contact geometry of a grain touching one, two or three others (numba).

Conventions (PHYSICS.md §4): a contact normal ``n`` points from the centre of
a support to the centre of the grain it carries; a support pushes with a force
``N n`` with ``N >= 0``.  Vectors are 3-tuples of floats so that the kernels
allocate nothing.

* ROLL1: the centre moves on the sphere of radius ``R = r + r_j`` about the
  support centre (:func:`sphere_project`).
* ROLL2: the centre moves on a circle about the axis through both support
  centres, the polar frame of Schmeeckle & Nelson (2003), eqs 35-44
  (:func:`groove_frame`, :func:`groove_rotate`, :func:`groove_tangential_force`,
  :func:`groove_normal_forces`).
* REST: the support forces that balance the other forces, if non-negative
  ones exist (:func:`rest_test`), and the virtual tilt test that turns it into
  a pocket friction angle (:func:`tilt_angle`).
* :func:`quasi_static_motion` picks the motion a grain at rest starts (REST,
  then the support pairs, then single supports, then free flight).

Examples
--------
A sphere on three touching equal spheres pivots over the saddle of two of them
at 19.47 degrees (Kirchner et al. 1990):

>>> import numpy as np
>>> h = np.sqrt(2.0 / 3.0)
>>> s = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, np.sqrt(0.75), 0.0]])
>>> c = s.mean(axis=0) + [0.0, 0.0, h]
>>> normals = (c - s) / np.linalg.norm(c - s, axis=1)[:, None]
>>> round(tilt_angle(normals, 3, 0.0, -1.0), 2)
19.47
"""

import math

import numpy as np
from numba import njit

from .states import FREE, REST, ROLL1, ROLL2

#: Relative tolerance of force balances (fraction of the force magnitude).
FORCE_TOL = 1e-9


@njit(cache=True)
def min_image(d, length):
    """Shortest periodic image of a coordinate difference ``d`` in a box ``length``."""
    if -0.5 * length < d < 0.5 * length:        # the common case: no division
        return d
    return d - length * math.floor(d / length + 0.5)


@njit(cache=True)
def wrap_coordinate(x, length):
    """``x`` wrapped into ``[0, length)`` (``x % length``, without the division when it is inside)."""
    if 0.0 <= x < length:
        return x
    return x % length


@njit(cache=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def add_scaled(a, s, b):
    """``a + s * b``."""
    return (a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2])


@njit(cache=True)
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True)
def unit(a):
    n = norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


# ---------------------------------------------------------------- ROLL1 frame
@njit(cache=True)
def sphere_project(p, xj, big_r):
    """Put centre ``p`` back on the sphere of radius ``big_r`` about ``xj``.

    Returns the projected centre and the outward unit normal.
    """
    n = unit(sub(p, xj))
    return add_scaled(xj, big_r, n), n


@njit(cache=True)
def tangential_part(f, n):
    """Component of ``f`` perpendicular to the unit vector ``n``."""
    return add_scaled(f, -dot(f, n), n)


# ---------------------------------------------------------------- ROLL2 frame
@njit(cache=True)
def groove_frame(x1, x2, r1, r2):
    """Polar frame of a grain in the groove of supports at ``x1`` and ``x2``.

    ``r1`` and ``r2`` are the centre distances of the two contacts
    (grain radius plus support radius).  Returns ``(xo, a_hat, xi, d12)``: the
    centre of the circle the grain's centre moves on, the unit axis from
    ``x1`` to ``x2``, the circle radius (``r_p`` of eq 44; negative when the
    grain cannot touch both) and the support distance.
    """
    d = sub(x2, x1)
    d12 = norm(d)
    a_hat = scale(1.0 / d12, d)
    a = (r1 * r1 - r2 * r2 + d12 * d12) / (2.0 * d12)
    xi2 = r1 * r1 - a * a
    xi = math.sqrt(xi2) if xi2 > 0.0 else -1.0
    return add_scaled(x1, a, a_hat), a_hat, xi, d12


@njit(cache=True)
def groove_rotate(p, xo, x1, x2, theta):
    """Rotate centre ``p`` by ``theta`` about the support axis: eqs 41-43.

    ``x_i' = x_o + (x_i - x_o) cos(theta) + sin(theta)/d12 (x2 - x1) x (x_i - x_o)``.
    """
    d = sub(x2, x1)
    d12 = norm(d)
    v = sub(p, xo)
    c = math.cos(theta)
    s = math.sin(theta) / d12
    w = cross(d, v)
    return (xo[0] + v[0] * c + s * w[0], xo[1] + v[1] * c + s * w[1], xo[2] + v[2] * c + s * w[2])


@njit(cache=True)
def groove_tangential_force(p, xo, x1, x2, xi, f):
    """Force component along the direction of increasing theta: eq 44."""
    d = sub(x2, x1)
    return dot(cross(d, sub(p, xo)), f) / (xi * norm(d))


@njit(cache=True)
def groove_normal_forces(p, x1, x2, r1, r2, f):
    """Normal forces of both supports balancing the in-plane part of ``f``.

    ``f`` is the force on the grain other than contacts (plus, for a moving
    grain, the centripetal term).  Returns ``(N1, N2, f_theta, t_hat)`` where
    ``t_hat`` is the unit tangent of the circle (direction of increasing theta).
    """
    xo, a_hat, xi, d12 = groove_frame(x1, x2, r1, r2)
    rho = scale(1.0 / xi, sub(p, xo))
    t_hat = cross(a_hat, rho)
    f_theta = dot(f, t_hat)
    fa = dot(f, a_hat)
    fr = dot(f, rho)
    a1 = dot(sub(xo, x1), a_hat)
    a2 = d12 - a1
    n1 = -r1 * (fa * xi + fr * a2) / (d12 * xi)
    n2 = r2 * (fa * xi - fr * a1) / (d12 * xi)
    return n1, n2, f_theta, t_hat


# ---------------------------------------------------------------- REST test
@njit(cache=True)
def rest_test(normals, k, f, forces):
    """Can ``k`` supports with unit normals ``normals[:k]`` balance force ``f``?

    Solves ``sum_k N_k n_k = -f`` for ``N_k >= 0``.  In three dimensions a
    vector in the cone of the normals is a non-negative combination of at most
    three of them (Caratheodory), so the test tries every triple (3x3 solve,
    Cramer's rule), then pairs and single normals for degenerate scenes.  With
    three independent supports this is the plain 3x3 solve; with more it
    returns one admissible, non-negative set of forces.

    Parameters
    ----------
    normals : (m, 3) float array, m >= k
    k : int
    f : tuple of 3 floats
        The non-contact force on the grain.
    forces : (m,) float array
        Output: the support forces ``N_k`` (zero where a support carries nothing).

    Returns
    -------
    bool
        True when the supports hold the grain.
    """
    for i in range(k):
        forces[i] = 0.0
    fmag = norm(f)
    if fmag == 0.0:
        return True
    b = (-f[0] / fmag, -f[1] / fmag, -f[2] / fmag)
    tol = FORCE_TOL
    for i in range(k):
        ni = (normals[i, 0], normals[i, 1], normals[i, 2])
        for j in range(i + 1, k):
            nj = (normals[j, 0], normals[j, 1], normals[j, 2])
            jk_cross = (0.0, 0.0, 0.0)
            for m in range(j + 1, k):
                nm = (normals[m, 0], normals[m, 1], normals[m, 2])
                jk_cross = cross(nj, nm)
                det = dot(ni, jk_cross)
                if abs(det) < 1e-12:
                    continue
                c1 = dot(b, jk_cross) / det
                c2 = dot(ni, cross(b, nm)) / det
                c3 = dot(ni, cross(nj, b)) / det
                if c1 >= -tol and c2 >= -tol and c3 >= -tol:
                    forces[i] = max(c1, 0.0) * fmag
                    forces[j] = max(c2, 0.0) * fmag
                    forces[m] = max(c3, 0.0) * fmag
                    return True
    # degenerate: b in the cone of two normals, or along one
    for i in range(k):
        ni = (normals[i, 0], normals[i, 1], normals[i, 2])
        bi = dot(b, ni)
        if bi >= 1.0 - 1e-12:
            forces[i] = bi * fmag
            return True
        for j in range(i + 1, k):
            nj = (normals[j, 0], normals[j, 1], normals[j, 2])
            c = dot(ni, nj)
            gram = 1.0 - c * c
            if gram < 1e-12:
                continue
            bj = dot(b, nj)
            ci = (bi - c * bj) / gram
            cj = (bj - c * bi) / gram
            if ci < -tol or cj < -tol:
                continue
            res = add_scaled(add_scaled(b, -ci, ni), -cj, nj)
            if norm(res) < 1e-7:
                forces[i] = max(ci, 0.0) * fmag
                forces[j] = max(cj, 0.0) * fmag
                return True
    return False


@njit(cache=True)
def _stable_at_tilt(normals, k, dx, dy, alpha, forces):
    s = math.sin(alpha)
    f = (s * dx, s * dy, -math.cos(alpha))
    return rest_test(normals, k, f, forces)


@njit(cache=True)
def tilt_angle(normals, k, dx, dy):
    """Pocket friction angle (degrees) by the virtual tilt test.

    Gravity is rotated from ``-z`` toward the horizontal unit direction
    ``(dx, dy)`` by the tilt angle ``alpha``; the pocket angle is the largest
    ``alpha`` at which the supports still hold the grain (PHYSICS.md §6).  The
    stable tilts form one interval starting at zero (the cone of the support
    normals is convex), and the grain leaves it where ``-g`` crosses a face of
    that cone, the plane of two normals.  Those crossing angles are computed
    exactly; the first one past which the REST test fails is the angle, so the
    result is exact to round-off (a bisection would converge to it).

    Returns NaN when the supports do not hold the grain under vertical gravity
    and 180 when no tilt toward ``(dx, dy)`` dislodges it.
    """
    forces = np.empty(k)
    if not _stable_at_tilt(normals, k, dx, dy, 0.0, forces):
        return np.nan
    cands = np.empty(k * (k - 1) // 2 + 1)
    nc = 0
    for i in range(k):
        ni = (normals[i, 0], normals[i, 1], normals[i, 2])
        for j in range(i + 1, k):
            m = cross(ni, (normals[j, 0], normals[j, 1], normals[j, 2]))
            a = m[0] * dx + m[1] * dy
            b = m[2]
            if a * a + b * b < 1e-24:
                continue
            alpha = math.atan2(b, a)
            if alpha <= 0.0:
                alpha += math.pi
            if 0.0 < alpha < math.pi:
                cands[nc] = alpha
                nc += 1
    cands[nc] = math.pi
    nc += 1
    cands = np.sort(cands[:nc])
    lo = 0.0
    for i in range(nc):
        hi = cands[i]
        if hi - lo < 1e-13:
            continue
        if not _stable_at_tilt(normals, k, dx, dy, 0.5 * (lo + hi), forces):
            return math.degrees(lo)
        lo = hi
    return 180.0


# ------------------------------------------------- which motion a grain starts
@njit(cache=True)
def _moves_into_others(direction, normals, k, skip1, skip2):
    """True when moving along ``direction`` presses into a contact not skipped."""
    for m in range(k):
        if m == skip1 or m == skip2:
            continue
        if direction[0] * normals[m, 0] + direction[1] * normals[m, 1] + direction[2] * normals[m, 2] < -1e-9:
            return True
    return False


@njit(cache=True)
def quasi_static_motion(p, centres, radii_sum, k, f, forces):
    """The motion a grain at rest at ``p`` starts under force ``f``.

    ``centres[:k]`` are the touching grains' centres (periodic images nearest
    to ``p``) and ``radii_sum[:k]`` the contact distances.  Following
    PHYSICS.md §4 (REST): with three or more contacts the REST test decides;
    otherwise every contact pair is tried as ROLL2 (both normal forces
    positive, rolling away from the other contacts, largest tangential force
    first), then single contacts as ROLL1, then free flight.

    Returns ``(state, a, b)``: ``REST``, ``ROLL2`` with contact indices ``a``,
    ``b``, ``ROLL1`` with ``a``, ``FREE``, or ``-1`` when no motion is
    admissible (a jammed, degenerate scene).
    """
    normals = np.empty((max(k, 1), 3))
    for m in range(k):
        d = sub(p, (centres[m, 0], centres[m, 1], centres[m, 2]))
        n = unit(d)
        normals[m, 0] = n[0]
        normals[m, 1] = n[1]
        normals[m, 2] = n[2]
    fmag = norm(f)
    if k >= 3 and rest_test(normals, k, f, forces):
        return REST, -1, -1
    tol = FORCE_TOL * fmag
    best = 0.0
    ba = -1
    bb = -1
    for a in range(k):
        xa = (centres[a, 0], centres[a, 1], centres[a, 2])
        for b in range(a + 1, k):
            xb = (centres[b, 0], centres[b, 1], centres[b, 2])
            n1, n2, f_theta, t_hat = groove_normal_forces(p, xa, xb, radii_sum[a], radii_sum[b], f)
            if n1 <= tol or n2 <= tol or abs(f_theta) <= tol:
                continue
            direction = scale(1.0 if f_theta > 0.0 else -1.0, t_hat)
            if _moves_into_others(direction, normals, k, a, b):
                continue
            if abs(f_theta) > best:
                best = abs(f_theta)
                ba = a
                bb = b
    if ba >= 0:
        return ROLL2, ba, bb
    for a in range(k):
        n = (normals[a, 0], normals[a, 1], normals[a, 2])
        if -dot(f, n) <= tol:
            continue
        ft = tangential_part(f, n)
        ftm = norm(ft)
        if ftm <= tol:
            continue
        if _moves_into_others(scale(1.0 / ftm, ft), normals, k, a, -1):
            continue
        if ftm > best:
            best = ftm
            ba = a
    if ba >= 0:
        return ROLL1, ba, -1
    if fmag > 0.0 and not _moves_into_others(scale(1.0 / fmag, f), normals, k, -1, -1):
        return FREE, -1, -1
    return -1, -1, -1


# ------------------------------------------------------- grains of a bed
@njit(cache=True)
def gather_supports(i, positions, radii, supports, length, width, centres, radii_sum, normals):
    """Support centres (nearest images), contact distances and normals of grain ``i``.

    Returns the number of supports ``k``; rows ``[:k]`` of the outputs are set.
    """
    k = 0
    p = (positions[i, 0], positions[i, 1], positions[i, 2])
    for s in range(supports.shape[1]):
        j = supports[i, s]
        if j < 0:
            break
        c = (p[0] + min_image(positions[j, 0] - p[0], length),
             p[1] + min_image(positions[j, 1] - p[1], width),
             positions[j, 2])
        n = unit(sub(p, c))
        for a in range(3):
            centres[k, a] = c[a]
            normals[k, a] = n[a]
        radii_sum[k] = radii[i] + radii[j]
        k += 1
    return k


@njit(cache=True)
def classify_states(positions, radii, supports, fixed, length, width, gravity):
    """State of every grain under ``gravity`` from its supports alone.

    Fixed grains are FIXED; a grain whose supports hold it is REST; otherwise
    the motion it starts (ROLL2, ROLL1 or FREE, see :func:`quasi_static_motion`).
    A jammed grain, held by its supports in no way the REST test can express,
    is REST.  Returns ``(states, rolling)``: ``rolling[i]`` holds the supports
    a ROLL1 or ROLL2 grain rolls on (``-1`` padded).
    """
    n = positions.shape[0]
    m = supports.shape[1]
    states = np.empty(n, dtype=np.int8)
    rolling = np.full((n, 2), -1, dtype=np.int64)
    centres = np.empty((m, 3))
    rsum = np.empty(m)
    normals = np.empty((m, 3))
    forces = np.empty(m)
    for i in range(n):
        if fixed[i]:
            states[i] = 0
            continue
        k = gather_supports(i, positions, radii, supports, length, width, centres, rsum, normals)
        p = (positions[i, 0], positions[i, 1], positions[i, 2])
        state, a, b = quasi_static_motion(p, centres, rsum, k, gravity, forces)
        states[i] = REST if state < 0 else state
        if a >= 0:
            rolling[i, 0] = supports[i, a]
        if b >= 0:
            rolling[i, 1] = supports[i, b]
    return states, rolling


@njit(cache=True)
def bed_tilt_angles(positions, radii, supports, mask, length, width, dx, dy):
    """Pocket friction angle (degrees) of every grain in ``mask`` (NaN elsewhere)."""
    n = positions.shape[0]
    m = supports.shape[1]
    out = np.full(n, np.nan)
    centres = np.empty((m, 3))
    rsum = np.empty(m)
    normals = np.empty((m, 3))
    for i in range(n):
        if not mask[i]:
            continue
        k = gather_supports(i, positions, radii, supports, length, width, centres, rsum, normals)
        if k >= 3:
            out[i] = tilt_angle(normals, k, dx, dy)
    return out
