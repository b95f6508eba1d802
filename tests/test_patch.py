"""Patch API: options, bad input, the dataset of a run."""

import numpy as np
import pytest
import xarray as xr

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.forcing import refresh_forcing, shelter_neighbourhood
from landlab_bedload_dns.layout import G_EXPOSED, G_NSHEL, G_SHEL
from landlab_bedload_dns.states import FREE


def falling_grain():
    return GrainBed.from_arrays([[0.025, 0.025, 0.5]], [0.005], [False], 0.05, 0.05)


def test_dataset_round_trip(tmp_path):
    res = Patch(falling_grain(), dt=1e-3, seed=3).run(duration=0.05, record_every=10)
    path = tmp_path / "run.nc"
    res.to_netcdf(path)
    ds = xr.open_dataset(path)
    assert ds["position"].shape == (5, 1, 3)
    assert ds["q"].attrs["units"] == "m**2/s"
    assert ds["position"].attrs["units"] == "m"
    assert ds.attrs["seed"] == 3 and ds.attrs["option_drag_law"] == "dallavalle"
    assert int(ds["state"][-1, 0]) == FREE
    # one moving grain: q = V v_x / (L W) = 0 in still water; v_z is negative
    np.testing.assert_allclose(ds["q"], 0.0, atol=1e-15)
    assert float(ds["velocity"][-1, 0, 2]) < 0
    ds.close()


def test_flux_of_a_grain_carried_by_a_uniform_stream():
    """Without gravity a free grain is dragged toward the stream speed: q = V v_x / (L W)."""
    bed = falling_grain()
    res = Patch(bed, g=0.0, uniform_flow=0.2, dt=1e-3).run(duration=1.0)
    v = res.bed.velocities[0, 0]
    assert 0.15 < v < 0.2
    vol = np.pi / 6 * 0.005**3
    assert res.flux_series[-1] == pytest.approx(vol * v / (0.05 * 0.05), rel=1e-12)


@pytest.mark.parametrize("shields", [0.1, pytest.param(0.3, marks=pytest.mark.slow)])
def test_flux_is_the_volume_the_grains_carry(shields):
    """The flux series sum V v_x / (L W) over moving grains, averaged over a window, is the volume that
    crosses the patch: sum V dx / (dt L W) from the grains' displacements step by step (reference bed,
    A = 1).  They differ by the velocity at a step's end against its mean over the step: on three beds
    at tau* = 0.1 0.3-1.6 %, at 0.3 0.1 %; 5 % allows for that.  Grains in a moving state that stand still
    with a velocity would count flux they do not carry: pressed against moving neighbours, waiting out
    sub-step after sub-step (16 % at tau* = 0.1 on this bed before holding partners carried grains), or
    flying in a group that the safety net put back to the same start in every sub-step (22 % at 0.3)."""
    bed = GrainBed.deposit(length=0.2, width=0.1, d50=0.005, sigma_phi=0.5, layers=4, seed=1)
    patch = Patch(bed, shields=shields, turbulence="synthetic", amplitude=1.0, seed=1)
    patch.run(duration=0.3)
    res = patch.run(duration=0.2, record_every=1)
    x = np.array(res.records["position"])[:, :, 0]
    dx = np.diff(x, axis=0)
    dx -= bed.length * np.round(dx / bed.length)
    volumes = np.pi / 6 * bed.diameters**3
    carried = (dx * volumes).sum(axis=1) / (patch.dt * bed.length * bed.width)
    counted = res.flux_series[1:]
    assert counted.mean() > 0.0
    assert carried.mean() == pytest.approx(counted.mean(), rel=0.05)


@pytest.mark.parametrize("kwargs, name", [
    (dict(dt=0.0), "dt"), (dict(dt=-1e-3), "dt"), (dict(mode="spin"), "mode"),
    (dict(drag_law="stokes"), "drag_law"), (dict(restitution_dry=1.5), "restitution_dry"),
    (dict(rho_s=900.0), "rho_s"), (dict(substep_fraction=0.0), "substep_fraction"),
    (dict(shields=-0.1), "shields"), (dict(shields=float("nan")), "shields"),
    (dict(moving_contacts="soft"), "moving_contacts"),
    (dict(track_spin=1), "track_spin"), (dict(track_spin=True, mode="slide"), "mode"),
    (dict(track_spin=True, impact_friction=0.5), "impact_friction"),
    (dict(flow_update_interval=0.0), "flow_update_interval"),
    (dict(flow_update_interval=float("inf")), "flow_update_interval"),
])
def test_bad_options_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Patch(falling_grain(), **kwargs)


@pytest.mark.parametrize("dt", [1e-3, 5e-4, 2e-3])
def test_flow_is_refreshed_at_the_same_times_whatever_the_step(dt):
    """The datum and the resting grains' forcing are refreshed every ``flow_update_interval`` (10 ms) of
    simulated time, so 0.1 s in two runs of 0.05 s refresh ten times at any of these steps."""
    bed = GrainBed.deposit(length=0.06, width=0.06, d50=0.005, layers=1, seed=1)
    patch = Patch(bed, shields=0.05, dt=dt)
    times = []
    refresh = patch._update_flow
    patch._update_flow = lambda *a, **k: (times.append(patch.time), refresh(*a, **k))[1]
    patch.run(duration=0.05)
    patch.run(duration=0.05)
    np.testing.assert_allclose(times, 0.01 * np.arange(1, 11), rtol=0, atol=1e-12)


def test_run_rejects_bad_durations():
    patch = Patch(falling_grain())
    for kw, name in ((dict(duration=0.0), "duration"), (dict(duration=1.0, spinup=-1.0), "spinup"),
                     (dict(duration=1.0, record_every=0), "record_every")):
        with pytest.raises(ValueError, match=name):
            patch.run(**kw)
    assert patch.time == 0.0


def test_too_large_a_step_is_refused():
    bed = falling_grain()
    bed.velocities[0] = [0.0, 0.0, -5.0]
    with pytest.raises(RuntimeError, match="dt"):
        Patch(bed, dt=0.5, max_substeps=10, drag=False).run(duration=1.0)


def test_flux_stderr_by_blocking_sees_correlation():
    """White noise: the plain standard error; a slow AR(1) series: about sqrt((1 + phi) / (1 - phi)) larger."""
    from landlab_bedload_dns.patch import PatchResult

    rng = np.random.default_rng(0)
    n = 2**14
    res = PatchResult.__new__(PatchResult)
    res.flux_series = rng.standard_normal(n)
    assert res.flux_stderr == pytest.approx(1 / np.sqrt(n), rel=0.3)
    phi = 0.9
    x = np.empty(n)
    x[0] = 0.0
    noise = rng.standard_normal(n)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + noise[k]
    res.flux_series = x
    sigma = 1 / np.sqrt(1 - phi**2)
    expected = sigma * np.sqrt((1 + phi) / (1 - phi) / n)
    assert res.flux_stderr == pytest.approx(expected, rel=0.35)


def test_small_patch_and_a_grain_reaching_the_floor_give_warnings():
    from landlab_bedload_dns.diagnostics import FloorWarning, PatchSizeWarning

    d = 0.001
    fixed = np.array([[0.5, 0.5, 0.5], [3.5, 0.5, 0.5], [0.5, 3.5, 0.5], [3.5, 3.5, 0.5]]) * d
    falling = np.array([[2.0, 2.0, 3.0]]) * d           # above a gap in the fixed layer
    bed = GrainBed.from_arrays(np.vstack([fixed, falling]), np.full(5, d), [1, 1, 1, 1, 0], 4.5 * d, 4.5 * d)
    with pytest.warns(PatchSizeWarning, match="largest grain"):
        patch = Patch(bed)
    with pytest.warns(FloorWarning, match=r"1 grains reached the floor.*first: grain 4 at t = "):
        res = patch.run(duration=0.1)
    assert res.diagnostics["reached_floor"] == 1


def test_incremental_flow_refresh_equals_a_full_one():
    """Sheltering recomputed only around grains that moved gives what recomputing every grain gives.

    Refreshes between the patch's own ones, until one of them moved the datum and three did not (the
    grains around those that changed are found with the datum of the refresh).
    """
    import copy

    bed = GrainBed.deposit(length=0.08, width=0.04, d50=0.005, sigma_phi=0.5, layers=2, seed=3)
    patch = Patch(bed, shields=0.1, turbulence="synthetic", seed=2)
    patch.run(duration=0.05)
    seen = {True: 0, False: 0}
    for _ in range(60):
        patch.run(duration=0.005)                      # ends between two refreshes: grains moved since
        full = copy.deepcopy(patch)
        full._refresh_positions = None                 # no record of the last refresh: everything is recomputed
        datum = patch.datum
        queued = patch._update_flow()
        assert full._update_flow() == queued
        np.testing.assert_array_equal(patch._gconst, full._gconst)
        np.testing.assert_array_equal(patch._dirty, full._dirty)
        seen[patch.datum != datum] += 1
        if seen[True] >= 1 and seen[False] >= 3:
            break
    assert seen[True] >= 1 and seen[False] >= 3, seen


def test_sheltering_refresh_sees_where_a_sheltering_grain_was():
    """A grain that leaves the place from which it sheltered another: the other's sheltering is recomputed.

    The strongest sheltering grain of a resting grain is moved to just downstream of it; sheltering
    recomputed around the grains that changed (``shelter_neighbourhood``) must give what recomputing
    every grain gives.  It fails when only the strip downstream of the new place is searched.
    """
    from landlab_bedload_dns.cells import cell_move

    bed = GrainBed.deposit(length=0.08, width=0.04, d50=0.005, sigma_phi=0.5, layers=2, seed=3)
    patch = Patch(bed, shields=0.06, seed=2)
    b, g, c = patch.bed, patch._gconst, patch._cells
    i = next(k for k in np.argsort(-g[:, G_NSHEL]) if b.state[k] == 1 and g[k, G_EXPOSED] > 0)
    before = g[i].copy()
    terms = g[i, G_SHEL:G_SHEL + 3 * int(g[i, G_NSHEL])].reshape(-1, 3)
    top = terms[np.argmax(terms[:, 2]), 0]          # the top of the strongest sheltering grain
    j = int(np.argmin(np.abs(b.positions[:, 2] + b.radii - top)))
    old = b.positions.copy()
    cell_move(c.levels, c.z0, c.head, c.next, c.grain_class, b.positions, j,
              (b.positions[i, 0] + 0.005) % b.length, b.positions[j, 1], b.positions[j, 2])
    exposed = g[:, G_EXPOSED] > 0
    out = {}
    for name in ("neighbourhood", "every grain"):
        gc, dirty, dirty_list, ndirty = g.copy(), patch._dirty.copy(), patch._dirty_list.copy(), patch._ndirty.copy()
        near = np.ones(b.n_grains, dtype=bool)
        if name == "neighbourhood":
            near[:] = False
            shelter_neighbourhood(np.array([j]), old, b.positions, gc, patch._par, b.length, b.width,
                                  c.levels, c.z0, c.head, c.next, near)
        queued = refresh_forcing(exposed, False, b.positions, b.state, gc, patch._par, b.length, b.width,
                                 c.levels, c.z0, c.head, c.next, dirty, dirty_list, ndirty, near)
        out[name] = (queued, gc, dirty)
    assert out["neighbourhood"][0] == out["every grain"][0]
    np.testing.assert_array_equal(out["neighbourhood"][1], out["every grain"][1])
    np.testing.assert_array_equal(out["neighbourhood"][2], out["every grain"][2])
    assert not np.array_equal(out["every grain"][1][i, G_SHEL:], before[G_SHEL:])     # it changed


@pytest.mark.parametrize("turbulence, advection", [(None, np.inf), ("synthetic", np.inf), ("synthetic", 0.5)])
@pytest.mark.parametrize("first", [0.001, 0.037])
def test_a_run_split_anywhere_equals_one_run(turbulence, advection, first):
    """Step times are products (k dt), refreshes follow the patch's own step count, the record is read on
    its whole grid: 100 steps in two runs of any length equal one run of 100 steps."""
    bed = GrainBed.deposit(length=0.06, width=0.04, d50=0.005, sigma_phi=0.5, layers=1, seed=4)
    make = lambda: Patch(bed, shields=0.1, turbulence=turbulence, seed=3, advection_velocity=advection)  # noqa: E731
    one = make()
    one.run(duration=0.1)
    pieces = make()
    pieces.run(duration=first)
    pieces.run(duration=0.1 - first)
    np.testing.assert_array_equal(pieces.bed.positions, one.bed.positions)
    np.testing.assert_array_equal(pieces.bed.velocities, one.bed.velocities)
    assert pieces.time == one.time
