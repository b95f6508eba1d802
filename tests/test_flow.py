"""Flow forcing (PHYSICS.md §3): log law, sheltering, drag over the exposed height, records."""

import math

import numpy as np
import pytest
import xarray as xr
from scipy.integrate import quad

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.cells import CellList
from landlab_bedload_dns.flow import (
    DATUM_OFFSET,
    KAPPA,
    KS_OVER_D50,
    SyntheticTurbulence,
    TurbulenceRecord,
    _surface_kernel,
    _surface_update,
    log_law,
    profile_velocity,
    shear_velocity_from_shields,
    shelter_factor,
)
from landlab_bedload_dns.forces import (DRAG_LAWS, drag_coefficient, exposure_factor, fluid_force,
                                        uniform_flow_force)
from landlab_bedload_dns.layout import G_DFACTOR, G_EXPOSED, G_FACTOR, G_FC_EPOCH, G_NSHEL, G_SHEL
from landlab_bedload_dns.motion import _force_at, force_on
from landlab_bedload_dns.options import P_Z0, P_ZD
from landlab_bedload_dns.resting import holding_range, stationary_supports
from landlab_bedload_dns.states import FIXED, FREE, REST, ROLL1, ROLL2

RHO, NU = 1000.0, 1.0e-6
NO_SHELTER = np.zeros(18)


def test_log_law_profile():
    u_star, z_d, z0 = 0.05, 0.01, 0.0005
    # U0 = u*/kappa at one e-folding of z0 above the datum, 0 at and below z_d + z0
    assert log_law(z_d + z0 * math.e, u_star, z_d, z0) == pytest.approx(u_star / KAPPA, rel=1e-14)
    np.testing.assert_allclose(log_law([z_d - 0.001, z_d, z_d + z0], u_star, z_d, z0), 0.0, atol=1e-12)
    for z in (0.0, 0.0106, 0.013, 0.05):
        assert profile_velocity(z, 1, 0.0, u_star, z_d, z0) == pytest.approx(float(log_law(z, u_star, z_d, z0)))


def test_shear_velocity_from_shields():
    u = shear_velocity_from_shields(0.1, 0.005)
    assert u == pytest.approx(math.sqrt(0.1 * 1.65 * 9.81 * 0.005), rel=1e-14)
    bed = small_bed()
    assert Patch(bed, shields=0.1).shear_velocity == pytest.approx(u, rel=1e-14)
    assert Patch(bed, shear_velocity=u).shields == pytest.approx(0.1, rel=1e-12)


def test_drag_of_a_fully_exposed_sphere_in_uniform_flow():
    """The closed form 1/2 rho C_D pi r**2 U**2, C_D of the Dallavalle law at Re = U D / nu."""
    r, u = 0.0025, 0.3
    cd = 0.44 + 24.4 / (u * 2 * r / NU)
    expected = 0.5 * RHO * cd * math.pi * r * r * u * u
    for centre in (False, True):
        fx, fy, fz = fluid_force(0.1, r, 0.0, 0.0, 0.0, 1.0, 0, u, 0.0, 0.0, 0.0, NO_SHELTER, 0, 0, RHO, NU,
                                 DRAG_LAWS["dallavalle"], 0.0, centre, 0.0)
        assert fx == pytest.approx(expected, rel=1e-12)
        assert fy == 0.0 and fz == 0.0
    # a grain moving with the stream feels nothing; one settling in still water feels -k |v| v
    assert fluid_force(0.1, r, u, 0.0, 0.0, 1.0, 0, u, 0.0, 0.0, 0.0, NO_SHELTER, 0, 0, RHO, NU, 0, 0.0, False,
                       0.0) == (0.0, 0.0, 0.0)
    w = 0.2
    cdw = drag_coefficient(w * 2 * r / NU, 0, 0.0)
    fz = fluid_force(0.1, r, 0.0, 0.0, -w, 1.0, 0, 0.0, 0.0, 0.0, 0.0, NO_SHELTER, 0, 0, RHO, NU, 0, 0.0, False,
                     0.0)[2]
    assert fz == pytest.approx(0.5 * RHO * cdw * math.pi * r * r * w * w, rel=1e-12)
    # the kernels' own entry for a uniform stream gives the same closed forms
    assert uniform_flow_force(0.1, r, 0.0, 0.0, 0.0, 1.0, u, NO_SHELTER, 0, 0, RHO, NU, 0, 0.0, 0.0)[0] == \
        pytest.approx(expected, rel=1e-12)
    assert uniform_flow_force(0.1, r, 0.0, 0.0, -w, 1.0, 0.0, NO_SHELTER, 0, 0, RHO, NU, 0, 0.0, 0.0)[2] == \
        pytest.approx(0.5 * RHO * cdw * math.pi * r * r * w * w, rel=1e-12)


@pytest.mark.parametrize("zc", [0.003, 0.0, -0.001, 0.01])
def test_drag_over_the_exposed_height_against_quadrature(zc):
    """F_x = 1/2 rho C_D int U0(z)**2 2 sqrt(r**2 - (z - zc)**2) dz from max(zc - r, z_d + z0) to zc + r.

    Four Gauss points in theta carry the log law's steep foot to within 0.6 %
    (measured 0.04-0.54 %); 1 % is the bound tested.
    """
    u_star, z_d, z0, r, cd = 0.07, 0.0, 0.01 / 30, 0.0025, 0.76
    z_bed = max(zc - r, z_d + z0)

    def integrand(z):
        return (u_star / KAPPA * math.log((z - z_d) / z0)) ** 2 * 2 * math.sqrt(max(r * r - (z - zc) ** 2, 0.0))

    ref = 0.5 * RHO * cd * quad(integrand, z_bed, zc + r, epsrel=1e-12, limit=200)[0]
    fx = fluid_force(zc, r, 0.0, 0.0, 0.0, 1.0, 1, 0.0, u_star, z_d, z0, NO_SHELTER, 0, 0, RHO, NU,
                     DRAG_LAWS["constant"], cd, False, 0.0)[0]
    assert fx == pytest.approx(ref, rel=1e-2)
    # a grain below z_d + z0 is not forced
    assert fluid_force(-0.01, r, 0.0, 0.0, 0.0, 1.0, 1, 0.0, u_star, z_d, z0, NO_SHELTER, 0, 0, RHO, NU, 2, cd,
                       False, 0.0) == (0.0, 0.0, 0.0)


def shelter_pair(dx_gap=0.0, dy=0.0, big=0.01, small=0.005, free=False):
    """A small grain downstream of a big one on the bed, touching it when ``dx_gap = 0``."""
    xb, zb = 0.02, big / 2
    xs = xb + 0.5 * (big + small) + dx_gap
    bed = GrainBed.from_arrays([[xb, 0.025, zb], [xs, 0.025 + dy, small / 2]], [big, small], [not free, True],
                               0.2, 0.05)
    return bed


def test_sheltering_follows_the_formula():
    big, small = 0.01, 0.005
    top = big
    heights = np.array([0.001, 0.004, 0.0075, 0.0095])
    eta = (top - heights) / big
    # directly behind and touching: w = 1, xi = 0
    expected = 1 - np.clip(eta / 0.5, 0, 1)
    np.testing.assert_allclose(shelter_factor(shelter_pair(), 1, heights), expected, atol=1e-12)
    # a gap of one D_j: exp(-1 / lambda); a lateral offset: w = 1 - |dy| / (r_i + r_j)
    gap = big
    bed = shelter_pair(dx_gap=gap)
    np.testing.assert_allclose(shelter_factor(bed, 1, heights), 1 - np.clip(eta / 0.5, 0, 1) * math.exp(-0.5),
                               atol=1e-12)
    # a lateral offset: the weight is the part of the small grain's width in the big one's wake,
    # all of it while |dy| + r_i <= r_j, else the overlap of [-r_i, r_i] and [dy - r_j, dy + r_j]
    for dy, w in ((0.002, 1.0), (0.003, (0.0025 + 0.002) / 0.005), (0.0055, (0.0025 - 0.0005) / 0.005)):
        np.testing.assert_allclose(shelter_factor(shelter_pair(dy=dy), 1, heights),
                                   1 - w * np.clip(eta / 0.5, 0, 1), atol=1e-12)
    # tunable s0: the most a grain is slowed to
    np.testing.assert_allclose(shelter_factor(shelter_pair(), 1, [0.001], s0=0.3), [0.3], atol=1e-12)


def test_no_shelter_without_overlap_upstream_or_in_reach():
    heights = [0.001, 0.004]
    assert np.all(shelter_factor(shelter_pair(dy=0.008), 1, heights) == 1.0)        # no lateral overlap
    assert np.all(shelter_factor(shelter_pair(dx_gap=0.046), 1, heights) == 1.0)    # beyond 5 D_j
    assert np.all(shelter_factor(shelter_pair(), 0, [0.005, 0.009]) == 1.0)           # the upstream grain
    assert np.all(shelter_factor(shelter_pair(free=True), 1, heights) == 1.0)       # a flying grain


def test_exposure_factor_against_quadrature():
    """(U_r/U_0)**2 = int U0**2 S**2 w dz / int U0**2 w dz; 1 without shelter."""
    bed = shelter_pair()
    z_d, z0, u_star = 0.002, 0.01 / 30, 0.05
    i = 1
    zc, r = bed.positions[i, 2], bed.radii[i]
    assert exposure_factor(zc, r, u_star, z_d, z0, NO_SHELTER, 0, 0) == pytest.approx(1.0, rel=1e-14)
    row = np.array([0.006, 0.005, 1.0] + [0.0] * 15)          # a grain of top 6 mm, D_j = 1 cm
    got = exposure_factor(zc, r, u_star, z_d, z0, row, 0, 1)

    def w(z):
        return 2 * math.sqrt(max(r * r - (z - zc) ** 2, 0.0))

    def s(z):
        return 1 - min(max((0.006 - z) / 0.005, 0.0), 1.0)

    lo = z_d + z0
    num = quad(lambda z: float(log_law(z, u_star, z_d, z0)) ** 2 * s(z) ** 2 * w(z), lo, zc + r,
               epsrel=1e-10)[0]
    den = quad(lambda z: float(log_law(z, u_star, z_d, z0)) ** 2 * w(z), lo, zc + r, epsrel=1e-10)[0]
    assert 0.0 < got < 1.0
    assert got == pytest.approx(num / den, abs=0.02)


# ---------------------------------------------------------------- records
def test_record_from_csv_and_netcdf(tmp_path):
    t = np.linspace(0.0, 2.0, 201)
    u = 0.5 + 0.05 * np.sin(2 * np.pi * t)
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([t, u]), delimiter=",", header="time,velocity", comments="")
    rec = TurbulenceRecord.from_csv(path)
    nc = tmp_path / "rec.nc"
    xr.Dataset({"velocity": ("time", u)}, coords={"time": t}).to_netcdf(nc)
    rec2 = TurbulenceRecord.from_netcdf(nc)
    mean = u.mean()
    for r in (rec, rec2):
        assert r.duration == pytest.approx(2.0)
        # resampling is linear interpolation of (u - mean) / mean
        q = np.array([0.0, 0.013, 1.2345])
        np.testing.assert_allclose(r.fluctuation_at(q), (np.interp(q, t, u) - mean) / mean, rtol=1e-12)
    with pytest.raises(ValueError, match="column 'speed'"):
        TurbulenceRecord.from_csv(path, velocity="speed")


@pytest.mark.parametrize("time, velocity, match", [
    ([0.0, 1.0, 1.0], [1.0, 1.0, 1.0], "strictly increasing"),
    ([0.0, 1.0, 2.0], [1.0, np.nan, 1.0], "velocity"),
    ([0.0, np.nan, 2.0], [1.0, 1.0, 1.0], "time"),
    ([0.0], [1.0], "at least 2"),
    ([0.0, 1.0], [-1.0, 0.5], "positive mean"),
])
def test_bad_records_are_refused(time, velocity, match):
    with pytest.raises(ValueError, match=match):
        TurbulenceRecord(time, velocity)


def small_bed():
    return GrainBed.deposit(length=0.06, width=0.04, d50=0.005, sigma_phi=0.5, layers=2, seed=4)


def test_too_short_a_record_is_refused_before_running():
    rec = TurbulenceRecord([0.0, 0.05, 0.1], [1.0, 1.1, 0.9])
    patch = Patch(small_bed(), shields=0.05, turbulence=rec)
    with pytest.raises(ValueError, match="too short"):
        patch.run(duration=0.5)
    assert patch.time == 0.0


def test_synthetic_turbulence_statistics():
    """OU: standard deviation sigma and autocorrelation exp(-lag / T)."""
    turb = SyntheticTurbulence()
    dt = 1e-3
    turb.start(u_star=0.05, d50=0.005, dt=dt, seed=3)
    f = turb.next(400000)
    # z_ref - z_d = (1 + datum offset) D50, z0 = ks / 30
    u_ref = 0.05 / KAPPA * math.log((1.0 + DATUM_OFFSET) * 30.0 / KS_OVER_D50)
    assert turb.sigma == pytest.approx(2.0 * 0.05 / u_ref)
    # 400 s of a T = 0.5 s process: ~800 independent samples, so the std to ~3 %
    assert f.std() == pytest.approx(turb.sigma, rel=0.1)
    lag = int(turb.tau / dt)
    rho = np.corrcoef(f[:-lag], f[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.1)
    # the same seed continued in pieces gives the same series
    again = SyntheticTurbulence()
    again.start(u_star=0.05, d50=0.005, dt=dt, seed=3)
    np.testing.assert_array_equal(np.concatenate([again.next(1000), again.next(2000)]), f[:3000])


def test_patch_runs_are_deterministic_for_a_seed():
    bed = small_bed()
    runs = [Patch(bed, shields=0.08, turbulence="synthetic", amplitude=1.5, seed=7).run(duration=0.03)
            for _ in range(2)]
    np.testing.assert_array_equal(runs[0].flux_series, runs[1].flux_series)
    np.testing.assert_array_equal(runs[0].bed.positions, runs[1].bed.positions)
    np.testing.assert_array_equal(runs[0].fluctuation, runs[1].fluctuation)
    other = Patch(bed, shields=0.08, turbulence="synthetic", amplitude=1.5, seed=8).run(duration=0.03)
    assert not np.array_equal(other.fluctuation, runs[0].fluctuation)


@pytest.mark.parametrize("kwargs, match", [
    (dict(shields=0.1, shear_velocity=0.05), "not both"),
    (dict(turbulence="synthetic"), "needs a flow"),
    (dict(shields=0.1, turbulence="white"), "turbulence"),
    (dict(shields=0.1, amplitude=-1.0), "amplitude"),
    (dict(shields=0.1, uniform_flow=0.3), "uniform_flow"),
    (dict(shields=0.1, shelter_eta=0.0), "shelter_eta"),
    (dict(shields=0.1, advection_velocity=-1.0), "advection_velocity"),
    (dict(shields=0.1, drag_evaluation="top"), "drag_evaluation"),
])
def test_bad_flow_input_names_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Patch(small_bed(), **kwargs)


def test_still_bed_under_weak_steady_flow_costs_no_retests():
    """tau* = 0.005: nothing moves; after the first test of every resting grain, steady flow re-tests none."""
    patch = Patch(small_bed(), shields=0.005)
    first = patch.run(duration=0.01)
    assert first.moving_series.max() == 0
    res = patch.run(duration=0.05)
    assert res.diagnostics["rest_retests"] == 0
    assert res.flux == 0.0 and res.einstein_number == 0.0


def test_static_threshold_agrees_with_the_kernel():
    """The grain with the lowest static critical Shields number stays put just below it and leaves just above."""
    bed = small_bed()
    tc = Patch(bed, shields=0.05).critical_shields()
    assert np.isfinite(tc).sum() > 20 and np.nanmin(tc) > 0
    i = int(np.nanargmin(tc))
    below = Patch(bed, shields=0.99 * tc[i]).run(duration=0.002)
    assert below.bed.state[i] == REST
    above = Patch(bed, shields=1.01 * tc[i]).run(duration=0.002)
    left = above.events[(above.events[:, 1] == i) & (above.events[:, 2] == REST)]
    assert left.shape[0] >= 1 and left[0, 0] == 0.0 and left[0, 3] in (ROLL1, ROLL2, FREE)
    assert np.all(np.isinf(Patch(bed, shields=0.05, drag=False).critical_shields()[np.isfinite(tc)]))


@pytest.mark.parametrize("drag_law", ["dallavalle", "constant"])
def test_holding_range_is_where_the_rest_test_passes(drag_law):
    """The factors over which its supports hold a resting grain (the kernel's closed form): the REST test passes
    across the range, and bisection of the test itself finds each finite end just outside it."""
    from landlab_bedload_dns.contacts import quasi_static_motion

    patch = Patch(small_bed(), shields=0.05, drag_law=drag_law, turbulence="synthetic")
    bed, g, par = patch.bed, patch._gconst, patch._par
    assert np.all(g[:, G_FACTOR] == 1.0)
    m = bed.supports.shape[1]
    ids, centres, rsum, forces = np.empty(m, dtype=np.int64), np.empty((m, 3)), np.empty(m), np.empty(m)
    rest = (0.0, 0.0, 0.0)

    def holds(i, x, k, f):
        return quasi_static_motion(x, centres, rsum, k, _force_at(i, x, rest, f, g, par), forces)[0] == REST

    def flip(i, x, k, inside, outside):
        for _ in range(80):
            mid = 0.5 * (inside + outside)
            inside, outside = (mid, outside) if holds(i, x, k, mid) else (inside, mid)
        return inside

    ends = 0
    for i in np.nonzero((bed.state == REST) & (g[:, G_EXPOSED] > 0))[0]:
        x = tuple(bed.positions[i])
        k = stationary_supports(i, x, bed.supports, bed.state, bed.positions, g, bed.length, bed.width, ids,
                                centres, rsum)
        if k < 3 or not holds(i, x, k, 1.0):
            continue
        lo, hi = holding_range(i, x, centres, k, _force_at(i, x, rest, 1.0, g, par), g, par)
        assert lo <= 1.0 <= hi
        assert all(holds(i, x, k, f) for f in np.linspace(max(lo, -30.0), min(hi, 30.0), 41))
        last = (i, x, k, centres.copy(), lo, hi)
        for end, outside in ((hi, 100.0), (lo, -100.0)):
            if np.isfinite(end) and not holds(i, x, k, outside):
                found = flip(i, x, k, end, outside)
                # inside what passes, and short of it by no more than the REST test's own tolerance (support
                # forces down to -1e-9 of the force) moves the end through a triple of determinant >= 1e-6
                assert (found - end) * np.sign(outside) >= 0.0
                assert abs(found - end) <= 1e-3 * abs(end)
                ends += 1
    assert ends >= 10
    # in steady flow (A = 0) without the fluid's feedback no range is worked out: the factor stays 1; with
    # the feedback (the default) the factor moves with the moving grains' drag, and the range is the same
    i, x, k, centres, lo, hi = last
    for feedback in (False, True):
        steady = Patch(small_bed(), shields=0.05, drag_law=drag_law, fluid_feedback=feedback)
        assert steady.bed.state[i] == REST and steady._gconst[i, G_EXPOSED] > 0
        got = holding_range(i, x, centres, k, _force_at(i, x, rest, 1.0, steady._gconst, steady._par),
                            steady._gconst, steady._par)
        if feedback:
            assert got == (lo, hi)
        else:
            assert np.isnan(got[0]) and np.isnan(got[1])


def test_critical_shields_after_a_run_does_not_reuse_the_kernels_forces():
    """Forces kept within a run (same grain, place, velocity) are not served to the threshold sweep over u*."""

    patch = Patch(small_bed(), shields=0.005)          # far below threshold: the bed does not change
    before = patch.critical_shields()
    res = patch.run(duration=0.003)
    assert res.moving_series.max() == 0
    assert (patch._gconst[:, G_FC_EPOCH] > 0).sum() > 20      # resting grains' forces were kept
    np.testing.assert_array_equal(patch.critical_shields(), before)


def test_patch_command_writes_a_dataset(tmp_path):
    from landlab_bedload_dns.cli import main

    out = tmp_path / "p.nc"
    assert main(["patch", "--shields", "0.05", "--length", "12", "--width", "8", "--layers", "2", "--duration",
                 "0.01", "--spinup", "0", "--quiet", "--output", str(out)]) == 0
    with xr.open_dataset(out) as ds:
        assert float(ds["shields_number"]) == pytest.approx(0.05)
        assert ds["q"].size == 10 and ds["einstein_number"].attrs["units"] == "1"


def test_lift_is_the_difference_of_top_and_bottom_dynamic_pressure():
    """1/2 rho C_L A [(U_top - v_x)**2 - (U_bot - v_x)**2], A the exposed area, on a grain at rest."""
    u_star, z_d, z0, r, cl = 0.07, 0.0, 0.01 / 30, 0.0025, 0.2
    zc = 0.001
    args = (zc, r, 0.0, 0.0, 0.0, 1.0, 1, 0.0, u_star, z_d, z0, NO_SHELTER, 0, 0, RHO, NU, 2, 0.76, False)
    with_lift = fluid_force(*args, cl)
    without = fluid_force(*args, 0.0)
    z_bed = max(zc - r, z_d + z0)
    th = math.asin((z_bed - zc) / r)
    area = r * r * (math.pi / 2 - th - math.sin(th) * math.cos(th))
    u_top = float(log_law(zc + r, u_star, z_d, z0))
    expected = 0.5 * RHO * cl * area * u_top**2          # U = 0 at the bottom of the exposed part
    assert with_lift[2] - without[2] == pytest.approx(expected, rel=1e-12)
    assert with_lift[0] == without[0]


def test_frozen_turbulence_is_advected_at_uc():
    """With a finite Uc every exposed grain gets 1 + A f(t - x / Uc) at the start of each step."""
    t = np.linspace(0.0, 5.0, 5001)
    u = 1.0 + 0.3 * np.sin(2 * np.pi * 3.0 * t)
    rec = TurbulenceRecord(t, u)
    uc, amp, dt = 0.5, 0.8, 1e-3
    # (without the flow's loss, which scales each grain's flow too)
    patch = Patch(small_bed(), shields=0.01, turbulence=rec, amplitude=amp, advection_velocity=uc, dt=dt,
                  fluid_feedback=False)
    patch.run(duration=0.019)
    start = patch.bed.positions.copy()          # each grain gets its factor where it stands at the step's start
    patch.run(duration=dt)

    g = patch._gconst
    exposed = (g[:, G_EXPOSED] > 0) & ~patch.bed.fixed
    t_step = patch.time - dt
    lag = patch.bed.length / uc
    # patch time 0 is record time L / Uc, so that the grain at x = L reads the record's start
    expected = 1.0 + amp * rec.fluctuation_at(t_step - start[exposed, 0] / uc + lag)
    np.testing.assert_allclose(g[exposed, G_FACTOR], expected, atol=1e-9)


def test_fluid_acceleration_force():
    """(1 + C_m) rho V dU/dt at the grain centre, with dU/dt = U0(z_c) S(z_c) A df/dt of the record."""
    from landlab_bedload_dns.flow import shelter_at
    from landlab_bedload_dns.options import P_FLUID_ACC

    t = np.linspace(0.0, 5.0, 501)
    rec = TurbulenceRecord(t, 1.0 + 0.1 * t)                  # df/dt = 0.1 / mean(u) = 0.08 1/s
    amp = 1.5
    patch = Patch(small_bed(), shields=0.01, turbulence=rec, amplitude=amp, fluid_acceleration=True)
    patch.run(duration=0.003)
    g, par = patch._gconst, patch._par
    centre_in_flow = patch.bed.positions[:, 2] > patch.datum + 2 * par[P_Z0]
    i = int(np.nonzero((g[:, G_EXPOSED] > 0) & (patch.bed.state == REST) & centre_in_flow)[0][0])
    x = tuple(patch.bed.positions[i])
    zero = (0.0, 0.0, 0.0)
    with_acc = force_on(i, x, zero, g, par)
    off = par.copy()
    off[P_FLUID_ACC] = 0.0
    without = force_on(i, x, zero, g, off)
    vol = np.pi / 6 * patch.bed.diameters[i] ** 3
    u_c = float(log_law(x[2], patch.shear_velocity, patch.datum, par[P_Z0])) * \
        shelter_at(x[2], g[i], G_SHEL, int(g[i, G_NSHEL]))
    expected = 1.5 * RHO * vol * u_c * amp * 0.1 / np.mean(1.0 + 0.1 * t)
    assert u_c > 0 and g[i, G_DFACTOR] == pytest.approx(amp * 0.1 / np.mean(1.0 + 0.1 * t), rel=1e-9)
    assert with_acc[0] - without[0] == pytest.approx(expected, rel=1e-9)
    assert with_acc[1:] == without[1:]


def test_synthetic_record_felt_does_not_depend_on_the_step():
    """The record lives on its own grid: patches with 1 ms and 0.5 ms steps feel the same f(t)."""
    bed = GrainBed.deposit(length=0.06, width=0.04, d50=0.005, sigma_phi=0.5, layers=1, seed=2)
    coarse = Patch(bed, shields=0.1, turbulence="synthetic", dt=1e-3, seed=7).run(duration=0.05)
    fine = Patch(bed, shields=0.1, turbulence="synthetic", dt=5e-4, seed=7).run(duration=0.05)
    np.testing.assert_allclose(fine.fluctuation[::2], coarse.fluctuation, rtol=0, atol=1e-12)
    assert coarse.fluctuation.std() > 0


def test_surface_updated_where_grains_changed_equals_the_full_search(monkeypatch):
    """Between flow refreshes the surface mask is tested again only under the grains that moved or changed
    state (their old and new places) and those whose candidacy changed with the datum's cut; on a mobile
    bed it must equal the search over every grain, also at the refreshes after the datum moved."""
    import landlab_bedload_dns.patch as patch_module

    full_searches = []

    def counted(*args):
        full_searches.append(1)
        return _surface_kernel(*args)

    monkeypatch.setattr(patch_module, "_surface_kernel", counted)
    d50 = 0.005
    bed = GrainBed.deposit(length=16 * d50, width=12 * d50, d50=d50, sigma_phi=0.5, layers=3, seed=3)
    # refreshes far apart, so that grains leave the place they rested at by more than a radius
    patch = Patch(bed, shields=0.15, turbulence="synthetic", seed=3, flow_update_interval=0.1)
    cells = patch._cells
    updates = after_a_move = 0
    zd_before = patch._par[P_ZD]            # the datum whose cut made the present candidates
    for _ in range(8):
        patch.run(duration=0.03)
        zd = patch._par[P_ZD]
        searches = len(full_searches)
        patch._update_flow()
        b = patch.bed
        top = b.positions[:, 2] + b.radii
        candidates = np.isin(b.state, (REST, FIXED)) & (top > zd - 4.0 * patch._r_max)
        full = _surface_kernel(b.positions, b.radii, candidates, b.length, b.width, cells.levels, cells.z0,
                               cells.head, cells.next)
        np.testing.assert_array_equal(patch._surface, full)
        incremental = len(full_searches) == searches
        updates += incremental
        after_a_move += incremental and zd != zd_before
        zd_before = zd
    assert updates >= 6 and after_a_move >= 1
    assert np.isin(patch.bed.state, (FREE, ROLL1, ROLL2)).any()


def test_surface_update_when_covering_grains_leave_and_arrive():
    """Surface grains lifted off to far places (now moving, so covering nothing), and moving grains come to
    rest elsewhere: the grains under their old and new places change status, and the update finds them."""
    d50 = 0.005
    bed = GrainBed.deposit(length=16 * d50, width=12 * d50, d50=d50, sigma_phi=0.5, layers=3, seed=3)
    pos, r = bed.positions.copy(), bed.radii
    state = bed.state.copy()
    cells = CellList.build(pos, bed.diameters, bed.length, bed.width)
    args = (bed.length, bed.width, cells.levels, cells.z0, cells.head, cells.next)
    before = _surface_kernel(pos, r, np.isin(state, (REST, FIXED)), *args)
    rng = np.random.default_rng(0)
    leave = rng.choice(np.nonzero(before & (state == REST))[0], 20, replace=False)
    new_pos = pos.copy()
    new_pos[leave, 0] = (new_pos[leave, 0] + 0.5 * bed.length) % bed.length     # half the patch away
    new_pos[leave, 2] += 2 * d50
    new_state = state.copy()
    new_state[leave[:10]] = FREE                 # these leave for good; the others come to rest there
    cells = CellList.build(new_pos, bed.diameters, bed.length, bed.width)
    args = (bed.length, bed.width, cells.levels, cells.z0, cells.head, cells.next)
    candidates = np.isin(new_state, (REST, FIXED))
    full = _surface_kernel(new_pos, r, candidates, *args)
    updated = _surface_update(before.copy(), leave, pos, new_pos, r, candidates, *args)
    assert (full != before).sum() > 20          # the scene changes the surface, under old and new places
    np.testing.assert_array_equal(updated, full)


def runs_with_and_without(skip, amplitude):
    """The same mobile bed run 0.15 s with the patch skip ``skip`` on and off: ``{on: (patch, result)}``."""
    bed = GrainBed.deposit(length=0.1, width=0.05, d50=0.005, sigma_phi=0.5, layers=3, seed=2)
    runs = {}
    for on in (True, False):
        p = Patch(bed, shields=0.08, turbulence="synthetic" if amplitude else None, amplitude=amplitude, seed=2)
        p.set_skips(**{skip: on})
        runs[on] = (p, p.run(duration=0.15))
    return runs


def assert_same_run(a, b):
    """Two (patch, result) pairs ended in the same bed, with the same flux series and events, to the last bit."""
    (p1, r1), (p0, r0) = a, b
    np.testing.assert_array_equal(p1.bed.positions, p0.bed.positions)
    np.testing.assert_array_equal(p1.bed.velocities, p0.bed.velocities)
    np.testing.assert_array_equal(p1.bed.state, p0.bed.state)
    np.testing.assert_array_equal(r1.flux_series, r0.flux_series)
    np.testing.assert_array_equal(r1.events, r0.events)


@pytest.mark.parametrize("amplitude", [0.0, 1.0])
def test_forcing_only_exposed_grains_is_exact(amplitude):
    """Buried grains (no part above the datum plus z0) get no fluid force, their turbulent factor is not set,
    and a datum move does not queue them for a REST test: the run equals, to the last bit, the run that treats
    every stationary grain as exposed (the log law is zero below the datum, so their drag is zero there)."""
    runs = runs_with_and_without("buried", amplitude)
    d1, d0 = runs[True][1].diagnostics, runs[False][1].diagnostics
    assert sum(d1["transitions"]["REST"].values()) >= 20           # grains were entrained
    assert (runs[True][0]._gconst[:, G_EXPOSED] == 0).sum() > 0.3 * runs[True][0].bed.n_grains   # a buried part
    assert d1["rest_retests"] < d0["rest_retests"]                 # the buried grains are not tested
    assert_same_run(runs[True], runs[False])


@pytest.mark.parametrize("amplitude", [0.0, 1.0])
def test_skipping_unchanged_resting_grains_is_exact(amplitude):
    """A resting grain is re-tested only when its factor leaves the range it withstands, or a support leaves,
    or it was jammed to rest without passing the test: the run equals, to the last bit, the run that re-tests
    every resting grain at every step (steady flow with the fluid's feedback, and turbulence)."""
    runs = runs_with_and_without("unchanged_resting", amplitude)
    d1, d0 = runs[True][1].diagnostics, runs[False][1].diagnostics
    assert sum(d1["transitions"]["REST"].values()) >= 20           # grains were entrained
    assert d1["rest_retests"] < 0.1 * d0["rest_retests"]
    assert_same_run(runs[True], runs[False])
