"""Skip savings (issue 6): each work-saving rule switched off and on, same scene, wall time and result.

Run: ``python benchmarks/skips.py [--quick]``.  Prints Markdown tables and writes
``benchmarks/results/skips.csv``.

Patch level, on the reference bed (40 x 20 D50, 4 layers, sigma_phi = 0.5, D50 = 5 mm, seed 1) at a
low stage (tau* = 0.05), steady and with the synthetic record (A = 1), 0.3 s after a 0.3 s spin-up (as
in the validation runs; in the first 0.3 s the bed settles under the flow, the datum moves at most
refreshes and every resting grain is then re-tested):

- buried grains get no forcing (``Patch.set_skips(buried=False)``: every stationary grain forced);
- resting grains are re-tested only when their forcing or supports change
  (``unchanged_resting=False``: every resting grain re-tested every step).

Two rules are exact to the last bit and pay where grains move, so they run at tau* = 0.1 and 0.2 or
0.3 (A = 1, 0.2 s after a 0.1 s spin-up, each case twice, the faster kept):

- the moving grains' neighbour lists, made once a step (``Patch.set_skips(neighbour_lists=False)``:
  every neighbour query of a sub-step is a cell query);
- a free grain that nothing can meet within the step takes its sub-steps at once, without event
  search (``isolated_free=False``: it goes through each sub-step with the others).  It pays most in
  a dilute cloud (``kernel.py``); in a patch it is a check per free grain and step.

The first two are exact too: since 2026-12-18 every REST test of a step sees the bed as the step
found it, so re-testing every resting grain, in another order, gives the same run to the last bit
(before, a grain's start could change its neighbours' supports within the step, and the results
differed by more than round-off).  The share of the run spent
on the resting and buried bed is estimated from the cost of one REST test (from the every-step
re-test run) times the re-tests done, plus the measured time of the flow refreshes.

Component level, on a 12 x 12 grid of small patches (12 x 8 D50, 2 layers): the below-threshold
skip (``skip_below="auto"`` against 0, on a riffle-pool channel whose pool is far below threshold)
and the steady-flow reuse (``reuse_steady``, steady flow at low stage over two steps).
"""

import argparse
import copy
import time
import warnings

import numpy as np
from landlab import RasterModelGrid

from landlab_bedload_dns import BedloadDNS, GrainBed, Patch
from _results import write_rows



def patch_rows(quick):
    size, layers, spin, window = ((16, 8), 2, 0.02, 0.05) if quick else ((40, 20), 4, 0.3, 0.3)
    bed = GrainBed.deposit(length=size[0] * 0.005, width=size[1] * 0.005, d50=0.005, sigma_phi=0.5,
                           layers=layers, seed=1)
    Patch(bed, shields=0.05, turbulence="synthetic").run(duration=0.003)        # compile outside timings
    rows = []
    for turbulence in (None, "synthetic"):
        spun = Patch(bed, shields=0.05, turbulence=turbulence, seed=1)
        spun.run(duration=spin)
        runs = {}
        for buried, resting in ((True, True), (False, True), (True, False)):
            p = copy.deepcopy(spun)
            p.set_skips(buried=buried, unchanged_resting=resting)
            t0 = time.perf_counter()
            res = p.run(duration=window)
            runs[(buried, resting)] = (time.perf_counter() - t0, res, p)
        wall0, res0, p0 = runs[(True, True)]
        flow = "steady" if turbulence is None else "A = 1 synthetic"
        for (buried, resting), (wall, res, p) in runs.items():
            same = np.array_equal(p.bed.positions, p0.bed.positions)
            dq = (res.einstein_number - res0.einstein_number) / max(res0.einstein_stderr, 1e-300)
            name = ("all skips on" if buried and resting else
                    "buried grains forced" if not buried else "every resting grain re-tested every step")
            rows.append({"level": "patch", "flow": flow, "case": name, "wall_s": wall, "ratio": wall / wall0,
                         "retests": res.diagnostics["rest_retests"], "q_star": res.einstein_number,
                         "q_star_se": res.einstein_stderr, "identical": same, "dq_in_se": dq})
        # share of the run spent on the resting and buried bed (all skips on)
        wall_all, res_all, _ = runs[(True, False)]
        extra = res_all.diagnostics["rest_retests"] - res0.diagnostics["rest_retests"]
        t_test = max(wall_all - wall0, 0.0) / max(extra, 1)
        q = copy.deepcopy(spun)
        n_refresh = int(round(window / q.dt)) // q.flow_update_steps
        t0 = time.perf_counter()
        for _ in range(n_refresh):
            q._update_flow()
        t_flow = time.perf_counter() - t0
        share = (res0.diagnostics["rest_retests"] * t_test + t_flow) / wall0
        rows.append({"level": "patch", "flow": flow, "case": "resting + buried bed share of the run", "wall_s": wall0,
                     "ratio": share, "retests": res0.diagnostics["rest_retests"], "q_star": res0.einstein_number,
                     "q_star_se": res0.einstein_stderr, "identical": True, "dq_in_se": 0.0,
                     "t_test_ns": 1e9 * t_test, "t_flow_s": t_flow})
    return rows


# the exact skips, by their set_skips keyword: what a row says with the skip on and off, and the stages run
EXACT_SKIPS = {
    "neighbour_lists": ("neighbour lists on", "neighbour lists off (cell queries)", (0.1, 0.2)),
    "isolated_free": ("isolated free grains at once", "isolated free grains through each sub-step", (0.1, 0.3)),
}


def exact_rows(quick, skip):
    """Wall time and results with the exact skip ``skip`` on and off, each twice from one spun-up patch."""
    name_on, name_off, stages = EXACT_SKIPS[skip]
    size, layers, spin, window = ((16, 8), 2, 0.02, 0.03) if quick else ((40, 20), 4, 0.1, 0.2)
    bed = GrainBed.deposit(length=size[0] * 0.005, width=size[1] * 0.005, d50=0.005, sigma_phi=0.5,
                           layers=layers, seed=1)
    rows = []
    for shields in stages:
        spun = Patch(bed, shields=shields, turbulence="synthetic", seed=1)
        spun.run(duration=spin)
        runs = {}
        for on in (True, False, True, False):
            p = copy.deepcopy(spun)
            p.set_skips(**{skip: on})
            t0 = time.perf_counter()
            res = p.run(duration=window)
            wall = time.perf_counter() - t0
            if on not in runs or wall < runs[on][0]:
                runs[on] = (wall, res, p)
        wall1, res1, p1 = runs[True]
        for on, (wall, res, p) in runs.items():
            same = np.array_equal(p.bed.positions, p1.bed.positions) and np.array_equal(res.flux_series,
                                                                                      res1.flux_series)
            d = res.diagnostics
            rows.append({"level": "patch", "flow": f"tau* = {shields}, A = 1 synthetic",
                         "case": name_on if on else name_off,
                         "wall_s": wall, "ratio": wall / wall1, "retests": d["rest_retests"],
                         "q_star": res.einstein_number, "q_star_se": res.einstein_stderr, "identical": same,
                         "dq_in_se": (res.einstein_number - res1.einstein_number) / max(res1.einstein_stderr, 1e-300),
                         "listed_queries": d["neighbour_queries_listed"], "cell_queries": d["neighbour_queries_cells"],
                         "isolated_share": d["isolated_grain_substeps"] / max(d["grain_substeps"], 1)})
    return rows


def channel(shape, depth_low, depth_high, slope=0.0165 / 2, pool_slope=None):
    """A channel; with ``pool_slope`` the downstream half is that flat (a pool below threshold)."""
    grid = RasterModelGrid(shape, xy_spacing=5.0)
    x = grid.x_of_node
    half = 0.5 * x.max()
    drop = slope * x if pool_slope is None else np.where(x < half, slope * x, slope * half + pool_slope * (x - half))
    grid.add_field("topographic__elevation", drop.max() - drop, at="node")
    y = grid.y_of_node / grid.y_of_node.max()
    grid.add_field("surface_water__depth", depth_low + (depth_high - depth_low) * y, at="node")
    grid.set_closed_boundaries_at_grid_edges(False, True, True, True)
    return grid


def component_rows(quick):
    shape = (5, 5) if quick else (12, 12)
    small = {"patch_length": 12, "patch_width": 8, "layers": 2, "sample_duration": 0.1, "spinup": 0.05, "seed": 1}
    rows = []
    BedloadDNS(channel((3, 4), 0.05, 0.1), **small).run_one_step(60.0)       # compile outside the timings
    # below threshold: depth 0.05-0.1 m; riffle tau* = 0.05-0.1, pool (downstream half) tau* = 0.0015-0.003
    out = {}
    for skip in ("auto", 0.0):
        grid = channel(shape, 0.05, 0.1, pool_slope=0.00025)
        comp = BedloadDNS(grid, skip_below=skip, **small)
        t0 = time.perf_counter()
        comp.run_one_step(60.0)
        out[skip] = (time.perf_counter() - t0, comp.report, grid.at_node["bedload_sediment__einstein_number"].copy(),
                     grid)
    (w_on, rep_on, q_on, grid), (w_off, rep_off, q_off, _) = out["auto"], out[0.0]
    skipped = np.zeros(grid.number_of_nodes, dtype=bool)
    ts = grid.at_node["bed_surface__shields_number"]
    skipped[grid.core_nodes] = ts[grid.core_nodes] < rep_on["skip_below"][next(iter(rep_on["skip_below"]))]
    rows.append({"level": "component", "flow": "A = 1 synthetic", "case": "below-threshold skip off (skip_below=0)",
                 "wall_s": w_off, "ratio": w_off / w_on, "nodes_skipped": int(skipped.sum()),
                 "q_star": float(q_off[skipped].mean()) if skipped.any() else 0.0,
                 "q_star_se": float(q_off[skipped].std(ddof=1) / np.sqrt(skipped.sum())) if skipped.sum() > 1 else 0.0})
    rows.append({"level": "component", "flow": "A = 1 synthetic", "case": "below-threshold skip on",
                 "wall_s": w_on, "ratio": 1.0, "nodes_skipped": rep_on["below_threshold"], "q_star": 0.0})
    # steady flow, low stage: after the first step nothing moves on most nodes
    for reuse in (True, False):
        grid = channel(shape, 0.01, 0.03)
        comp = BedloadDNS(grid, turbulence=None, skip_below=0.0, reuse_steady=reuse, **{**small, "spinup": 0.2})
        comp.run_one_step(60.0)
        t0 = time.perf_counter()
        comp.run_one_step(60.0)
        wall = time.perf_counter() - t0
        rows.append({"level": "component", "flow": "steady", "case": f"steady reuse {'on' if reuse else 'off'}",
                     "wall_s": wall, "ratio": np.nan, "nodes_skipped": comp.report["steady"],
                     "q_star": float(grid.at_node["bedload_sediment__einstein_number"][grid.core_nodes].mean())})
    rows[-1]["ratio"] = rows[-1]["wall_s"] / max(rows[-2]["wall_s"], 1e-9)
    rows[-2]["ratio"] = 1.0
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small scenes, for the test that keeps this alive")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")          # small patches warn; the tables say what they are
    rows = patch_rows(args.quick) + exact_rows(args.quick, "neighbour_lists") + exact_rows(args.quick, "isolated_free")
    print("| flow | case | wall (s) | wall / all skips on | REST re-tests | q* (+- s.e.) | identical bed | "
          "q* change in s.e. |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["case"].startswith("resting + buried"):
            continue
        print(f"| {r['flow']} | {r['case']} | {r['wall_s']:.2f} | {r['ratio']:.2f} | {r['retests']} | "
              f"{r['q_star']:.4g} +- {r['q_star_se']:.2g} | {r['identical']} | {r['dq_in_se']:+.1f} |")
    print()
    for r in rows:
        if "listed_queries" in r:
            print(f"{r['flow']}, {r['case']}: {r['listed_queries']} neighbour queries from the lists, "
                  f"{r['cell_queries']} by cells; {100 * r['isolated_share']:.1f} % of the grain-sub-steps "
                  "taken by isolated grains at once")
    print()
    for r in rows:
        if r["case"].startswith("resting + buried"):
            print(f"{r['flow']}: resting and buried bed cost about {100 * r['ratio']:.1f} % of the run "
                  f"({r['retests']} REST tests at {r['t_test_ns']:.0f} ns, flow refreshes {r['t_flow_s']:.3f} s "
                  f"of {r['wall_s']:.2f} s)")
    crows = component_rows(args.quick)
    print()
    print("| component | case | wall (s) | ratio to the skip on | nodes skipped | mean q* there |")
    print("|---|---|---|---|---|---|")
    for r in crows:
        print(f"| {r['flow']} | {r['case']} | {r['wall_s']:.3f} | {r['ratio']:.2f} | {r['nodes_skipped']} | "
              f"{r['q_star']:.3g}" + (f" +- {r['q_star_se']:.2g}" if r.get("q_star_se") else "") + " |")
    if not args.quick:
        write_rows("skips", rows + crows)


if __name__ == "__main__":
    main()
