"""Speed of BedloadDNS.run_one_step on a 20 x 20 raster grid (issue 5).

Run: ``python benchmarks/component.py [--quick]``.  Prints Markdown tables and writes
``benchmarks/results/component.csv``.

The grid: 20 x 20 nodes 5 m apart, a uniform bed slope in x, the water depth rising across the channel
so that the 324 core nodes span tau* = 0.04-0.15; closed side walls and upstream edge, open outlet.
Patches are small (12 x 8 D50, 2 layers, sigma_phi = 0.5, D50 = 5 mm; 0.1 s of grain motion per node
and step after a 0.05 s spin-up): the reference patch (40 x 20 D50, 4 layers) runs at 0.03 simulated s
per wall s, which would make one direct step on 324 nodes take over an hour.

1. ``strategy="response-curve"``: the first step (which builds the curve) and the next one (curve
   built; the target is under 5 s).
2. ``strategy="direct"``: one step on 1/4, 1/2 and all of the channel's columns wet (the others dry),
   in-process; the fitted exponent of wall time against nodes run (target: linear).
3. ``"direct"`` on all nodes with a 2-process pool against in-process (the same fields, checked).
4. The error between the strategies: node q* of the response curve against the direct run, in
   Shields-number bins (direct: the mean over the bin's nodes with its standard error).
"""

import argparse
import concurrent.futures
import time

import numpy as np
from landlab import RasterModelGrid

from landlab_bedload_dns import BedloadDNS
from _results import write_rows

SMALL = {"patch_length": 12, "patch_width": 8, "layers": 2, "sample_duration": 0.1, "spinup": 0.05}


def scene(shape=(20, 20), wet_columns=None):
    grid = RasterModelGrid(shape, xy_spacing=5.0)
    slope = 0.0165 / 2.0                                   # tau* = 0.1 at h = 0.1 m
    grid.add_field("topographic__elevation", slope * (grid.x_of_node.max() - grid.x_of_node), at="node")
    y = grid.y_of_node / grid.y_of_node.max()
    depth = 0.04 + 0.11 * y                                # tau* = 0.04 ... 0.15 across the channel
    if wet_columns is not None:
        depth = np.where(grid.x_of_node / grid.dx <= wet_columns, depth, 0.0)
    grid.add_field("surface_water__depth", depth, at="node")
    grid.set_closed_boundaries_at_grid_edges(False, True, True, True)
    return grid


def timed_step(grid, **kwargs):
    comp = BedloadDNS(grid, seed=1, **SMALL, **kwargs)
    t0 = time.perf_counter()
    comp.run_one_step(60.0)
    return comp, time.perf_counter() - t0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 6 x 6 grid, for the test that keeps this alive")
    args = parser.parse_args(argv)
    shape = (6, 6) if args.quick else (20, 20)
    rows = []
    timed_step(scene((3, 4)))                              # compile outside the timings

    grid_c = scene(shape)
    curve, t_build = timed_step(grid_c, strategy="response-curve")
    first = curve.report
    t0 = time.perf_counter()
    curve.run_one_step(60.0)
    t_curve = time.perf_counter() - t0
    print("| strategy | step | nodes served | patch runs | wall (s) |")
    print("|---|---|---|---|---|")
    print(f"| response-curve | first (builds {first['curve_runs']} rungs, {curve.settings['curve_beds']} beds each) | "
          f"{first['from_curve']} | {first['curve_patch_runs']} | {t_build:.2f} |")
    print(f"| response-curve | second (curve built) | {curve.report['from_curve']} | "
          f"{curve.report['curve_runs']} | {t_curve:.3f} |", flush=True)
    rows += [{"case": "response-curve first step", "nodes": curve.report["from_curve"], "wall_s": t_build},
             {"case": "response-curve second step", "nodes": curve.report["from_curve"], "wall_s": t_curve}]

    n_cols = shape[1] - 2
    runs = []
    for cols in sorted({max(1, n_cols // 4), max(1, n_cols // 2), n_cols}):
        grid = scene(shape, wet_columns=None if cols == n_cols else cols)
        comp, wall = timed_step(grid)
        runs.append((comp.report["run"], wall))
        rows.append({"case": f"direct, {cols} wet columns", "nodes": comp.report["run"], "wall_s": wall})
        print(f"| direct, in-process | {cols} of {n_cols} columns wet | {comp.report['run']} | "
              f"{comp.report['run']} | {wall:.2f} |", flush=True)
        if cols == n_cols:
            grid_direct, direct, t_serial = grid, comp, wall
    nodes, walls = np.array(runs, dtype=float).T
    exponent = np.polyfit(np.log(nodes), np.log(walls), 1)[0] if nodes.size > 1 else float("nan")

    grid_p = scene(shape)
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        BedloadDNS(scene((3, 4)), executor=pool, **SMALL).run_one_step(60.0)   # start the workers
        _, t_pool = timed_step(grid_p, executor=pool)
    outputs = [(m["mapping"], k) for k, m in BedloadDNS._info.items() if m["intent"] == "out"]
    same = all(np.array_equal(grid_p[at][k], grid_direct[at][k], equal_nan=True) for at, k in outputs)
    print(f"| direct, 2 processes | all columns wet | {direct.report['run']} | {direct.report['run']} | "
          f"{t_pool:.2f} |")
    rows.append({"case": "direct, 2 processes", "nodes": direct.report["run"], "wall_s": t_pool})
    print()
    print(f"direct: wall time grows as nodes^{exponent:.2f}; 2 processes / 1: {t_serial / t_pool:.2f}x faster, "
          f"fields identical: {same}")
    print(f"response-curve step after the curve is built: {t_curve:.3f} s "
          f"({t_serial / max(t_curve, 1e-9):.0f}x less than a direct step on {direct.report['run']} nodes)")

    core = grid_direct.core_nodes
    ts = grid_direct.at_node["bed_surface__shields_number"][core]
    qd = grid_direct.at_node["bedload_sediment__einstein_number"][core]
    qc = grid_c.at_node["bedload_sediment__einstein_number"][core]
    se_c = next(iter(curve._curves.values())).evaluate(ts)["einstein_stderr"]
    print()
    print("| tau* bin | nodes | q* direct (mean +- s.e.) | q* response curve (mean +- s.e.) | "
          "curve - direct, in combined s.e. |")
    print("|---|---|---|---|---|")
    edges = np.quantile(ts, np.linspace(0, 1, 5))
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (ts >= lo) & (ts <= hi)
        se = qd[m].std(ddof=1) / np.sqrt(m.sum())
        sc = se_c[m].mean()                   # the bin's nodes share rungs: their errors are not independent
        print(f"| {lo:.3f}-{hi:.3f} | {m.sum()} | {qd[m].mean():.4f} +- {se:.4f} | {qc[m].mean():.4f} +- {sc:.4f} | "
              f"{(qc[m].mean() - qd[m].mean()) / np.hypot(se, sc):+.1f} |")
        rows.append({"case": f"q* bin {lo:.3f}-{hi:.3f}", "nodes": int(m.sum()), "q_direct": qd[m].mean(),
                     "q_direct_se": se, "q_curve": qc[m].mean(), "q_curve_se": sc})
    rel = np.abs(qc - qd).mean() / np.abs(qd).mean()
    print(f"\nmean |q*_curve - q*_direct| / mean q*_direct over nodes: {rel:.2f} (node-to-node scatter of "
          f"direct runs dominates it); curve's own largest relative s.e.: {curve.report['curve_rel_error']:.2f}")
    if not args.quick:
        write_rows("component", rows)


if __name__ == "__main__":
    main()
