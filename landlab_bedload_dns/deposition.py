"""Deposition of a grain bed, one grain at a time, under gravity (numba).

Each grain is released above the bed at a random ``(x, y)`` and moved
quasi-statically (no inertia) with the contact geometry of the simulation
(PHYSICS.md §1): it falls until it touches a grain, rolls over that grain,
rolls in the groove of two, and stops when three or more supports pass the
REST test (:func:`~landlab_bedload_dns.contacts.quasi_static_motion` decides
each move).  Every path is a straight vertical line or an arc of a circle, so
the next event on it (a new contact, a normal force turning negative, reaching
the floor, leaving a sphere at its equator) is found in closed form: each is a
root of ``A cos(phi) + B sin(phi) = C``.  Grains that reach the floor ``z = 0``
stay there and form the fixed bottom layer.
"""

import math

import numpy as np
from numba import njit

from .cells import cell_insert, cell_query
from .contacts import add_scaled, cross, dot, groove_frame, min_image, quasi_static_motion, scale, sub, unit
from .states import MAX_SUPPORTS

_MAX_EVENTS = 2000
_NO_EVENT = 1e300

# outcomes of one drop
_PLACED = 0
_STUCK = 1
_OVERLAP = 2
_TOO_MANY_EVENTS = 3


@njit(cache=True)
def _first_root(a, b, c, eps):
    """Smallest ``phi > eps`` with ``a cos(phi) + b sin(phi) = c`` (or _NO_EVENT)."""
    amp = math.sqrt(a * a + b * b)
    if amp < 1e-300 or abs(c) > amp:
        return _NO_EVENT
    base = math.atan2(b, a)
    half = math.acos(min(1.0, max(-1.0, c / amp)))
    best = _NO_EVENT
    two_pi = 2.0 * math.pi
    for phi in (base - half, base + half):
        phi = phi % two_pi
        if phi <= eps:
            phi += two_pi
        if phi < best:
            best = phi
    return best


@njit(cache=True)
def _touching(p, r, positions, radii, length, width, levels, z0, head, nxt, buf,
              tol, overlap_tol, cidx, cen, rsum):
    """Grains touching a grain of radius ``r`` at ``p``; -1 on overlap."""
    n = cell_query(levels, z0, head, nxt, p[0], p[1], r + tol, p[2] - r - tol, p[2] + r + tol, buf)
    k = 0
    for q in range(n):
        j = buf[q]
        dx = min_image(positions[j, 0] - p[0], length)
        dy = min_image(positions[j, 1] - p[1], width)
        dz = positions[j, 2] - p[2]
        big_r = r + radii[j]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist < big_r - overlap_tol:
            return -1
        if dist <= big_r + tol and k < cidx.shape[0]:
            cidx[k] = j
            cen[k, 0] = p[0] + dx
            cen[k, 1] = p[1] + dy
            cen[k, 2] = p[2] + dz
            rsum[k] = big_r
            k += 1
    return k


@njit(cache=True)
def _arc_event(c, rho, u, w, phi_end, r, p, skip, k_skip, positions, radii, length, width,
               levels, z0, head, nxt, buf):
    """First contact or floor event on the arc ``c + rho (cos u + sin w)``.

    Returns ``(phi, floor_hit)``; ``phi`` is ``_NO_EVENT`` when none comes
    before ``phi_end``.
    """
    reach = rho + r
    n = cell_query(levels, z0, head, nxt, c[0], c[1], reach, c[2] - reach, c[2] + reach, buf)
    best = _NO_EVENT
    for q in range(n):
        j = buf[q]
        skipped = False
        for s in range(k_skip):
            if skip[s] == j:
                skipped = True
        if skipped:
            continue
        xm = (p[0] + min_image(positions[j, 0] - p[0], length),
              p[1] + min_image(positions[j, 1] - p[1], width),
              positions[j, 2])
        big_r = r + radii[j]
        cm = sub(c, xm)
        cm2 = dot(cm, cm)
        if math.sqrt(cm2) > rho + big_r:
            continue
        phi = _first_root(2.0 * rho * dot(cm, u), 2.0 * rho * dot(cm, w),
                          big_r * big_r - cm2 - rho * rho, 1e-10)
        if phi < best:
            best = phi
    floor_phi = _first_root(rho * u[2], rho * w[2], r - c[2], 1e-12)
    floor_hit = floor_phi < best
    if floor_hit:
        best = floor_phi
    if best > phi_end:
        return _NO_EVENT, False
    return best, floor_hit


@njit(cache=True)
def _on_arc(c, rho, u, w, phi):
    cp = math.cos(phi)
    sp = math.sin(phi)
    return (c[0] + rho * (cp * u[0] + sp * w[0]),
            c[1] + rho * (cp * u[1] + sp * w[1]),
            c[2] + rho * (cp * u[2] + sp * w[2]))


@njit(cache=True)
def drop_grain(x, y, z_start, r, positions, radii, length, width, levels, z0, head, nxt, buf,
               tol, overlap_tol, out_supports):
    """Move one grain from ``(x, y, z_start)`` until it rests.

    Returns ``(outcome, position, on_floor, n_supports)``; the supports are
    written to ``out_supports``.
    """
    cidx = np.empty(MAX_SUPPORTS, dtype=np.int64)
    cen = np.empty((MAX_SUPPORTS, 3))
    rsum = np.empty(MAX_SUPPORTS)
    forces = np.empty(MAX_SUPPORTS)
    gravity = (0.0, 0.0, -1.0)
    p = (x, y, z_start)
    for _ in range(_MAX_EVENTS):
        k = _touching(p, r, positions, radii, length, width, levels, z0, head, nxt, buf,
                      tol, overlap_tol, cidx, cen, rsum)
        if k < 0:
            return _OVERLAP, p, False, 0
        state, a, b = quasi_static_motion(p, cen, rsum, k, gravity, forces)
        if state == 1:  # REST
            for s in range(k):
                out_supports[s] = cidx[s]
            return _PLACED, p, False, k
        if state < 0:
            return _STUCK, p, False, 0
        if state == 4:  # FREE: fall to the first grain below, or the floor
            n = cell_query(levels, z0, head, nxt, p[0], p[1], r, -1e300, p[2], buf)
            best = r
            for q in range(n):
                j = buf[q]
                skipped = False
                for s in range(k):
                    if cidx[s] == j:
                        skipped = True
                if skipped:
                    continue
                dx = min_image(positions[j, 0] - p[0], length)
                dy = min_image(positions[j, 1] - p[1], width)
                big_r = r + radii[j]
                rho2 = dx * dx + dy * dy
                if rho2 >= big_r * big_r:
                    continue
                zc = positions[j, 2] + math.sqrt(big_r * big_r - rho2)
                if zc <= p[2] + tol and zc > best:
                    best = zc
            p = (p[0], p[1], min(best, p[2]))
            if best == r:
                return _PLACED, p, True, 0
            continue
        if state == 2:  # ROLL1 over contact a, down its meridian
            xa = (cen[a, 0], cen[a, 1], cen[a, 2])
            u = unit(sub(p, xa))
            w = unit(add_scaled(gravity, -dot(gravity, u), u))
            phi_end = 0.5 * math.pi - math.acos(min(1.0, max(-1.0, u[2])))
            skip = cidx[a:a + 1]
            phi, floor_hit = _arc_event(xa, rsum[a], u, w, phi_end, r, p, skip, 1, positions, radii,
                                        length, width, levels, z0, head, nxt, buf)
            if phi == _NO_EVENT:
                phi = phi_end
            p = _on_arc(xa, rsum[a], u, w, phi)
            if floor_hit:
                return _PLACED, (p[0], p[1], r), True, 0
            continue
        # ROLL2 in the groove of contacts a and b
        xa = (cen[a, 0], cen[a, 1], cen[a, 2])
        xb = (cen[b, 0], cen[b, 1], cen[b, 2])
        xo, a_hat, xi, d12 = groove_frame(xa, xb, rsum[a], rsum[b])
        u = scale(1.0 / xi, sub(p, xo))
        w = cross(a_hat, u)
        if dot(gravity, w) < 0.0:
            w = scale(-1.0, w)
        phi_end = math.atan2(-w[2], -u[2]) % (2.0 * math.pi)
        skip = np.empty(2, dtype=np.int64)
        skip[0] = cidx[a]
        skip[1] = cidx[b]
        phi, floor_hit = _arc_event(xo, xi, u, w, phi_end, r, p, skip, 2, positions, radii,
                                    length, width, levels, z0, head, nxt, buf)
        fa = dot(gravity, a_hat)
        fu = dot(gravity, u)
        fw = dot(gravity, w)
        a1 = dot(sub(xo, xa), a_hat)
        a2 = d12 - a1
        loss = min(_first_root(a2 * fu, a2 * fw, -fa * xi, 1e-12),
                   _first_root(a1 * fu, a1 * fw, fa * xi, 1e-12))
        if loss < phi:
            phi = loss
            floor_hit = False
        if phi == _NO_EVENT:
            phi = phi_end
        p = _on_arc(xo, xi, u, w, phi)
        if floor_hit:
            return _PLACED, (p[0], p[1], r), True, 0
    return _TOO_MANY_EVENTS, p, False, 0


@njit(cache=True)
def deposit_kernel(diameters, draws, length, width, target_mobile_volume, levels, z0, head, nxt,
                   grain_class, positions, fixed, supports, tol_rel, overlap_rel):
    """Drop grains in the order of ``diameters`` until the mobile volume is reached.

    ``draws`` holds uniform random ``(x, y)`` pairs in [0, 1); a grain that
    cannot be placed (jammed, or an overlap the geometry could not avoid) is
    released again at the next draw, so the size distribution is not biased.
    Returns ``(n_placed, n_retries, n_draws_used)``; ``n_placed`` is negative
    when the draws ran out.
    """
    n_max = diameters.shape[0]
    radii = 0.5 * diameters
    buf = np.empty(n_max, dtype=np.int64)
    sup = np.empty(MAX_SUPPORTS, dtype=np.int64)
    mobile_volume = 0.0
    top = 0.0
    retries = 0
    i_draw = 0
    for g in range(n_max):
        if mobile_volume >= target_mobile_volume:
            return g, retries, i_draw
        r = radii[g]
        tol = tol_rel * r
        overlap_tol = overlap_rel * r
        while True:
            if i_draw >= draws.shape[0]:
                return -g, retries, i_draw
            x = draws[i_draw, 0] * length
            y = draws[i_draw, 1] * width
            i_draw += 1
            outcome, p, on_floor, ns = drop_grain(x, y, top + r + tol, r, positions, radii, length,
                                                  width, levels, z0, head, nxt, buf, tol,
                                                  overlap_tol, sup)
            if outcome == _PLACED:
                break
            retries += 1
        positions[g, 0] = p[0] % length
        positions[g, 1] = p[1] % width
        positions[g, 2] = p[2]
        fixed[g] = on_floor
        for s in range(MAX_SUPPORTS):
            supports[g, s] = sup[s] if s < ns else -1
        cell_insert(levels, z0, head, nxt, grain_class, positions, g)
        top = max(top, p[2] + r)
        if not on_floor:
            mobile_volume += math.pi / 6.0 * diameters[g] ** 3
    return n_max if mobile_volume >= target_mobile_volume else -n_max, retries, i_draw
