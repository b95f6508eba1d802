"""BedloadDNS: Landlab's component contract, the skip rules, coupling, parallel runs, netCDF and BMI."""

import collections
import concurrent.futures
import inspect
import textwrap

import numpy as np
import pytest
import xarray as xr
from landlab import Component, FieldError, HexModelGrid, NetworkModelGrid, RasterModelGrid
from landlab import components as landlab_components
from landlab.bmi import wrap_as_bmi
from landlab.io.netcdf import from_netcdf

from landlab_bedload_dns import BedloadDNS
from landlab_bedload_dns.grid_vectors import node_gradient_vectors
from landlab_bedload_dns.io import write_netcdf

# small, quick patches: 12 x 8 D50, one mobile layer, short windows
SMALL = {"patch_length": 12, "patch_width": 8, "layers": 1, "sample_duration": 0.05, "spinup": 0.05}
RHO, RHO_S, G, D50 = 1000.0, 2650.0, 9.81, 0.005
_REQUIRED_ATTRS = {"doc", "mapping", "dtype", "intent", "optional", "units"}
_VALID_LOCS = {"grid", "node", "link", "patch", "corner", "face", "cell"}


def slope_for(shields, depth, d50=D50):
    """Slope giving ``shields`` at ``depth``: tau* = h S / (R D50)."""
    return shields * (RHO_S / RHO - 1.0) * d50 / depth


def channel(shape=(4, 6), spacing=5.0, shields=0.1, depth=0.05, closed_outlet=False):
    """A raster channel sloping in +x: walls top, bottom and left; outlet on the right (open unless closed)."""
    grid = RasterModelGrid(shape, xy_spacing=spacing)
    grid.add_field("topographic__elevation", -slope_for(shields, depth) * grid.x_of_node, at="node")
    grid.add_full("surface_water__depth", depth, at="node")
    grid.set_closed_boundaries_at_grid_edges(closed_outlet, True, True, True)
    return grid


def outputs(grid):
    return {f"{at}:{name}": grid[at][name].copy() for name, meta in BedloadDNS._info.items()
            if meta["intent"] == "out" for at in [meta["mapping"]]}


def assert_same_outputs(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# --------------------------------------------------------- the component contract
def test_metadata_like_landlab_test_components():
    assert BedloadDNS._unit_agnostic in (True, False) and BedloadDNS._unit_agnostic is False
    assert BedloadDNS._name == "BedloadDNS"
    assert "@article" in BedloadDNS._cite_as and "Schmeeckle" in BedloadDNS._cite_as
    for name, meta in BedloadDNS._info.items():
        assert set(meta) == _REQUIRED_ATTRS, name
        np.dtype(meta["dtype"])
        assert meta["mapping"] in _VALID_LOCS, name
        assert meta["intent"] in ("in", "out", "inout"), name
        assert isinstance(meta["doc"], str) and meta["doc"], name
    assert list(inspect.signature(BedloadDNS.run_one_step).parameters) == ["self", "dt"]
    assert not hasattr(BedloadDNS, "update")


def test_created_from_zero_valued_inputs_with_output_fields():
    """Landlab's test_component_output_fields: every input (optional ones too) added as zeros."""
    grid = RasterModelGrid((10, 10))
    for name, meta in BedloadDNS._info.items():
        if meta["intent"].startswith("in"):
            grid.add_zeros(name, at=meta["mapping"], dtype=meta["dtype"])
    BedloadDNS(grid)
    for name, meta in BedloadDNS._info.items():
        if meta["intent"].endswith("out") and not meta["optional"]:
            assert name in grid[meta["mapping"]], name
            assert grid[meta["mapping"]][name].dtype == np.dtype(meta["dtype"]), name


def test_shared_field_docs_equal_landlab_docs():
    theirs = collections.defaultdict(set)
    for cls in vars(landlab_components).values():
        if inspect.isclass(cls) and issubclass(cls, Component) and cls is not Component:
            for name, meta in getattr(cls, "_info", {}).items():
                theirs[name].add(meta["doc"])
    shared = [name for name in BedloadDNS._info if name in theirs]
    assert {"topographic__elevation", "surface_water__depth", "water_surface__gradient",
            "channel_bottom_sediment_grain__d50_diameter"} <= set(shared)
    for name in shared:
        assert theirs[name] == {BedloadDNS._info[name]["doc"]}, name


def test_refuses_a_network_grid():
    grid = NetworkModelGrid(((0.0, 1.0), (0.0, 0.0)), [(0, 1)])
    with pytest.raises(TypeError, match="NetworkModelGrid"):
        BedloadDNS(grid)


@pytest.mark.parametrize("kwargs, match", [
    ({"d50": -0.001}, "d50"), ({"sigma_phi": -1.0}, "sigma_phi"), ({"strategy": "fast"}, "strategy"),
    ({"sample_duration": 0.0}, "sample_duration"), ({"mode": "hover"}, "mode"), ({"executor": 3}, "executor"),
    ({"skip_below": "never"}, "skip_below"),
])
def test_bad_parameters_are_named(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        BedloadDNS(channel(), **kwargs)


@pytest.mark.parametrize("case", ["int depth", "depth at links", "gradient at nodes", "d50 at links",
                                  "missing depth"])
def test_input_fields_of_wrong_dtype_or_location_are_named(case):
    grid = RasterModelGrid((3, 4))
    grid.add_zeros("topographic__elevation", at="node")
    if case != "missing depth":
        at, dtype = ("link", float) if case == "depth at links" else ("node", int if case == "int depth" else float)
        grid.add_zeros("surface_water__depth", at=at, dtype=dtype)
    if case == "gradient at nodes":
        grid.add_zeros("water_surface__gradient", at="node")
    if case == "d50 at links":
        grid.add_zeros("channel_bottom_sediment_grain__d50_diameter", at="link")
    field = {"gradient at nodes": "water_surface__gradient",
             "d50 at links": "channel_bottom_sediment_grain__d50_diameter"}.get(case, "surface_water__depth")
    with pytest.raises(TypeError, match=field) as err:
        BedloadDNS(grid)
    assert isinstance(err.value, FieldError)


# --------------------------------------------------------------- skip rules
def test_dry_and_below_threshold_nodes_have_zero_flux_and_are_not_run():
    grid = channel(shape=(5, 6), shields=0.1)
    h = grid.at_node["surface_water__depth"]
    row = np.round(grid.y_of_node / grid.dy)
    h[row == 1] = 0.0004                        # below min_depth: dry
    h[row == 3] = 0.001                         # wet, tau* = 0.1 * 0.001 / 0.05 = 0.002: far below threshold
    comp = BedloadDNS(grid, min_depth=0.0005, **SMALL)
    comp.run_one_step(60.0)
    rep = comp.report
    core = grid.core_nodes
    dry = core[row[core] == 1]
    below = core[row[core] == 3]
    run = core[row[core] == 2]
    assert (rep["dry"], rep["below_threshold"], rep["run"]) == (dry.size, below.size, run.size)
    assert rep["skip_below"][next(iter(rep["skip_below"]))] > 0.002
    assert set(comp.patches) == set(run.tolist())
    q = grid.at_node["bedload_sediment__unit_volume_flux_magnitude"]
    assert np.all(q[dry] == 0.0) and np.all(q[below] == 0.0) and np.all(q[run] > 0.0)
    # the bed under skipped nodes still has its (static) pocket angles
    assert np.all(np.isfinite(grid.at_node["bed_surface_grain__pocket_friction_angle_median"][core]))
    np.testing.assert_allclose(grid.at_node["bed_surface__shields_number"][below], 0.002, rtol=1e-12)


def test_steady_flow_with_nothing_moving_is_not_rerun():
    grid = channel(shape=(3, 4), shields=0.003)
    # loose grains settle (those that land keep their spin, track_spin, and roll on for a while)
    comp = BedloadDNS(grid, turbulence=None, skip_below=0.0, **{**SMALL, "spinup": 0.3})
    comp.run_one_step(60.0)
    assert comp.report["run"] == 2
    times = {n: p.time for n, p in comp.patches.items()}
    assert all(p._nmov[0] == 0 for p in comp.patches.values())   # the scene: nothing moves at the end
    before = outputs(grid)
    comp.run_one_step(60.0)
    assert comp.report["steady"] == 2 and comp.report["run"] == 0
    assert {n: p.time for n, p in comp.patches.items()} == times
    assert_same_outputs(before, outputs(grid))


# ------------------------------------------------------------ direction and flux
@pytest.mark.parametrize("make_grid", ["raster", "hex"])
def test_flux_points_down_the_water_surface_gradient(make_grid):
    if make_grid == "raster":
        grid = RasterModelGrid((5, 5), xy_spacing=4.0)
    else:
        grid = HexModelGrid((5, 5), spacing=4.0)
    direction = np.array([np.cos(0.6), np.sin(0.6)])
    s = slope_for(0.1, 0.05)
    grid.add_zeros("topographic__elevation", at="node")   # flat bed: the water surface sets the slope
    eta = -s * (direction[0] * grid.x_of_node + direction[1] * grid.y_of_node)
    grid.add_field("water_surface__gradient", grid.calc_grad_at_link(eta), at="link")
    grid.add_full("surface_water__depth", 0.05, at="node")
    comp = BedloadDNS(grid, strategy="response-curve", **SMALL)     # one q* for all nodes
    comp.run_one_step(60.0)
    core = grid.core_nodes
    np.testing.assert_allclose(grid.at_node["bed_surface__shields_number"][core], 0.1, rtol=1e-12)
    np.testing.assert_allclose(grid.at_node["bed_surface__shear_stress"][core], RHO * G * 0.05 * s, rtol=1e-9)
    q = grid.at_link["bedload_sediment__unit_volume_flux"]
    # each link carries the down-slope vector's component: sign and size follow -grad(eta) . e
    ex = (grid.x_of_node[grid.node_at_link_head] - grid.x_of_node[grid.node_at_link_tail]) / grid.length_of_link
    ey = (grid.y_of_node[grid.node_at_link_head] - grid.y_of_node[grid.node_at_link_tail]) / grid.length_of_link
    along = ex * direction[0] + ey * direction[1]
    magnitude = grid.at_node["bedload_sediment__unit_volume_flux_magnitude"][core[0]]
    assert magnitude > 0
    touching_core = np.isin(grid.node_at_link_tail, core) | np.isin(grid.node_at_link_head, core)
    active = np.zeros(grid.number_of_links, dtype=bool)
    active[grid.active_links] = True
    np.testing.assert_allclose(q[active & touching_core], magnitude * along[active & touching_core], rtol=1e-9,
                               atol=1e-12 * magnitude)
    assert np.all(q[~(active & touching_core)] == 0.0)
    # the node vector recovered from the links is the down-slope vector
    qx, qy = node_gradient_vectors(grid, q)
    np.testing.assert_allclose(qx[core], magnitude * direction[0], rtol=1e-9)
    np.testing.assert_allclose(qy[core], magnitude * direction[1], rtol=1e-9)


def test_uniform_channel_gives_uniform_forcing_and_flux_within_statistics():
    grid = channel(shape=(4, 8), shields=0.08)
    comp = BedloadDNS(grid, **SMALL)
    comp.run_one_step(60.0)
    core = grid.core_nodes
    ts = grid.at_node["bed_surface__shields_number"][core]
    np.testing.assert_allclose(ts, 0.08, rtol=1e-12)
    q = grid.at_node["bedload_sediment__einstein_number"][core]
    assert np.all(q > 0)
    # upstream half against downstream half (independent beds): Welch's t from the node-to-node scatter
    x = grid.x_of_node[core]
    up, down = q[x < np.median(x)], q[x >= np.median(x)]
    t = (up.mean() - down.mean()) / np.sqrt(up.var(ddof=1) / up.size + down.var(ddof=1) / down.size)
    assert abs(t) < 4.0


def test_exner_update_conserves_sediment_in_a_closed_domain():
    grid = channel(shape=(5, 6), shields=0.12, closed_outlet=True)
    z = grid.at_node["topographic__elevation"]
    comp = BedloadDNS(grid, **SMALL)
    porosity = 0.35
    area = grid.cell_area_at_node
    volume0 = np.sum(z[grid.core_nodes] * area[grid.core_nodes])
    moved = 0.0
    for _ in range(2):
        comp.run_one_step(600.0)
        dzdt = -grid.calc_flux_div_at_node(grid.at_link["bedload_sediment__unit_volume_flux"]) / (1 - porosity)
        z[grid.core_nodes] += 600.0 * dzdt[grid.core_nodes]
        moved += np.sum(np.abs(600.0 * dzdt[grid.core_nodes]) * area[grid.core_nodes])
    assert moved > 0.0
    volume = np.sum(z[grid.core_nodes] * area[grid.core_nodes])
    assert abs(volume - volume0) <= 1e-12 * moved


# ------------------------------------------------------------------- strategies
def test_response_curve_serves_nodes_from_cached_rungs():
    grid = channel(shape=(4, 6), shields=0.1)
    z = grid.at_node["topographic__elevation"]
    comp = BedloadDNS(grid, strategy="response-curve", **SMALL)
    comp.run_one_step(60.0)
    rep = comp.report
    core = grid.core_nodes
    assert rep["from_curve"] == core.size and rep["run"] == 0 and rep["curve_runs"] == 2
    assert np.isfinite(rep["curve_rel_error"])
    q = grid.at_node["bedload_sediment__einstein_number"][core]
    np.testing.assert_allclose(q, q[0], rtol=1e-12)
    # a steeper channel inside the same rung: no new run, a value between the two rungs' q*
    grid.at_node["topographic__elevation"][:] = z * 1.05
    comp.run_one_step(60.0)
    assert comp.report["curve_runs"] == 0
    curve = next(iter(comp._curves.values()))
    lo, hi = sorted(curve.points)
    qa, qb = curve.points[lo].einstein_number, curve.points[hi].einstein_number
    q2 = grid.at_node["bedload_sediment__einstein_number"][core]
    assert np.all((q2 - qa) * (q2 - qb) <= 0)


# -------------------------------------------------------------- executors, seeds
def _two_steps(**kwargs):
    grid = channel(shape=(3, 5), shields=0.1)
    comp = BedloadDNS(grid, seed=7, **SMALL, **kwargs)
    comp.run_one_step(60.0)
    grid.at_node["surface_water__depth"] *= 1.2
    comp.run_one_step(60.0)
    return outputs(grid)


def test_same_seed_same_fields_with_a_process_pool_and_threads():
    serial = _two_steps()
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        pooled = _two_steps(executor=pool, batch_size=1)
    assert_same_outputs(serial, pooled)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        threaded = _two_steps(executor=pool)
    assert_same_outputs(serial, threaded)
    grid = channel(shape=(3, 5), shields=0.1)
    BedloadDNS(grid, seed=8, **SMALL).run_one_step(60.0)
    assert not np.array_equal(grid.at_node["bedload_sediment__einstein_number"],
                              serial["node:bedload_sediment__einstein_number"])


def test_same_seed_same_fields_with_a_local_dask_cluster():
    distributed = pytest.importorskip("distributed")
    serial = _two_steps()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        with distributed.Client(c) as client:
            dasked = _two_steps(executor=client)
    assert_same_outputs(serial, dasked)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("field, value, match", [
    ("surface_water__depth", np.nan, "surface_water__depth"),
    ("surface_water__depth", -0.1, "surface_water__depth"),
    ("topographic__elevation", np.inf, "topographic__elevation"),
    ("channel_bottom_sediment_grain__d50_diameter", 0.0, "channel_bottom_sediment_grain__d50_diameter"),
])
def test_failed_step_raises_and_leaves_every_field_and_patch_as_it_was(field, value, match):
    grid = channel(shape=(3, 5), shields=0.1)
    grid.add_full("channel_bottom_sediment_grain__d50_diameter", D50, at="node")
    comp = BedloadDNS(grid, **SMALL)
    comp.run_one_step(60.0)
    before = outputs(grid)
    times = {n: p.time for n, p in comp.patches.items()}
    report = comp.report
    node = grid.core_nodes[1]
    grid.at_node[field][node] = value
    with pytest.raises(ValueError, match=match) as err:
        comp.run_one_step(60.0)
    assert f"node {node}" in str(err.value)
    assert_same_outputs(before, outputs(grid))
    assert {n: p.time for n, p in comp.patches.items()} == times and comp.report == report
    with pytest.raises(ValueError, match="dt"):
        comp.run_one_step(0.0)


# ------------------------------------------------------------------ netCDF, BMI
def test_netcdf_round_trip_keeps_values_and_units_and_appends_time(tmp_path):
    grid = channel(shape=(3, 5), shields=0.1)
    comp = BedloadDNS(grid, **SMALL)
    comp.run_one_step(60.0)
    path = tmp_path / "run.nc"
    write_netcdf(grid, path, component=comp, time=60.0)
    first = outputs(grid)
    back = from_netcdf(path)
    for name, meta in BedloadDNS._info.items():
        if name not in grid[meta["mapping"]]:
            continue
        np.testing.assert_array_equal(back[meta["mapping"]][name], grid[meta["mapping"]][name], err_msg=name)
    comp.run_one_step(60.0)
    write_netcdf(grid, path, component=comp, time=120.0, append=True)
    with xr.open_dataset(path) as ds:
        assert ds["time"].values.tolist() == [60.0, 120.0]
        for name, meta in BedloadDNS._info.items():
            if name not in grid[meta["mapping"]]:
                continue
            var = ds[f"at_{meta['mapping']}:{name}"]
            assert var.attrs["units"] == meta["units"] and var.attrs["long_name"] == meta["doc"], name
        np.testing.assert_array_equal(ds["at_node:bedload_sediment__einstein_number"].isel(time=0),
                                      first["node:bedload_sediment__einstein_number"])
        assert ds.attrs["BedloadDNS_seed"] == 0 and "package_version" in ds.attrs


def test_wrap_as_bmi_update_advances_time(tmp_path):
    config = tmp_path / "bedload.yaml"
    config.write_text(textwrap.dedent(f"""
        bedload_dns:
          patch_length: 12
          patch_width: 8
          layers: 1
          sample_duration: 0.05
        clock:
          start: 0.0
          stop: 600.0
          step: 60.0
        grid:
          RasterModelGrid:
            - [3, 4]
            - xy_spacing: 5.0
            - fields:
                node:
                  topographic__elevation:
                    constant:
                      - value: 0.0
                  surface_water__depth:
                    constant:
                      - value: 0.05
        """))
    Bmi = wrap_as_bmi(BedloadDNS)
    model = Bmi()
    model.initialize(str(config))
    assert model.get_component_name() == "BedloadDNS"
    assert model.get_var_units("bedload_sediment__unit_volume_flux") == "m**2/s"
    model.update()
    assert model.get_current_time() == 60.0
    assert np.all(model.get_value_ref("bed_surface__shear_stress") == 0.0)   # flat bed and water: no stress
    model.finalize()


def test_a_patch_failing_mid_step_leaves_fields_and_every_patch_as_they_were():
    grid = channel(shape=(3, 5), shields=0.005)
    comp = BedloadDNS(grid, dt_patch=0.004, max_substeps=4, skip_below=0.0, turbulence=None, **SMALL)
    comp.run_one_step(60.0)
    before = outputs(grid)
    state = {n: (p.time, p.bed.positions.copy()) for n, p in comp.patches.items()}
    last = grid.core_nodes[-1]
    grid.at_node["topographic__elevation"][last + 1] -= 0.5     # the outlet drops: the last node's flow is violent
    with pytest.raises(RuntimeError, match=f"node {last} .*max_substeps=4"):
        comp.run_one_step(60.0)                                  # the nodes before it ran, on copies
    assert_same_outputs(before, outputs(grid))
    for n, p in comp.patches.items():
        assert p.time == state[n][0]
        np.testing.assert_array_equal(p.bed.positions, state[n][1])


def test_small_patches_give_one_warning_for_the_component():
    from landlab_bedload_dns.diagnostics import PatchSizeWarning

    with pytest.warns(PatchSizeWarning, match="12 x 8 D50") as caught:
        comp = BedloadDNS(channel(shape=(3, 5)), **SMALL)
        comp.run_one_step(60.0)
    assert len([w for w in caught if w.category is PatchSizeWarning]) == 1
