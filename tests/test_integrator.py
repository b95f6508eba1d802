"""Single-grain physics of the integrator against independent solutions."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.collisions import choose_moving_motion
from landlab_bedload_dns.layout import (G_INERT, G_MASS, G_R, G_SPIN, HELD, N_GCONST, N_TRAJ, N_TRAJ_I, T_STATIC,
                                        TI_STAMP)
from landlab_bedload_dns.motion import translational_mass
from landlab_bedload_dns.paths import rolls_on_moving
from landlab_bedload_dns.spin import rolling_spin, spun_velocity
from landlab_bedload_dns.states import FREE, REST, ROLL1, ROLL2

RHO_S, RHO, NU, G = 2650.0, 1000.0, 1.0e-6, 9.81
R = RHO_S / RHO - 1.0


def single_grain(d, z, box=None):
    box = box or 10 * d
    return GrainBed.from_arrays([[0.5 * box, 0.5 * box, z]], [d], [False], box, box)


@pytest.mark.parametrize("d", [0.001, 0.005, 0.02])
def test_terminal_settling_velocity(d):
    """w**2 = 4/3 R g D / C_D(w D / nu), C_D = 0.44 + 24.4 / Re (Dallavalle)."""
    w = brentq(lambda w: w**2 - 4.0 / 3.0 * R * G * d / (0.44 + 24.4 / (w * d / NU)), 1e-6, 10.0)
    res = Patch(single_grain(d, 50.0), dt=1e-3).run(duration=2.0)
    assert res.bed.state[0] == FREE
    assert -res.bed.velocities[0, 2] == pytest.approx(w, rel=0.005)


def on_top_of_sphere(offset):
    d = 0.005
    base = [0.05, 0.05, 0.0025]
    top = [0.05 + offset * d, 0.05, 0.0025 + np.sqrt(d**2 - (offset * d) ** 2)]
    return GrainBed.from_arrays([base, top], [d, d], [True, False], 0.1, 0.1)


def leaving_angle(res):
    """cos(theta) of the centre line when the grain leaves the sphere (ROLL1 -> FREE)."""
    ev = res.events
    leave = ev[(ev[:, 2] == ROLL1) & (ev[:, 3] == FREE)][0]
    dz = leave[6] - 0.0025
    return dz / 0.005


@pytest.mark.parametrize("mode, cos_theta", [("slide", 2.0 / 3.0), ("roll", 10.0 / 17.0)])
def test_leaving_a_sphere_gravity_only(mode, cos_theta):
    """Energy and the normal force give cos(theta) = 2k / (1 + 2k), k = m / M_t: 2/3 sliding, 10/17 rolling."""
    bed = on_top_of_sphere(1e-4)
    assert bed.state[1] == ROLL1
    res = Patch(bed, drag=False, added_mass_coefficient=0.0, mode=mode, dt=1e-3).run(duration=0.5)
    got = np.degrees(np.arccos(leaving_angle(res)))
    assert got == pytest.approx(np.degrees(np.arccos(cos_theta)), abs=0.2)


def test_leaving_a_sphere_with_added_mass():
    """With added mass m_a the normal force uses m + m_a and the tangential inertia m + m_a + I/r**2."""
    m = RHO_S
    ma = 0.5 * RHO
    k = (m + ma) / (m + ma + 0.4 * m)
    bed = on_top_of_sphere(1e-4)
    res = Patch(bed, drag=False, dt=1e-3).run(duration=0.5)
    got = np.degrees(np.arccos(leaving_angle(res)))
    assert got == pytest.approx(np.degrees(np.arccos(2 * k / (1 + 2 * k))), abs=0.2)


G_BUOYANT = G * (RHO_S - RHO) / RHO_S      # the weight per unit mass of a grain in water (no added mass)


def test_free_grain_keeps_the_spin_it_leaves_a_sphere_with():
    """``track_spin``: rolling without slip off a fixed sphere, the grain leaves at cos(theta) = 10/17 with
    |v|**2 = g' R cos(theta) and spin n x v / r, |w| = |v| / r about +y; in flight nothing turns it."""
    opts = dict(drag=False, added_mass_coefficient=0.0, dt=1e-4, track_spin=True)
    first = Patch(on_top_of_sphere(1e-4), **opts).run(duration=0.5)
    ev = first.events
    t_leave = ev[(ev[:, 2] == ROLL1) & (ev[:, 3] == FREE)][0, 0]
    patch = Patch(on_top_of_sphere(1e-4), **opts)
    res = patch.run(duration=round(t_leave + 5e-3, 4))        # 5 ms into the flight
    assert res.bed.state[1] == FREE
    cos_theta = leaving_angle(res)
    speed = np.sqrt(G_BUOYANT * 0.005 * cos_theta)
    np.testing.assert_allclose(patch.spins()[1], [0.0, speed / 0.0025, 0.0], rtol=0, atol=1e-4 * speed / 0.0025)


@pytest.mark.parametrize("track_spin", [False, True])
def test_landing_keeps_angular_momentum_about_the_contact_point(track_spin):
    """A grain spinning at 110 rad/s about +y falls 0.3 mm onto a fixed sphere, 30 deg off its top, without
    rebound (St = 77), then rolls off it.

    Landing, the contact impulse acts at the contact point, so the angular
    momentum about it, I w + m (r n) x v, is kept: the speed v' it rolls on
    with follows.  Without ``track_spin`` no free grain spins (w = 0 in the
    same balance: v' = m v_t / (m + I / r**2)).  Energy and the normal force
    on the sphere then give where it leaves: cos(theta) = (M v'**2 / (W R) +
    2 cos(alpha)) / (M / m + 2), M = 7/5 m.
    """
    d, r, big_r, alpha, h, spin = 0.005, 0.0025, 0.005, np.radians(30.0), 3e-4, 110.0
    base = np.array([0.05, 0.05, 0.0025])
    n = np.array([np.sin(alpha), 0.0, np.cos(alpha)])
    start = base + big_r * n + [0.0, 0.0, h]
    bed = GrainBed.from_arrays([base, start], [d, d], [True, False], 0.1, 0.1)
    patch = Patch(bed, drag=False, added_mass_coefficient=0.0, dt=1e-4, track_spin=track_spin)
    patch._gconst[1, G_SPIN + 1] = spin
    res = patch.run(duration=0.2)
    ev = res.events
    land = ev[(ev[:, 2] == FREE) & (ev[:, 3] == ROLL1)][0]
    np.testing.assert_allclose(land[4:7], base + big_r * n, rtol=0, atol=1e-9)
    v = np.array([0.0, 0.0, -np.sqrt(2.0 * G_BUOYANT * h)])
    m, inertia = 1.0, 0.4 * r * r           # per unit mass
    w = np.array([0.0, spin if track_spin else 0.0, 0.0])
    t_hat = np.array([np.cos(alpha), 0.0, -np.sin(alpha)])
    # after: v' t_hat and w' = n x v' t_hat / r; both sides' angular momentum about the contact point, along y
    l_before = (inertia * w + m * np.cross(r * n, v))[1]
    l_per_speed = (inertia * np.cross(n, t_hat) / r + m * np.cross(r * n, t_hat))[1]
    v_after = l_before / l_per_speed
    big_m = 1.4
    cos_theta = (big_m * v_after**2 / (G_BUOYANT * big_r) + 2.0 * np.cos(alpha)) / (big_m + 2.0)
    got = np.degrees(np.arccos(leaving_angle(res)))
    assert got == pytest.approx(np.degrees(np.arccos(cos_theta)), abs=0.2)
    if track_spin:
        # the spin moves the leaving point by about 9 degrees from a spinless landing's
        cos_plain = (big_m * (v[2] * np.sin(alpha) / big_m) ** 2 / (G_BUOYANT * big_r) + 2.0 * np.cos(alpha)) / 3.4
        assert abs(np.degrees(np.arccos(cos_plain)) - got) > 5.0


def test_landing_in_a_groove_keeps_angular_momentum_about_the_contact_line():
    """``track_spin``: a grain spinning at 110 rad/s about -y falls 0.2 mm straight onto the crest of the
    groove of two fixed spheres along y (St = 63 at each contact: no rebound), meeting both at once.

    The contact impulses act at the two contact points, so the angular
    momentum about the line through them is kept: before, I w (the fall is
    along the line from it to the centre); after, rolling along x at V with
    the spin that turns the grain without slip on both, I V / d + m d V (d the
    centre's distance from the line).  At the crest gravity has no pull along
    the groove, so the next step's velocity is V.
    """
    d, r, h, spin = 0.005, 0.0025, 2e-4, -110.0
    a, b = np.array([0.05, 0.05, 0.0025]), np.array([0.05, 0.055, 0.0025])
    crest = np.array([0.05, 0.0525, 0.0025 + np.sqrt(d**2 - (d / 2) ** 2)])
    bed = GrainBed.from_arrays([a, b, crest + [0.0, 0.0, h]], [d, d, d], [True, True, False], 0.1, 0.1)
    patch = Patch(bed, drag=False, added_mass_coefficient=0.0, dt=1e-5, track_spin=True)
    patch._gconst[2, G_SPIN + 1] = spin
    res = patch.run(duration=0.012, record_every=1)
    ev = res.events
    land = ev[(ev[:, 1] == 2) & (ev[:, 2] == FREE)][0]
    assert land[3] == ROLL2
    np.testing.assert_allclose(land[4:7], crest, rtol=0, atol=1e-9)
    after = int(np.searchsorted(res.records["time"], land[0])) + 1
    v = res.records["velocity"][after][2]
    m, inertia = 1.0, 0.4 * r * r            # per unit mass
    n1, n2 = (crest - a) / d, (crest - b) / d
    q = crest - r * 0.5 * (n1 + n2)          # the point of the contact line nearest the centre
    dist = np.linalg.norm(crest - q)
    axis = (n1 - n2) / np.linalg.norm(n1 - n2)
    fall = np.array([0.0, 0.0, -np.sqrt(2.0 * G_BUOYANT * h)])
    l_before = (inertia * np.array([0.0, spin, 0.0]) + m * np.cross(crest - q, fall)) @ axis
    # after: v' = V x, and the spin that rolls the grain along x without slip on both contacts, as on a
    # line the distance d below its centre: w' = (V / d) z x x
    w_per_speed = np.cross([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]) / dist
    l_per_speed = (inertia * w_per_speed + m * np.cross(crest - q, [1.0, 0.0, 0.0])) @ axis
    speed = l_before / l_per_speed
    assert abs(speed) > 0.05
    # one step later the grain has turned a little way round the groove (|v_z| / |v| about V dt / xi)
    assert np.linalg.norm(v) == pytest.approx(abs(speed), rel=1e-4)
    assert v[0] == pytest.approx(speed, rel=1e-3) and abs(v[1]) < 1e-12


def test_rolling_spin_rolls_without_slip_and_a_landing_makes_no_energy():
    """In a groove the spin ``rolling_spin`` gives turns the grain without slip at both contacts
    (v = r w x n_k); going on in the groove, or on either support alone, with that spin changes nothing; and
    entering the groove or rolling on one support with any spin leaves no more kinetic energy,
    translational and rotational, than there was."""
    d = np.array([0.005, 0.006, 0.004])
    pos = np.array([[0.05, 0.05, 0.0025], [0.05, 0.0555, 0.003], [0.0, 0.0, 0.0]])
    # a point touching both supports: on their groove's circle
    c1, c2 = pos[0], pos[1]
    r = 0.5 * d[2]
    r1, r2 = 0.5 * (d[0] + d[2]), 0.5 * (d[1] + d[2])
    axis = (c2 - c1) / np.linalg.norm(c2 - c1)
    dist = np.linalg.norm(c2 - c1)
    s1 = (dist**2 + r1**2 - r2**2) / (2 * dist)
    xi = np.sqrt(r1**2 - s1**2)
    radial = np.array([0.3, 0.0, 1.0])
    radial -= (radial @ axis) * axis
    radial /= np.linalg.norm(radial)
    pos[2] = c1 + s1 * axis + xi * radial
    t_hat = np.cross(axis, radial)
    g = np.zeros((3, N_GCONST))
    mass = RHO_S * np.pi / 6 * d**3
    g[:, G_R], g[:, G_MASS], g[:, G_INERT] = 0.5 * d, mass, 0.4 * mass
    x = tuple(pos[2])
    v = tuple(0.07 * t_hat)
    w = np.array(rolling_spin(2, ROLL2, x, v, 0, 1, pos, g, 1.0, 1.0))
    for c in (c1, c2):
        n = (pos[2] - c) / np.linalg.norm(pos[2] - c)
        np.testing.assert_allclose(r * np.cross(w, n), v, rtol=0, atol=1e-12)
    g[2, G_SPIN:G_SPIN + 3] = w
    for st, ca, cb in ((ROLL2, 0, 1), (ROLL1, 0, -1), (ROLL1, 1, -1)):
        np.testing.assert_allclose(spun_velocity(2, st, x, v, ca, cb, pos, g, 1.0, 1.0), v, rtol=0, atol=1e-14)
    rng = np.random.default_rng(4)
    m2, i2 = mass[2], 0.4 * mass[2] * r * r
    for _ in range(20):
        w = rng.normal(0.0, 50.0, 3)
        g[2, G_SPIN:G_SPIN + 3] = w
        u = rng.normal(0.0, 0.1) * t_hat
        before = 0.5 * m2 * u @ u + 0.5 * i2 * w @ w
        for st, ca, cb in ((ROLL2, 0, 1), (ROLL1, 0, -1)):
            after_v = np.array(spun_velocity(2, st, x, tuple(u), ca, cb, pos, g, 1.0, 1.0))
            after_w = np.array(rolling_spin(2, st, x, tuple(after_v), ca, cb, pos, g, 1.0, 1.0))
            assert 0.5 * m2 * after_v @ after_v + 0.5 * i2 * after_w @ after_w <= before * (1 + 1e-12)


def groove_scene(slope):
    """Two fixed 5 mm spheres along y; a third on top of their groove, just past the crest."""
    d = 0.005
    a = [0.05, 0.05, 0.0025]
    b = [0.05, 0.05 + d, 0.0025]
    xi = np.sqrt(d**2 - (d / 2) ** 2)
    th0 = 0.01
    top = [0.05 + xi * np.sin(th0), 0.05 + d / 2, 0.0025 + xi * np.cos(th0)]
    bed = GrainBed.from_arrays([a, b, top], [d, d, d], [True, True, False], 0.1, 0.1)
    return bed, xi, th0


def groove_reference(t, xi, th0, slope, mass_factor):
    """theta'' = W sin(theta + beta) / (M_g xi): the same one-degree-of-freedom equation, solved to 1e-12."""
    W = (RHO_S - RHO) * G
    M = mass_factor

    def rhs(_, y):
        return [y[1], W * np.sin(y[0] + slope) / (M * xi)]

    sol = solve_ivp(rhs, (0, t[-1]), [th0, 0.0], t_eval=t, rtol=1e-12, atol=1e-14, method="DOP853")
    return sol.y[0]


def groove_error(dt, slope=0.05):
    bed, xi, th0 = groove_scene(slope)
    patch = Patch(bed, drag=False, dt=dt, bed_slope_angle=slope)
    n_rec = int(round(0.05 / dt))
    res = patch.run(duration=0.05, record_every=1)
    pos = np.array(res.records["position"])[:, 2]
    states = np.array(res.records["state"])[:, 2]
    t = np.array(res.records["time"])
    keep = states == ROLL2
    theta = np.arctan2(pos[keep, 0] - 0.05, pos[keep, 2] - 0.0025)
    # M_g = m + m_a + I / (r cos(gamma/2))**2 per unit volume; gamma = 60 degrees between the normals
    m, ma = RHO_S, 0.5 * RHO
    mass = m + ma + 0.4 * m / np.cos(np.radians(30.0)) ** 2
    ref = groove_reference(t[keep], xi, th0, slope, mass)
    assert keep.sum() > 0.5 * n_rec
    return np.max(np.abs(theta - ref)) * xi


def test_rolling_in_a_groove_against_solve_ivp():
    e1 = groove_error(1e-3)
    e2 = groove_error(5e-4)
    print(f"groove rolling: max error {e1 / 0.005:.3g} D at dt = 1 ms, {e2 / 0.005:.3g} D at 0.5 ms, "
          f"observed order {np.log2(e1 / e2):.2f}")
    assert e1 < 1e-3 * 0.005
    assert e2 < e1


def falling_onto_sphere(speed, restitution=None):
    d = 0.005
    base = [0.05, 0.05, 0.0025]
    top = [0.05, 0.05, 0.0025 + d + 1e-4]
    bed = GrainBed.from_arrays([base, top], [d, d], [True, False], 0.1, 0.1)
    bed.velocities[1] = [0.0, 0.0, -speed]
    opts = dict(drag=False, g=0.0, dt=1e-4)
    if restitution:
        opts.update(restitution="constant", restitution_constant=restitution)
    res = Patch(bed, **opts).run(duration=0.02)
    return res


def stokes(v, d=0.005):
    return RHO_S / RHO * v * d / (9 * NU)


@pytest.mark.parametrize("speed", [0.03, 0.07])
def test_no_rebound_at_or_below_critical_stokes(speed):
    assert stokes(speed) <= 105
    res = falling_onto_sphere(speed)
    assert res.diagnostics["stick_stationary"] == 1 and res.diagnostics["rebound_stationary"] == 0
    assert res.bed.velocities[1, 2] == pytest.approx(0.0, abs=1e-12)
    assert res.bed.state[1] == ROLL1


@pytest.mark.parametrize("speed", [0.1, 0.5, 2.0])
def test_rebound_restitution_above_critical_stokes(speed):
    st = stokes(speed)
    e = 0.8 * (1 - 105 / st)
    res = falling_onto_sphere(speed)
    assert res.diagnostics["rebound_stationary"] == 1
    assert res.bed.velocities[1, 2] == pytest.approx(e * speed, rel=1e-9)


@pytest.mark.parametrize("moving_contacts", ["wait", "paths"])
def test_head_on_collision_conserves_momentum(moving_contacts):
    d1, d2 = 0.005, 0.008
    bed = GrainBed.from_arrays([[0.03, 0.05, 0.05], [0.05, 0.05, 0.05]], [d1, d2], [False, False], 0.1, 0.1)
    bed.velocities[0] = [0.3, 0.0, 0.0]
    bed.velocities[1] = [-0.2, 0.0, 0.0]
    patch = Patch(bed, drag=False, g=0.0, dt=1e-4, moving_contacts=moving_contacts)
    # inertia of a free grain: (rho_s + C_m rho) V
    mass = (RHO_S + 0.5 * RHO) * np.pi / 6 * np.array([d1, d2]) ** 3
    p0 = mass @ bed.velocities
    res = patch.run(duration=0.05)
    assert res.diagnostics["rebound_moving"] == 1
    p1 = mass @ res.bed.velocities
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * np.abs(p0).max())
    # restitution from the Stokes number of the relative normal speed, harmonic mean diameter
    st = stokes(0.5, 2 * d1 * d2 / (d1 + d2))
    e = 0.8 * (1 - 105 / st)
    rel = res.bed.velocities[1, 0] - res.bed.velocities[0, 0]
    assert rel == pytest.approx(e * 0.5, rel=1e-9)


def oblique_impact(v0, x0, centre, r_sum):
    """Unit normal at first contact of a straight path ``x0 + v0 t`` with a sphere of radius ``r_sum``."""
    d = x0 - centre
    a, b, c = v0 @ v0, 2 * v0 @ d, d @ d - r_sum**2
    t = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    return (x0 + v0 * t - centre) / r_sum


def expected_friction_rebound(v0, n, d, mu):
    """Velocity after rebound off a fixed sphere: restitution along ``n``, then Coulomb friction on the slip.

    Free spin, ``I = 2/5 m r**2``; translational inertia with added mass ``m (1 + 0.5 rho / rho_s)``.
    """
    vn = -v0 @ n
    e = 0.8 * (1 - 105 / stokes(vn, d))
    v = v0 + (1 + e) * vn * n
    u_t = v - (v @ n) * n
    slip = np.linalg.norm(u_t)
    m_t = 1 + 0.5 * RHO / RHO_S         # per unit grain mass
    dv = min(slip / (1 + m_t / 0.4), mu * (1 + e) * vn)
    return v - dv * u_t / slip


@pytest.mark.parametrize("mu", [0.0, 0.1, 0.5])    # none, Coulomb-limited, slip stopped
def test_oblique_rebound_off_a_fixed_sphere_with_impact_friction(mu):
    d = 0.005
    centre = np.array([0.05, 0.05, 0.0025])
    x0 = centre + np.array([-0.00374, 0.0, 0.01193])      # meets it 44 deg off the line of centres
    v0 = np.array([0.2, 0.0, -0.3])
    bed = GrainBed.from_arrays([centre, x0], [d, d], [True, False], 0.1, 0.1)
    bed.velocities[1] = v0
    res = Patch(bed, drag=False, g=0.0, dt=1e-4, impact_friction=mu).run(duration=0.05)
    assert res.diagnostics["rebound_stationary"] == 1
    n = oblique_impact(v0, x0, centre, d)
    expected = expected_friction_rebound(v0, n, d, mu)
    np.testing.assert_allclose(res.bed.velocities[1], expected, rtol=0, atol=1e-9 * np.linalg.norm(v0))
    if mu == 0.1:       # the Coulomb bound acts, not the stop of the slip
        assert np.linalg.norm(expected - expected_friction_rebound(v0, n, d, 1.0)) > 1e-3


def test_oblique_collision_of_free_grains_with_impact_friction_conserves_momentum():
    d1, d2 = 0.005, 0.008
    bed = GrainBed.from_arrays([[0.03, 0.05, 0.05], [0.05, 0.052, 0.05]], [d1, d2], [False, False], 0.1, 0.1)
    bed.velocities[0] = [0.4, 0.0, 0.0]
    bed.velocities[1] = [-0.2, 0.0, 0.0]
    mass = (RHO_S + 0.5 * RHO) * np.pi / 6 * np.array([d1, d2]) ** 3
    inert = 0.4 * RHO_S * np.pi / 6 * np.array([d1, d2]) ** 3         # I / r**2
    p0 = mass @ bed.velocities
    res = Patch(bed, drag=False, g=0.0, dt=1e-4, impact_friction=0.5).run(duration=0.05)
    assert res.diagnostics["rebound_moving"] == 1
    v = res.bed.velocities
    np.testing.assert_allclose(mass @ v, p0, rtol=0, atol=1e-12 * np.abs(p0).max())
    # the relative velocity at contact, from the straight-line geometry: normal part by restitution,
    # tangential part reduced by the impulse that stops the slip or by mu times the normal impulse
    u0 = bed.velocities[0] - bed.velocities[1]
    n = -oblique_impact(u0, bed.positions[0] - bed.positions[1], np.zeros(3), 0.5 * (d1 + d2))
    vn = u0 @ n
    e = 0.8 * (1 - 105 / stokes(vn, 2 * d1 * d2 / (d1 + d2)))
    m_red = 1 / (1 / mass[0] + 1 / mass[1])
    j_n = (1 + e) * vn * m_red
    u_t = u0 - vn * n
    slip = np.linalg.norm(u_t)
    j_t = min(slip / ((1 / mass).sum() + (1 / inert).sum()), 0.5 * j_n)
    u1 = v[0] - v[1]
    assert u1 @ n == pytest.approx(-e * vn, rel=1e-9)
    np.testing.assert_allclose(u1 - (u1 @ n) * n, u_t * (1 - j_t * (1 / mass).sum() / slip), rtol=0,
                               atol=1e-9 * slip)


def test_deposited_bed_stays_at_rest_without_flow():
    bed = GrainBed.deposit(length=0.1, width=0.05, d50=0.005, sigma_phi=0.5, layers=2, seed=5)
    patch = Patch(bed, dt=1e-3)
    res = patch.run(duration=10.0)   # 1e4 steps
    assert res.flux_series.size == 10000
    np.testing.assert_array_equal(res.bed.positions, bed.positions)
    np.testing.assert_array_equal(res.bed.state, bed.state)
    assert sum(sum(row.values()) for row in res.diagnostics["transitions"].values()) == 0
    assert res.diagnostics["rest_retests"] == int((bed.state == REST).sum())   # each tested once, at the start


def cloud_over_bed(n_cloud, seed=0, length=0.1, width=0.1, spacing=1.2):
    """A loose cloud of ``n_cloud`` mixed grains, on a lattice ``spacing`` D_max apart, above a deposited bed."""
    bed = GrainBed.deposit(length=length, width=width, d50=0.005, sigma_phi=0.5, layers=2, seed=seed)
    rng = np.random.default_rng(seed)
    d = rng.choice(bed.diameters, n_cloud)
    step = spacing * bed.diameters.max()
    nx, ny = int(bed.length // step), int(bed.width // step)
    k = np.arange(n_cloud)
    top = (bed.positions[:, 2] + bed.radii).max() + step
    pts = np.c_[(k % nx + 0.5) * step, (k // nx % ny + 0.5) * step, top + (k // (nx * ny)) * step]
    pts[:, :2] += rng.uniform(-0.02, 0.02, (n_cloud, 2)) * step
    pos = np.vstack([bed.positions, pts])
    diam = np.concatenate([bed.diameters, d])
    fixed = np.concatenate([bed.fixed, np.zeros(n_cloud, bool)])
    return GrainBed.from_arrays(pos, diam, fixed, bed.length, bed.width), bed.n_grains


def kinetic_potential_energy(res, patch_bed):
    """Sum of 1/2 M_eff v**2 + W z over mobile grains at each record (M_eff of each state)."""
    vol = np.pi / 6 * patch_bed.diameters**3
    m, ma = RHO_S * vol, 0.5 * RHO * vol
    inertia = 0.4 * m
    w = (RHO_S - RHO) * G * vol
    out = []
    for pos, vel, st, con in zip(*(res.records[k] for k in ("position", "velocity", "state", "contacts"))):
        meff = m + ma
        meff = np.where(st == ROLL1, m + ma + inertia, meff)
        groove = np.nonzero(st == ROLL2)[0]
        for i in groove:
            n = []
            for j in con[i]:
                dd = pos[i] - pos[j]
                dd[:2] -= np.array([patch_bed.length, patch_bed.width]) * np.round(dd[:2] / [patch_bed.length,
                                                                                             patch_bed.width])
                n.append(dd / np.linalg.norm(dd))
            cos_half = np.sqrt(0.5 * (1 + n[0] @ n[1]))
            meff[i] = m[i] + ma[i] + inertia[i] / cos_half**2
        mobile = ~patch_bed.fixed
        ke = 0.5 * meff * (vel**2).sum(axis=1)
        out.append(np.sum((ke + w * pos[:, 2])[mobile]))
    return np.array(out)


@pytest.mark.parametrize("moving_contacts, substep_rates, n_cloud", [
    ("wait", "shared", 40), ("paths", "shared", 40), ("paths", "shared", 400), ("paths", "two_rate", 400),
    ("paths", "multi_rate", 400)])
def test_energy_never_increases_without_flow(moving_contacts, substep_rates, n_cloud):
    """Still water, ``track_spin=False``: drag, inelastic impacts and spin-up only take energy out.

    Kinetic energy uses each state's inertia (m + m_a free; plus the rolling
    inertia on supports).  A grain that leaves its support keeps spinning, but its
    spin is not tracked, so that energy leaves the books: a decrease too (the
    default tracks it: the next test counts it).
    The 400-grain cloud piles up on the bed, where moving grains meet partners
    that hold still, pressed where they stand (a rolling grain that met one
    nearly square to the only motion its supports allow once gained 1.3 % of
    the energy released, before such partners were met as stationary grains).
    """
    bed, n_bed = cloud_over_bed(n_cloud, seed=1)
    patch = Patch(bed, dt=5e-4, moving_contacts=moving_contacts, substep_rates=substep_rates, track_spin=False)
    res = patch.run(duration=0.3, record_every=1)
    e = kinetic_potential_energy(res, patch.bed)
    scale = np.ptp(e)
    assert scale > 0
    rises = np.diff(e)
    print(f"largest rise {rises.max() / scale:.2e} of the energy released")
    assert rises.max() <= 1e-6 * scale


def test_energy_never_increases_without_flow_with_tracked_spin():
    """``track_spin``: the same books with the spin a free grain keeps, 1/2 I |w|**2, counted.

    Landings keep the angular momentum about the contact point, so a landing
    can turn spin into speed; with the spin counted nothing makes energy.
    One step at a time, to read the kept spins after each.
    """
    bed, n_bed = cloud_over_bed(400, seed=1)
    patch = Patch(bed, dt=5e-4, track_spin=True)
    inertia = 0.4 * RHO_S * np.pi / 6 * patch.bed.diameters**3 * (0.5 * patch.bed.diameters) ** 2
    e = []
    spun = 0.0
    for _ in range(600):
        res = patch.run(duration=5e-4, record_every=1)
        spin = patch.spins()
        free = res.records["state"][-1] == FREE
        e.append(kinetic_potential_energy(res, patch.bed)[-1] + 0.5 * np.sum(inertia[free] * (spin[free] ** 2).sum(1)))
        spun = max(spun, float(np.abs(spin[free]).max(initial=0.0)))
    e = np.array(e)
    assert spun > 100.0        # rad/s: free grains flew with the spin they left their supports with
    scale = np.ptp(e)
    rises = np.diff(e)
    print(f"largest rise {rises.max() / scale:.2e} of the energy released")
    assert rises.max() <= 1e-6 * scale


def test_overtaking_grain_meets_the_one_ahead_where_it_is_then():
    """Two free grains in line, the rear one faster: with ``moving_contacts="paths"`` the impact happens at
    the time and place of the analytic solution, though the grain ahead is advanced first in each sub-step.

    No gravity and no drag: straight lines until ``t* = gap / (w - u)``, then the velocities of an impact of
    equal masses with the restitution of the relative speed's Stokes number.
    """
    d, u, w, gap = 0.005, 0.1, 0.5, 3e-4
    x_rear = 0.03
    x_front = x_rear + d + gap
    bed = GrainBed.from_arrays([[x_rear, 0.05, 0.05], [x_front, 0.05, 0.05]], [d, d], [False, False], 0.1, 0.1)
    bed.velocities[0] = [w, 0.0, 0.0]
    bed.velocities[1] = [u, 0.0, 0.0]
    duration = 5e-3
    res = Patch(bed, drag=False, g=0.0, dt=1e-4, moving_contacts="paths").run(duration=duration)
    t_hit = gap / (w - u)
    e = 0.8 * (1 - 105 / stokes(w - u))
    v_rear, v_front = 0.5 * (u + w) - 0.5 * e * (w - u), 0.5 * (u + w) + 0.5 * e * (w - u)
    expect_rear = x_rear + w * t_hit + v_rear * (duration - t_hit)
    expect_front = x_front + u * t_hit + v_front * (duration - t_hit)
    assert res.diagnostics["rebound_moving"] == 1
    np.testing.assert_allclose(res.bed.velocities[:, 0], [v_rear, v_front], rtol=1e-12)
    # the impact is located to 1e-9 of the radius in the gap: positions to 1e-7 D
    np.testing.assert_allclose(res.bed.positions[:, 0], [expect_rear, expect_front], rtol=0, atol=1e-7 * d)


@pytest.mark.parametrize("rates", ["two_rate", "multi_rate"])
def test_slow_grain_in_reach_of_a_fast_one(rates):
    """``substep_rates`` other than shared: a nearly still grain takes one sub-step a step while no fast grain
    can reach it within the step, and the fast grain's sub-steps from the step in which it can.

    Equal masses, no gravity, no drag (straight lines): the velocities after the impact are those of the
    analytic collision (momentum to 1e-12) and the positions those of the shared-rate run, where both grains
    take the fast grain's sub-steps throughout (to round-off); the slow grain took one sub-step a step in
    the steps before, so the run has fewer grain-sub-steps.
    """
    d, u, w, gap, dt = 0.005, 1e-3, 0.5, 3e-3, 1e-3
    x_rear = 0.03
    x_front = x_rear + d + gap
    runs = {}
    for each in ("shared", rates):
        bed = GrainBed.from_arrays([[x_rear, 0.05, 0.05], [x_front, 0.05, 0.05]], [d, d], [False, False], 0.1,
                                   0.1)
        bed.velocities[0] = [w, 0.0, 0.0]
        bed.velocities[1] = [u, 0.0, 0.0]
        runs[each] = Patch(bed, drag=False, g=0.0, dt=dt, substep_rates=each).run(duration=1e-2)
    res = runs[rates]
    e = 0.8 * (1 - 105 / stokes(w - u))
    v_rear, v_front = 0.5 * (u + w) - 0.5 * e * (w - u), 0.5 * (u + w) + 0.5 * e * (w - u)
    assert res.diagnostics["rebound_moving"] == 1 and res.diagnostics["promoted_slow_grains"] == 0
    np.testing.assert_allclose(res.bed.velocities[:, 0], [v_rear, v_front], rtol=1e-12)
    np.testing.assert_allclose(res.bed.velocities.sum(axis=0), [u + w, 0.0, 0.0], rtol=0, atol=1e-12 * w)
    np.testing.assert_allclose(res.bed.positions, runs["shared"].bed.positions, rtol=0, atol=1e-12)
    # the fast grain needs two sub-steps (c D = 0.25 mm): the slow one took one in the first steps
    assert res.diagnostics["grain_substeps"] < runs["shared"].diagnostics["grain_substeps"]


def test_multi_rate_grains_take_the_sub_steps_their_own_travel_needs():
    """``substep_rates="multi_rate"``: three free grains far apart, 0.9, 0.4 and 0.1 m/s (no gravity, no drag,
    not skipped as isolated), travel 3.6, 1.6 and 0.4 times ``c D`` (0.25 mm) in a 1 ms step.

    The fastest needs 4 sub-steps, and the others take 2 and 1 (the fewest of 4, 2, 1 that keeps them within
    ``c D``): 7 grain-sub-steps a step in three rounds, against 12 in 4 shared sub-steps; the positions are
    the straight lines ``x0 + v t`` (to round-off) in both.
    """
    d, dt, n_steps = 0.005, 1e-3, 10
    speeds = np.array([0.9, 0.4, 0.1])
    x0 = np.c_[np.full(3, 0.02), [0.02, 0.05, 0.08], np.full(3, 0.05)]
    runs = {}
    for rates in ("shared", "multi_rate"):
        bed = GrainBed.from_arrays(x0, np.full(3, d), np.zeros(3, bool), 0.1, 0.1)
        bed.velocities[:, 0] = speeds
        patch = Patch(bed, drag=False, g=0.0, dt=dt, substep_rates=rates)
        patch.set_skips(isolated_free=False)
        runs[rates] = patch.run(duration=n_steps * dt)
    expect = (x0[:, 0] + speeds * n_steps * dt) % 0.1
    for rates, per_step in (("shared", 12), ("multi_rate", 7)):
        res = runs[rates]
        assert res.diagnostics["grain_substeps"] == per_step * n_steps
        np.testing.assert_allclose(res.bed.positions[:, 0], expect, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(res.bed.velocities[:, 0], speeds)
    assert runs["multi_rate"].diagnostics["substeps"] == 7 * n_steps      # a round of 4, of 2 and of 1


def settle_cloud(n_cloud, duration, moving_contacts="wait", substep_rates="shared", **kw):
    bed, n_bed = cloud_over_bed(n_cloud, seed=2, **kw)
    res = Patch(bed, dt=1e-3, moving_contacts=moving_contacts, substep_rates=substep_rates).run(duration=duration)
    out = res.bed
    assert out.n_grains == bed.n_grains
    assert np.all(np.isfinite(out.positions)) and np.all(np.isfinite(out.velocities))
    assert np.all(out.positions[:, 2] - out.radii >= -1e-6 * out.diameters)   # none below the floor
    from .conftest import periodic_gaps

    i, j, gap = periodic_gaps(out.positions, out.radii, out.length, out.width, out.diameters.max())
    assert (gap / np.minimum(out.diameters[i], out.diameters[j])).min() > -1e-6
    assert res.diagnostics["max_overlap"] < 1e-6 * out.diameters.min()
    assert res.diagnostics["reached_floor"] == 0
    moving = np.isin(out.state[n_bed:], (FREE, ROLL1, ROLL2)).sum()
    print(f"after {duration} s: {moving} of {n_cloud} still moving; {res.diagnostics}")
    return res


@pytest.mark.parametrize("moving_contacts, substep_rates", [("wait", "shared"), ("paths", "shared"),
                                                            ("paths", "two_rate"), ("paths", "multi_rate")])
def test_cloud_settles_without_overlap_or_loss(moving_contacts, substep_rates):
    settle_cloud(200, 0.4, moving_contacts, substep_rates)


@pytest.mark.slow
@pytest.mark.parametrize("moving_contacts, substep_rates", [("wait", "shared"), ("paths", "shared"),
                                                            ("paths", "two_rate"), ("paths", "multi_rate")])
def test_dense_cloud_of_2000_settles_without_overlap_or_loss(moving_contacts, substep_rates):
    settle_cloud(2000, 1.0, moving_contacts, substep_rates, length=0.2, width=0.1, spacing=1.1)


def test_a_moving_grain_pushes_the_one_ahead():
    """A small grain touching the back of a big one in a uniform stream (no gravity) is dragged harder per
    unit inertia; pushing the big one, the pair moves as one: same speed, touching all along."""
    d_small, d_big, u = 0.004, 0.008, 0.3
    x_big = 0.05
    bed = GrainBed.from_arrays([[x_big - 0.5 * (d_small + d_big), 0.05, 0.05], [x_big, 0.05, 0.05]],
                               [d_small, d_big], [False, False], 0.2, 0.1)
    res = Patch(bed, g=0.0, uniform_flow=u, dt=1e-3).run(duration=0.2, record_every=1)
    v = np.array(res.records["velocity"])[:, :, 0]
    pos = np.array(res.records["position"])
    gap = np.abs(pos[:, 1, 0] - pos[:, 0, 0]) - 0.5 * (d_small + d_big)
    assert res.diagnostics["pressed_pairs"] > 0
    assert np.all(gap > -1e-6 * d_small) and np.all(gap < 1e-3 * d_small)      # together all along
    np.testing.assert_allclose(v[-1, 0], v[-1, 1], rtol=1e-3)
    assert 0.0 < v[-1, 1] < u


def landing_cloud(seed=3):
    """Ten free 5 mm grains, 1.2 D apart in height, falling from 3-14 D onto a square layer of fixed ones."""
    d, box = 0.005, 0.04
    rng = np.random.default_rng(seed)
    k = np.arange(8)
    layer = np.array([[(a + 0.5) * d, (b + 0.5) * d, 0.5 * d] for a in k for b in k])
    n_free = 10
    free = np.c_[rng.uniform(0, box, n_free), rng.uniform(0, box, n_free), d * (3.0 + 1.2 * np.arange(n_free))]
    pos = np.vstack([layer, free])
    return GrainBed.from_arrays(pos, np.full(len(pos), d), np.r_[np.ones(len(layer), bool), np.zeros(n_free, bool)],
                                box, box)


@pytest.mark.parametrize("substep_rates", ["shared", "two_rate", "multi_rate"])
def test_isolated_free_grains_at_once_are_an_exact_skip(substep_rates):
    """Grains that nothing can meet within the step take its sub-steps at once: the same run to the last bit."""
    runs = {}
    for on in (True, False):
        p = Patch(landing_cloud(), dt=1e-3, substep_rates=substep_rates)
        p.set_skips(isolated_free=on)
        runs[on] = (p, p.run(duration=0.2))
    (p1, r1), (p0, r0) = runs[True], runs[False]
    d1, d0 = r1.diagnostics, r0.diagnostics
    # most of the fall is isolated; the landings (impacts on the layer and on each other) are not
    assert d1["isolated_grain_substeps"] > 0.3 * d1["grain_substeps"]
    assert d0["isolated_grain_substeps"] == 0
    assert d1["stick_stationary"] + d1["rebound_stationary"] >= 10
    np.testing.assert_array_equal(p1.bed.positions, p0.bed.positions)
    np.testing.assert_array_equal(p1.bed.velocities, p0.bed.velocities)
    np.testing.assert_array_equal(p1.bed.state, p0.bed.state)
    np.testing.assert_array_equal(r1.events, r0.events)
    # (multi_rate: a round that only isolated grains would take is not run, so "substeps" may differ)
    counted_apart = {"isolated_grain_substeps"} | ({"substeps"} if substep_rates == "multi_rate" else set())
    for name in d0:
        if not name.startswith("neighbour_queries") and name not in counted_apart:
            assert d1[name] == d0[name], name


def pocket_scene(moving_third):
    """A 5 mm grain in the pocket of three touching 5 mm grains (two fixed); gravity only.

    The third grain is at rest, or moving (ROLL1 on the first) with ``moving_third``.
    """
    d = 0.005
    base = np.array([[0.05, 0.05, 0.0025], [0.05 + d, 0.05, 0.0025], [0.05 + 0.5 * d, 0.05 + 0.5 * np.sqrt(3) * d,
                                                                        0.0025]])
    top = base.mean(axis=0) + [0.0, 0.0, d * np.sqrt(2.0 / 3.0)]
    bed = GrainBed.from_arrays(np.vstack([base, top]), [d] * 4, [True, True, False, False], 0.1, 0.1)
    patch = Patch(bed, drag=False)
    b = patch.bed
    b.state[3] = FREE
    b.state[2] = REST
    if moving_third:
        b.state[2] = ROLL1
        b.contacts[2] = [0, -1]
    args = (b.positions, patch._gconst, b.state, b.contacts, b.velocities, b.supports, patch._par, b.length, b.width,
            patch.dt)
    choose = lambda ids: choose_moving_motion(  # noqa: E731
        3, tuple(b.positions[3]), (0.0, 0.0, -0.01), np.array(ids, dtype=np.int64), len(ids),
        translational_mass(3, patch._gconst), *args)
    return b, choose


def test_a_pocket_with_a_moving_grain_that_stands_holds_the_grain_without_resting_it():
    """Three contacts that pass the REST test stop the grain; with one of them a moving grain (it stands
    only for the rest of the sub-step) the grain is held (zero velocity) but is no resting grain."""
    b, choose = pocket_scene(moving_third=False)
    assert choose([0, 1, 2]) == REST
    b, choose = pocket_scene(moving_third=True)
    assert choose([0, 1, 2]) == HELD
    assert b.state[3] == FREE and np.all(b.velocities[3] == 0.0)
    # the two stationary contacts alone make a groove it rolls in
    assert choose([0, 1]) == ROLL2 and set(b.contacts[3]) == {0, 1}


def test_a_moving_grain_holding_still_carries_a_rolling_grain_for_the_rest_of_the_sub_step():
    """A contact that moves drops out of a rolling grain's contacts, unless it holds still for the rest of
    the sub-step (a path of this sub-step that ends standing); at a sub-step's start (stamp -1) it drops."""
    b, _ = pocket_scene(moving_third=True)
    b.state[3] = ROLL2
    b.contacts[3] = [0, 2]
    n = b.n_grains
    traj = np.zeros((2 * n + 1, N_TRAJ))
    traj_i = np.full((2 * n + 1, N_TRAJ_I), -1, dtype=np.int64)
    stamp = 7
    assert rolls_on_moving(3, b.state, b.contacts, traj, traj_i, stamp)       # grain 2 moves on
    traj_i[2, TI_STAMP] = stamp
    assert rolls_on_moving(3, b.state, b.contacts, traj, traj_i, stamp)       # ... along its path
    traj[2, T_STATIC] = 1.0
    assert not rolls_on_moving(3, b.state, b.contacts, traj, traj_i, stamp)   # it holds still
    assert rolls_on_moving(3, b.state, b.contacts, traj, traj_i, -1)
    assert rolls_on_moving(3, b.state, b.contacts, traj, traj_i, stamp + 1)   # a later sub-step


@pytest.mark.parametrize("fixed", [False, True])
def test_a_pair_left_overlapping_within_the_safety_net_moves_apart(fixed):
    """Two grains side by side in x, overlapping by 3e-9 of the radius (deeper than an event, 1e-9, and
    shallower than the safety net, 1e-8); no gravity, no drag.  Grain 0 moves along y, square to their
    line of centres: nothing acts on it, so it flies straight on at its speed, whether the other is a
    free grain at rest or a fixed one.  It is slow (0.1 mm/s), so that the pair still overlaps by more
    than 1e-9 at the end of the first step.  (When events counted gaps from zero, its first motion was
    an impact at its very start: it waited against the free grain, or stopped against the fixed one,
    for good.)  Two moving grains are moved apart at the start of the first sub-step, each by half the
    overlap along x (equal masses; :func:`.moving_contacts.separate_pair`); against the fixed grain the
    gap counts from the overlap instead."""
    d, u, duration = 0.005, 1e-4, 0.02
    x0 = np.array([0.05, 0.05, 0.05])
    overlap = 3e-9 * 0.5 * d
    bed = GrainBed.from_arrays([x0, x0 + [d - overlap, 0.0, 0.0]], [d, d], [False, fixed], 0.2, 0.1)
    bed.velocities[0] = [0.0, u, 0.0]
    res = Patch(bed, drag=False, g=0.0, dt=1e-3).run(duration=duration)
    assert res.bed.state[0] == FREE
    shift = 0.0 if fixed else 0.5 * overlap
    assert res.diagnostics["separated_pairs"] == (0 if fixed else 1)
    np.testing.assert_allclose(res.bed.velocities[0], [0.0, u, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.bed.positions[0], x0 + [-shift, u * duration, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.bed.positions[1, 0], x0[0] + d - overlap + shift, rtol=0, atol=1e-15)
