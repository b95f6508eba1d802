"""The momentum the flow loses to the moving grains (:mod:`landlab_bedload_dns.feedback`)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.feedback import FB_BINS, stress_profile, velocity_ratio
from landlab_bedload_dns.layout import G_F_HI, G_F_LO, G_VR_KEY, G_VR_TERMS, N_GCONST

TAU = 1.3          # Pa
DZ = 5e-4          # m: bins of D50 / 10 for D50 = 5 mm
Z0 = 2.0 * 0.005 / 30.0


def _profile(drag):
    phi, deficit = np.empty(FB_BINS), np.empty(FB_BINS + 1)
    stress_profile(drag, TAU, DZ, Z0, phi, deficit)
    return phi, deficit


def test_velocity_ratio_integrates_the_mixing_length_gradient_of_the_local_stress():
    """U/U0 = int sqrt(tau_f/tau) ds/s / ln(s/z0), tau_f piecewise constant: tau less the drag above each bin's middle."""
    rng = np.random.default_rng(3)
    drag = np.zeros(FB_BINS)
    drag[4:30] = rng.uniform(0.0, 0.04, 26)        # a moving layer from 0.2 to 1.5 D50 above the datum
    drag[45] = 0.1                                 # and a grain higher up
    taken_above_middle = drag[::-1].cumsum()[::-1] - 0.5 * drag

    def stress_share(s):
        b = min(int(s / DZ), FB_BINS - 1)
        return math.sqrt(max(1.0 - taken_above_middle[b] / TAU, 0.0))

    phi, deficit = _profile(drag)
    edges = [DZ * b for b in range(1, 60)]
    for s in (1.5 * Z0, 0.9e-3, 3.3e-3, 7.77e-3, 0.0226, 0.05, 0.2):
        points = [e for e in edges if Z0 < e < s]
        expected = quad(lambda x: stress_share(x) / x, Z0, s, points=points or None, limit=200,
                        epsabs=1e-13, epsrel=1e-12)[0] / math.log(s / Z0)
        assert velocity_ratio(s, phi, deficit, DZ, Z0) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_without_drag_the_flow_is_the_log_law_to_the_last_bit():
    phi, deficit = _profile(np.zeros(FB_BINS))
    for s in (-0.01, 0.0, 0.5 * Z0, Z0, 3e-3, DZ * FB_BINS, 1.0):
        assert velocity_ratio(s, phi, deficit, DZ, Z0) == 1.0


def test_below_a_layer_that_takes_all_the_stress_the_fluid_stands_still():
    drag = np.zeros(FB_BINS)
    drag[20] = 2.0 * TAU
    phi, deficit = _profile(drag)
    assert velocity_ratio(5e-3, phi, deficit, DZ, Z0) == 0.0          # bin 10: below the layer
    assert 0.0 < velocity_ratio(0.1, phi, deficit, DZ, Z0) < 1.0      # above it the gradient is the log law's again


def _one_grain_over_a_fixed_layer():
    d = 0.005
    n = 8
    xy = (np.arange(n) + 0.5) * d
    x, y = np.meshgrid(xy, xy)
    pos = np.c_[x.ravel(), y.ravel(), np.full(n * n, 0.5 * d)]
    pos = np.vstack([pos, [0.02, 0.02, 0.03]])               # one free grain 5.5 D above the layer's top
    fixed = np.r_[np.ones(n * n, bool), False]
    return GrainBed.from_arrays(pos, np.full(n * n + 1, d), fixed, n * d, n * d)


def test_moving_drag_is_the_momentum_the_grain_gains():
    """A free grain in a steady log-law flow: drag per bed area times the area = (m + m_a) dv_x/dt.

    Without the flow's loss, so that the flow the grain meets does not change from step to step."""
    bed = _one_grain_over_a_fixed_layer()
    dt = 1e-4
    patch = Patch(bed, shields=0.1, dt=dt, fluid_feedback=False)
    res = patch.run(duration=30 * dt, record_every=1)
    v = np.array(res.records["velocity"])[:, -1, 0]
    assert np.all(np.array(res.records["state"])[:, -1] == patch.bed.state[-1])        # free all along
    vol = math.pi / 6 * 0.005**3
    m_eff = (2650.0 + 0.5 * 1000.0) * vol
    gained = m_eff * (v[2:] - v[:-2]) / (2 * dt)             # central difference at steps 1 .. n-2
    drag = res.moving_drag_series[1:-1] * bed.length * bed.width
    assert np.all(drag > 0)
    np.testing.assert_allclose(drag, gained, rtol=1e-5)      # O(dt**2): 1e-6 seen
    assert res.moving_drag_fraction == pytest.approx(res.moving_drag_series.mean() / res.bed_shear_stress)
    assert "moving_drag" in res.to_dataset()


def test_feedback_changes_nothing_while_nothing_moves():
    bed = GrainBed.deposit(length=0.05, width=0.05, d50=0.005, sigma_phi=0.5, layers=1, seed=2)
    runs = []
    for on in (False, True):
        patch = Patch(bed, shields=0.005, fluid_feedback=on)
        res = patch.run(duration=0.02)
        runs.append((patch.bed.positions.copy(), patch._gconst.copy(), res.moving_series.max()))
    assert runs[0][2] == runs[1][2] == 0
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    # every per-grain constant but the factors a resting grain is known to withstand: with the feedback the
    # factor of steady flow can move, so the REST test works out the whole range, without it only the factor 1;
    # and but the terms of the velocity ratio the feedback keeps for each grain
    kept = np.ones(runs[0][1].shape[1], dtype=bool)
    kept[[G_F_LO, G_F_HI]] = False
    kept[G_VR_KEY:G_VR_TERMS + 3] = False
    np.testing.assert_array_equal(runs[0][1][:, kept], runs[1][1][:, kept])


def test_the_flow_loses_the_drag_of_grains_only_once_they_move_faster_than_the_least_speed():
    """A free grain released at rest: below feedback_min_speed u* its drag stays with the bed (none kept), beyond
    it the flow loses it; with 0 it does from the first step."""
    bed = _one_grain_over_a_fixed_layer()
    dt = 1e-4
    kept = {}
    for least in (0.0, 0.1):
        patch = Patch(bed, shields=0.1, dt=dt, fluid_feedback=True, feedback_min_speed=least)
        patch.run(duration=dt)
        speed = float(np.linalg.norm(patch.bed.velocities[-1]))
        kept[least] = patch._drag.sum()
        assert 0.0 < speed < 0.1 * patch.shear_velocity       # (about 0.02 u* after one step)
    assert kept[0.0] > 0.0 and kept[0.1] == 0.0
    patch = Patch(bed, shields=0.1, dt=dt, fluid_feedback=True)
    res = patch.run(duration=50 * dt, record_every=1)
    speed = np.linalg.norm(np.array(res.records["velocity"])[:, -1], axis=1)
    assert speed[-1] > 0.1 * patch.shear_velocity
    assert patch._drag.sum() > 0.0


def test_bad_feedback_relaxation_is_refused():
    with pytest.raises(ValueError, match="feedback_relaxation"):
        Patch(_one_grain_over_a_fixed_layer(), shields=0.1, feedback_relaxation=0.0)
    with pytest.raises(ValueError, match="fluid_feedback"):
        Patch(_one_grain_over_a_fixed_layer(), shields=0.1, fluid_feedback="yes")
    with pytest.raises(ValueError, match="feedback_min_speed"):
        Patch(_one_grain_over_a_fixed_layer(), shields=0.1, feedback_min_speed=-0.1)


def test_the_component_hands_the_option_to_its_patches():
    """BedloadDNS(..., fluid_feedback=True): every node's patch runs with the flow's loss, and moves less at tau* = 0.3."""
    from landlab import RasterModelGrid

    from landlab_bedload_dns import BedloadDNS

    fluxes = []
    for on in (False, True):
        grid = RasterModelGrid((3, 3), xy_spacing=5.0)
        depth, shields = 0.05, 0.3
        grid.add_field("topographic__elevation", -shields * 1.65 * 0.005 / depth * grid.x_of_node, at="node")
        grid.add_full("surface_water__depth", depth, at="node")
        comp = BedloadDNS(grid, patch_length=20, patch_width=10, layers=2, sample_duration=0.1, spinup=0.1, seed=1,
                          fluid_feedback=on)
        comp.run_one_step(60.0)
        patches = comp.patches
        assert patches and all(p.options.fluid_feedback is on for p in patches.values())
        fluxes.append(float(grid.at_node["bedload_sediment__einstein_number"][grid.core_nodes].mean()))
    # six reference beds at tau* = 0.3: 2.7 against 0.26 (docs/validation.md 1f); a factor 2 leaves room
    # for one small bed
    assert fluxes[1] < 0.5 * fluxes[0]


def test_momentum_budget_closes_and_a_lone_free_grain_keeps_all_the_drag():
    """The phases of the steps add up to the net change (bookkeeping); a free grain touching nothing gains the
    whole drag impulse (Newton: (m + m_a) dv/dt = F), to the error of taking the drag once a step."""
    dt = 1e-4
    res = Patch(_one_grain_over_a_fixed_layer(), shields=0.1, dt=dt).run(duration=30 * dt)
    b = res.momentum_budget
    phases = ("isolated", "contact_impulses", "contacts_dropped", "advance", "safety_net", "settling")
    assert sum(b[k] for k in phases) == pytest.approx(b["net"], abs=1e-12)
    assert b["drag"] == pytest.approx(res.moving_drag_series.sum() * dt * 0.04 * 0.04, rel=1e-12)
    # the drag is taken at each step's end while the grain speeds up: first order in dt (1.0020 at 1e-4, 1.0010 at
    # 5e-5)
    assert b["net"] == pytest.approx(1.0, abs=4e-3)
    for event in ("impacts_on_stationary", "holding_partners", "pairs_through_supports", "stalls"):
        assert b[event] == 0.0
    bed = GrainBed.deposit(length=0.1, width=0.05, d50=0.005, sigma_phi=0.5, layers=2, seed=3)
    dense = Patch(bed, shields=0.3, turbulence="synthetic", seed=3).run(duration=0.05, spinup=0.05).momentum_budget
    assert sum(dense[k] for k in phases) == pytest.approx(dense["net"], abs=1e-9)
    assert dense["impacts_on_stationary"] < 0.0


def test_kept_velocity_ratio_is_the_ratio_to_the_last_bit():
    """A grain's kept terms give :func:`velocity_ratio` exactly, as they are made, reused, and made again for a new
    height, bin height or z0 (every bin, below z0 and above the last bin)."""
    from landlab_bedload_dns.forcing import _velocity_ratio_kept

    rng = np.random.default_rng(4)
    drag = rng.uniform(0.0, 0.01, FB_BINS)
    drag[::7] = 0.0                                 # bins where phi is 1
    phi, deficit = np.empty(FB_BINS), np.empty(FB_BINS + 1)
    gconst = np.full((1, N_GCONST), np.nan)
    for dz, z0 in ((1e-3, 1e-4), (5e-4, 1e-4), (5e-4, 2e-4)):
        stress_profile(drag, 1.0, dz, z0, phi, deficit)
        for s in np.r_[-1e-3, 0.0, 1e-4, rng.uniform(0.0, FB_BINS * dz, 50), FB_BINS * dz, 2 * FB_BINS * dz]:
            want = velocity_ratio(s, phi, deficit, dz, z0)
            for _ in range(2):                      # made, then read back
                assert _velocity_ratio_kept(0, s, phi, deficit, dz, z0, gconst) == want
            assert gconst[0, G_VR_KEY] == s
        assert np.isfinite(gconst[0, G_VR_TERMS:G_VR_TERMS + 3]).all()
