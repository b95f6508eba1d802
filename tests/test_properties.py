"""Property tests (hypothesis) of the pocket geometry: invariances, REST test against tilt test, pockets.

Examples are derandomized, so that CI sees the same cases on every run.

A grain is placed on three supports by trilateration (solved here, independently of the package):
the point at distance r + r_k from each support centre, on the upper side.
"""

import functools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from landlab_bedload_dns import GrainBed, pocket_friction_angle
from landlab_bedload_dns.contacts import rest_test
from landlab_bedload_dns.states import REST


def trilaterate(centres, distances):
    """Upper point at the given distances from three centres, or None."""
    p1, p2, p3 = centres
    ex = p2 - p1
    d = np.linalg.norm(ex)
    ex /= d
    i = ex @ (p3 - p1)
    ey = p3 - p1 - i * ex
    j = np.linalg.norm(ey)
    if j < 1e-9 * d:
        return None
    ey /= j
    ez = np.cross(ex, ey)
    r1, r2, r3 = distances
    x = (r1**2 - r2**2 + d**2) / (2 * d)
    y = (r1**2 - r3**2 + i**2 + j**2) / (2 * j) - i * x / j
    z2 = r1**2 - x**2 - y**2
    if z2 <= 0:
        return None
    p = p1 + x * ex + y * ey
    sol = [p + math.sqrt(z2) * ez, p - math.sqrt(z2) * ez]
    return max(sol, key=lambda q: q[2])


def inside_triangle(point, tri):
    """Is the horizontal projection of ``point`` inside that of the triangle ``tri``?"""
    a, b, c = (t[:2] for t in tri)
    p = point[:2]

    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    cross = [cross(b - a, p - a), cross(c - b, p - b), cross(a - c, p - c)]
    return all(v > 0 for v in cross) or all(v < 0 for v in cross)


coordinate = st.floats(-0.6, 0.6, allow_nan=False)
size = st.floats(0.5, 2.0, allow_nan=False)


@st.composite
def pockets(draw):
    """A grain resting on three supports below it, spread around it (stable under vertical gravity)."""
    d = draw(size)
    base = draw(st.floats(0.0, 2 * math.pi))
    supports, sd = [], []
    for k in range(3):
        polar = math.radians(draw(st.floats(15.0, 70.0)))
        azimuth = base + 2 * math.pi * k / 3 + math.radians(draw(st.floats(-35.0, 35.0)))
        dk = draw(size)
        n = np.array([math.sin(polar) * math.cos(azimuth), math.sin(polar) * math.sin(azimuth), math.cos(polar)])
        supports.append(-0.5 * (d + dk) * n)
        sd.append(dk)
    supports, sd = np.array(supports), np.array(sd)
    for a in range(3):
        for b in range(a + 1, 3):
            assume(np.linalg.norm(supports[a] - supports[b]) > 0.5 * (sd[a] + sd[b]))
    centre = np.zeros(3)
    assume(inside_triangle(centre, supports))
    return centre, d, supports, sd


def rotation_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@settings(max_examples=60, deadline=None, derandomize=True)
@given(pockets(), st.floats(0.0, 2 * math.pi), st.floats(0.0, 2 * math.pi),
       st.tuples(coordinate, coordinate, coordinate), st.floats(0.01, 100.0))
def test_pocket_angle_invariant_under_rotation_translation_scaling(pocket, heading, turn, shift, scale):
    centre, d, supports, sd = pocket
    direction = (math.cos(heading), math.sin(heading), 0.0)
    angle = pocket_friction_angle(centre, d, supports, sd, direction=direction)
    assert 0.0 < angle <= 90.0
    rot = rotation_z(turn)
    rotated = pocket_friction_angle(rot @ centre, d, supports @ rot.T, sd, direction=rot @ np.array(direction))
    moved = pocket_friction_angle(centre + shift, d, supports + np.array(shift), sd, direction=direction)
    scaled = pocket_friction_angle(scale * centre, scale * d, scale * supports, scale * sd, direction=direction)
    # round-off only (the tilt angle is solved exactly): 1e-6 degrees
    assert rotated == pytest.approx(angle, abs=1e-6)
    assert moved == pytest.approx(angle, abs=1e-6)
    assert scaled == pytest.approx(angle, abs=1e-6)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(pockets(), st.floats(0.0, 2 * math.pi), st.floats(0.05, 5.0))
def test_rest_test_agrees_with_tilt_test(pocket, heading, margin):
    """Gravity tilted by less than the pocket angle is held; by more, it is not."""
    centre, d, supports, sd = pocket
    dx, dy = math.cos(heading), math.sin(heading)
    angle = pocket_friction_angle(centre, d, supports, sd, direction=(dx, dy, 0.0))
    normals = (centre - supports) / np.linalg.norm(centre - supports, axis=1)[:, None]
    forces = np.zeros(3)
    for tilt, held in ((angle - margin, True), (angle + margin, False)):
        if not 0.0 <= tilt <= 90.0:
            continue
        a = math.radians(tilt)
        g = (math.sin(a) * dx, math.sin(a) * dy, -math.cos(a))
        assert rest_test(normals, 3, g, forces) == held, (tilt, angle)


@functools.lru_cache(maxsize=None)
def deposited(seed):
    return GrainBed.deposit(length=0.04, width=0.04, d50=0.005, sigma_phi=0.5, layers=1, seed=seed)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(0, 2), st.data())
def test_a_grain_placed_in_a_random_valid_pocket_is_at_rest(seed, data):
    """An exposed grain nothing rests on is replaced by one of another size in a pocket of its supports."""
    bed = deposited(seed)
    pos, diam = bed.positions, bed.diameters
    carrying = set(bed.supports[bed.supports >= 0].tolist())
    free = [i for i in np.nonzero(bed.state == REST)[0] if i not in carrying]
    i = data.draw(st.sampled_from(free))
    sup = [k for k in bed.supports[i] if k >= 0]
    trio = data.draw(st.lists(st.sampled_from(sup), min_size=3, max_size=3, unique=True))
    offsets = pos[trio] - pos[i]
    offsets[:, 0] -= bed.length * np.round(offsets[:, 0] / bed.length)
    offsets[:, 1] -= bed.width * np.round(offsets[:, 1] / bed.width)
    centres = pos[i] + offsets
    d = diam[i] * data.draw(st.floats(0.7, 1.4))
    assume(4.0 * d <= min(bed.length, bed.width))              # a grain the periodic box can hold
    centre = trilaterate(centres, 0.5 * (d + diam[trio]))
    assume(centre is not None and centre[2] > centres[:, 2].max() and inside_triangle(centre, centres))
    others = np.delete(np.arange(bed.n_grains), i)
    rel = pos[others] - centre
    rel[:, 0] -= bed.length * np.round(rel[:, 0] / bed.length)
    rel[:, 1] -= bed.width * np.round(rel[:, 1] / bed.width)
    gaps = np.linalg.norm(rel, axis=1) - 0.5 * (d + diam[others])
    gaps[np.isin(others, trio)] = np.inf
    assume(gaps.min() > 1e-3 * bed.d50)                       # nothing else in the way
    new = GrainBed.from_arrays(np.vstack([pos[others], centre]), np.append(diam[others], d),
                               np.append(bed.fixed[others], False), bed.length, bed.width, d50=bed.d50)
    assert new.state[-1] == REST
    np.testing.assert_array_equal(new.state[:-1][bed.state[others] == REST], REST)
