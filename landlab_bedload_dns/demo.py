"""The demo scene: a small sloping gravel channel, BedloadDNS on it, and what it writes.

Examples
--------
>>> grid = sloping_channel()
>>> sorted(grid.at_node)
['surface_water__depth', 'topographic__elevation']
>>> h = grid.at_node["surface_water__depth"].reshape(grid.shape)
>>> bool(h[3].min() > h[2].max() > 0.0), float(h[1].max())
(True, 0.0)
"""

import time
import warnings

import numpy as np
from landlab import RasterModelGrid
from tqdm import tqdm

from .component import BedloadDNS
from .diagnostics import PatchSizeWarning
from .io import write_netcdf


def sloping_channel(shape=(8, 12), spacing=2.0, slope=0.012, pool_slope=0.0005, pool_start=0.65,
                    max_depth=0.08, water_width=0.7):
    """A straight gravel channel: a riffle sloping down in +x, then a nearly flat pool.

    Closed walls along the top, bottom and upstream edges; the downstream
    edge is an open outlet.  The bed falls at ``slope`` over the first
    ``pool_start`` of the length and at ``pool_slope`` after it.  The water
    is ``max_depth`` deep on the centre line and shallows as
    ``1 - (y' / (water_width W / 2))**2`` across the channel (``W``: the
    width between the walls), leaving the outer banks dry.

    Parameters
    ----------
    shape : (rows, columns)
    spacing : float
        Node spacing (m).
    slope, pool_slope : float
        Bed slopes (m/m) of the riffle and the pool.
    pool_start : float
        Where the pool starts, as a fraction of the channel length.
    max_depth : float
        Centre-line depth (m).
    water_width : float
        Wetted width as a fraction of the width between the walls.

    Returns
    -------
    RasterModelGrid
        With ``topographic__elevation`` and ``surface_water__depth``.
    """
    grid = RasterModelGrid(shape, xy_spacing=spacing)
    x = grid.x_of_node
    x_pool = x.min() + pool_start * (x.max() - x.min())
    drop = np.where(x < x_pool, slope * (x - x.min()), slope * (x_pool - x.min()) + pool_slope * (x - x_pool))
    grid.add_field("topographic__elevation", drop.max() - drop, at="node", units="m")
    y_c = 0.5 * (grid.y_of_node.max() + grid.y_of_node.min())
    half = 0.5 * water_width * (grid.y_of_node.max() - grid.y_of_node.min())
    depth = max_depth * np.clip(1.0 - ((grid.y_of_node - y_c) / half) ** 2, 0.0, None)
    grid.add_field("surface_water__depth", depth, at="node", units="m")
    grid.set_closed_boundaries_at_grid_edges(False, True, True, True)
    return grid


def run_demo(output="bedload_demo.nc", figure="bedload_demo.png", steps=3, dt=60.0, porosity=0.35,
             workers=1, seed=0, progress=True, **component_options):
    """Run the demo: ``steps`` BedloadDNS steps with an Exner update; write netCDF and a PNG.

    Returns
    -------
    grid, component, rows
        The grid, the component and one summary dict per step.
    """
    grid = sloping_channel()
    options = {"patch_length": 12, "patch_width": 8, "layers": 2, "sample_duration": 0.2, "spinup": 0.1,
               "seed": seed, **component_options}
    executor = None
    if workers > 1:
        import concurrent.futures

        executor = concurrent.futures.ProcessPoolExecutor(workers)
    try:
        with warnings.catch_warnings():          # small on purpose; the summary says so
            warnings.simplefilter("ignore", PatchSizeWarning)
            comp = BedloadDNS(grid, executor=executor, progress=False, **options)
        z = grid.at_node["topographic__elevation"]
        core = grid.core_nodes
        rows = []
        bar = tqdm(range(steps), desc="bedload-dns demo", unit="step", disable=not progress)
        for k in bar:
            t0 = time.perf_counter()
            comp.run_one_step(dt)
            q_link = grid.at_link["bedload_sediment__unit_volume_flux"]
            dz = -dt * grid.calc_flux_div_at_node(q_link) / (1.0 - porosity)
            z[core] += dz[core]
            write_netcdf(grid, output, component=comp, time=(k + 1) * dt, append=k > 0)
            rep = comp.report
            qs = grid.at_node["bedload_sediment__einstein_number"][core]
            rows.append({"time": (k + 1) * dt, "run": rep["run"] + rep["from_curve"], "dry": rep["dry"],
                         "below": rep["below_threshold"], "steady": rep["steady"], "q_star_max": float(qs.max()),
                         "q_star_mean": float(qs.mean()), "dz_min": float(dz[core].min()),
                         "dz_max": float(dz[core].max()), "wall": time.perf_counter() - t0})
        bar.close()
    finally:
        if executor is not None:
            executor.shutdown()
    if figure:
        plot_fields(grid, figure)
    return grid, comp, rows


def plot_fields(grid, path):
    """Save maps of the flux magnitude and the median pocket friction angle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from landlab.plot import imshow_grid

    fig, axes = plt.subplots(2, 1, figsize=(7, 6), constrained_layout=True)
    plt.sca(axes[0])
    imshow_grid(grid, grid.at_node["bedload_sediment__unit_volume_flux_magnitude"] * 1e6, cmap="viridis",
                var_name="bedload flux (mm**2/s)", color_for_closed="0.85")
    axes[0].set_title("bedload volume flux per unit width")
    plt.sca(axes[1])
    angle = grid.at_node["bed_surface_grain__pocket_friction_angle_median"]
    shown = angle[grid.core_nodes][np.isfinite(angle[grid.core_nodes])]
    limits = (float(shown.min()), float(shown.max())) if shown.size else (0.0, 90.0)
    imshow_grid(grid, np.where(np.isfinite(angle), angle, limits[0]), cmap="magma", limits=limits,
                var_name="median pocket angle (deg)", color_for_closed="0.85")
    axes[1].set_title("median pocket friction angle of exposed resting grains")
    fig.savefig(path, dpi=110)
    plt.close(fig)
