"""Contact geometry: pivot angles, the polar frame of eqs 35-44, the REST test."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from landlab_bedload_dns import pocket_friction_angle
from landlab_bedload_dns.contacts import (
    groove_frame,
    groove_normal_forces,
    groove_rotate,
    groove_tangential_force,
    quasi_static_motion,
    rest_test,
)
from landlab_bedload_dns.states import FREE, REST, ROLL1, ROLL2

from .conftest import pocket_scene


def kirchner(d_over_k, over_one):
    """Kirchner et al. (1990) eq 1: tan(phi) = c / sqrt((D/K)^2 + 2 D/K - 1/3)."""
    c = 2.0 / np.sqrt(3.0) if over_one else 1.0 / np.sqrt(3.0)
    return np.degrees(np.arctan(c / np.sqrt(d_over_k**2 + 2 * d_over_k - 1.0 / 3.0)))


def directions(centre, supports):
    """Tilt toward support 2 (over one sphere) and toward the saddle of supports 0 and 1."""
    over_one = supports[2] - centre
    saddle = 0.5 * (supports[0] + supports[1]) - centre
    over_one[2] = saddle[2] = 0.0
    return over_one, saddle


def test_equal_spheres_pivot_angles():
    c, d, s, sd = pocket_scene(1.0)
    over_one, saddle = directions(c, s)
    assert pocket_friction_angle(c, d, s, sd, direction=saddle) == pytest.approx(19.47, abs=0.05)
    assert pocket_friction_angle(c, d, s, sd, direction=over_one) == pytest.approx(35.26, abs=0.05)


@pytest.mark.parametrize("d_over_k", [0.2, 0.35, 0.5, 0.8, 1.5, 2.5, 4.0, 8.0])
def test_pivot_angle_closed_form(d_over_k):
    c, d, s, sd = pocket_scene(d_over_k)
    over_one, saddle = directions(c, s)
    assert pocket_friction_angle(c, d, s, sd, saddle) == pytest.approx(kirchner(d_over_k, False), abs=0.05)
    assert pocket_friction_angle(c, d, s, sd, over_one) == pytest.approx(kirchner(d_over_k, True), abs=0.05)


def random_pocket(rng):
    """A grain resting on three spheres of unequal sizes that touch it."""
    while True:
        ks = rng.uniform(0.5, 2.0, 3)
        base = np.array([[0.0, 0.0, 0.0], [1.6, 0.1, 0.2], [0.7, 1.4, -0.1]]) + rng.normal(0, 0.05, (3, 3))
        d = rng.uniform(0.7, 1.6)
        # centre at distance (d + k_i)/2 from each support: Newton from above
        x = base.mean(axis=0) + [0, 0, 1.0]
        for _ in range(50):
            r = np.linalg.norm(x - base, axis=1) - 0.5 * (d + ks)
            jac = (x - base) / np.linalg.norm(x - base, axis=1)[:, None]
            x = x - np.linalg.solve(jac, r)
        r = np.linalg.norm(x - base, axis=1) - 0.5 * (d + ks)
        if np.all(np.abs(r) < 1e-12) and x[2] > base[:, 2].max():
            return x, d, base, ks


def test_pocket_angle_invariances():
    rng = np.random.default_rng(3)
    for _ in range(10):
        c, d, s, sd = random_pocket(rng)
        direction = np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a), 0.0])
        ref = pocket_friction_angle(c, d, s, sd, direction)
        if not np.isfinite(ref):
            continue
        rot = Rotation.from_euler("z", rng.uniform(0, 2 * np.pi))
        assert pocket_friction_angle(rot.apply(c), d, rot.apply(s), sd, rot.apply(direction)) == \
            pytest.approx(ref, abs=1e-6)
        shift = rng.normal(0, 10, 3)
        assert pocket_friction_angle(c + shift, d, s + shift, sd, direction) == pytest.approx(ref, abs=1e-6)
        k = rng.uniform(1e-3, 1e3)
        assert pocket_friction_angle(k * c, k * d, k * s, k * sd, direction) == pytest.approx(ref, abs=1e-6)


def test_pocket_angle_matches_brute_force_tilt():
    """Scan the tilt in 0.01 degree steps with an independent non-negative least squares."""
    from scipy.optimize import nnls

    rng = np.random.default_rng(11)
    c, d, s, sd = random_pocket(rng)
    normals = (c - s) / np.linalg.norm(c - s, axis=1)[:, None]
    direction = np.array([1.0, 0.3, 0.0]) / np.hypot(1.0, 0.3)
    angle = pocket_friction_angle(c, d, s, sd, direction)
    scan = np.radians(np.arange(0.0, 90.0, 0.01))
    held = [nnls(normals.T, -np.array([np.sin(a) * direction[0], np.sin(a) * direction[1], -np.cos(a)]))[1]
            < 1e-9 for a in scan]
    first_fall = np.degrees(scan[np.argmin(held)])
    assert angle == pytest.approx(first_fall, abs=0.011)


def test_pocket_angle_errors():
    c, d, s, sd = pocket_scene(1.0)
    with pytest.raises(ValueError, match="support_centers"):
        pocket_friction_angle(c + [0, 0, 0.1], d, s, sd)
    with pytest.raises(ValueError, match="direction"):
        pocket_friction_angle(c, d, s, sd, direction=(0, 0, 1))
    with pytest.raises(ValueError, match="diameter"):
        pocket_friction_angle(c, -1.0, s, sd)
    with pytest.raises(ValueError, match="at least 3"):
        pocket_friction_angle(c, d, s[:2], sd[:2])


def random_groove(rng):
    x1 = tuple(rng.normal(0, 1, 3))
    x2 = tuple(np.array(x1) + rng.normal(0, 1, 3) * 0.6 + [1.0, 0, 0])
    d12 = np.linalg.norm(np.subtract(x2, x1))
    r1 = rng.uniform(0.6, 1.5) * d12
    r2 = rng.uniform(0.6, 1.5) * d12
    while r1 + r2 <= d12 * 1.05 or abs(r1 - r2) >= d12 * 0.95:
        r2 = rng.uniform(0.6, 1.5) * d12
    return x1, x2, r1, r2


def test_eqs_41_43_are_a_rodrigues_rotation():
    rng = np.random.default_rng(0)
    for _ in range(50):
        x1, x2, r1, r2 = random_groove(rng)
        xo, a_hat, xi, d12 = groove_frame(x1, x2, r1, r2)
        # independent construction of a point on the circle
        perp = np.cross(a_hat, rng.normal(0, 1, 3))
        p = np.array(xo) + xi * perp / np.linalg.norm(perp)
        theta = rng.uniform(-np.pi, np.pi)
        got = np.array(groove_rotate(tuple(p), xo, x1, x2, theta))
        want = Rotation.from_rotvec(theta * np.array(a_hat)).apply(p - xo) + xo
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * d12)
        assert np.linalg.norm(got - x1) == pytest.approx(r1, rel=1e-12)
        assert np.linalg.norm(got - x2) == pytest.approx(r2, rel=1e-12)


def test_eq_44_is_the_force_along_the_circle():
    rng = np.random.default_rng(1)
    for _ in range(20):
        x1, x2, r1, r2 = random_groove(rng)
        xo, a_hat, xi, _ = groove_frame(x1, x2, r1, r2)
        perp = np.cross(a_hat, rng.normal(0, 1, 3))
        p = np.array(xo) + xi * perp / np.linalg.norm(perp)
        f = rng.normal(0, 1, 3)
        eps = 1e-6
        tangent = (Rotation.from_rotvec(eps * np.array(a_hat)).apply(p - xo)
                   - Rotation.from_rotvec(-eps * np.array(a_hat)).apply(p - xo)) / (2 * eps * xi)
        ft = groove_tangential_force(tuple(p), xo, x1, x2, xi, tuple(f))
        assert ft == pytest.approx(f @ tangent, abs=1e-8)


def test_groove_normal_forces_symmetric_saddle():
    """Unit sphere on top of two touching unit spheres, weight W = 1 down: N = W / (2 cos b)."""
    x1, x2 = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)
    p = (0.5, 0.0, np.sqrt(0.75))
    n1, n2, f_theta, _ = groove_normal_forces(p, x1, x2, 1.0, 1.0, (0.0, 0.0, -1.0))
    cos_b = np.sqrt(0.75)
    assert n1 == pytest.approx(1 / (2 * cos_b), rel=1e-12)
    assert n2 == pytest.approx(1 / (2 * cos_b), rel=1e-12)
    assert f_theta == pytest.approx(0.0, abs=1e-15)


def test_groove_normal_forces_balance_in_plane_force():
    rng = np.random.default_rng(5)
    for _ in range(20):
        x1, x2, r1, r2 = random_groove(rng)
        xo, a_hat, xi, _ = groove_frame(x1, x2, r1, r2)
        perp = np.cross(a_hat, rng.normal(0, 1, 3))
        p = np.array(xo) + xi * perp / np.linalg.norm(perp)
        f = rng.normal(0, 1, 3)
        n1, n2, f_theta, t_hat = groove_normal_forces(tuple(p), x1, x2, r1, r2, tuple(f))
        u1 = (p - x1) / r1
        u2 = (p - x2) / r2
        np.testing.assert_allclose(n1 * u1 + n2 * u2 + f - f_theta * np.array(t_hat), 0.0, atol=1e-10)


def test_rest_test_three_equal_supports():
    c, d, s, _ = pocket_scene(1.0)
    normals = (c - s) / np.linalg.norm(c - s, axis=1)[:, None]
    forces = np.empty(3)
    assert rest_test(normals, 3, (0.0, 0.0, -2.0), forces)
    cos_b = np.sqrt(2.0 / 3.0)  # h / (D/2 + K/2) for D = K
    np.testing.assert_allclose(forces, 2.0 / (3 * cos_b), rtol=1e-12)
    assert not rest_test(normals, 3, (0.0, -1.0, -1.0), forces)   # 45 deg tilt > 19.47 deg


def test_rest_test_four_supports():
    """A unit sphere on four unit spheres in a square: the supports carry the weight."""
    a = 1.0 / np.sqrt(2.0)
    s = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    c = np.array([0.5, 0.5, a])
    normals = (c - s) / np.linalg.norm(c - s, axis=1)[:, None]
    forces = np.empty(4)
    assert rest_test(normals, 4, (0.0, 0.0, -1.0), forces)
    assert np.all(forces >= 0)
    np.testing.assert_allclose(forces @ normals, [0, 0, 1], atol=1e-12)
    assert not rest_test(normals, 4, (0.0, 0.0, 1.0), forces)


def test_quasi_static_motion_picks_each_state():
    forces = np.empty(4)
    g = (0.0, 0.0, -1.0)
    c, d, s, sd = pocket_scene(1.0)
    rs = 0.5 * (d + sd)
    assert quasi_static_motion(tuple(c), s, rs, 3, g, forces)[0] == REST
    # on top of one sphere, slightly off its apex: rolls over it
    one = np.array([[0.0, 0.0, 0.0]])
    p = (1e-3, 0.0, np.sqrt(1 - 1e-6))
    assert quasi_static_motion(p, one, np.ones(1), 1, g, forces)[:2] == (ROLL1, 0)
    # off-centre on two spheres: rolls in their groove
    two = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    y = 0.1
    p = (0.5, y, np.sqrt(0.75 - y * y))
    assert quasi_static_motion(p, two, np.ones(2), 2, g, forces) == (ROLL2, 0, 1)
    # pulled upward: flies off
    assert quasi_static_motion(tuple(c), s, rs, 3, (0.0, 0.0, 1.0), forces)[0] == FREE
