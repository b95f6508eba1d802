"""Cost scaling (issue 6): wall time per simulated second against grain count and transport stage.

Run: ``python benchmarks/scaling.py [--quick]``.  One core.  Prints two Markdown tables and the
fitted exponents, and writes ``benchmarks/results/scaling.csv``.

1. Grain count: beds of 16 x 8 to 160 x 80 D50 (4 layers, sigma_phi = 0.5, D50 = 5 mm, about 1e3
   to 1e5 grains) at tau* = 0.1 with the synthetic record (A = 1); wall time per simulated second
   of a window after a spin-up, and the exponent of a power-law fit against the grain count.  The
   spin-up (0.3 s, as in the validation) lets the bed through the first flush of grains that the
   flow's onset moves; the cost per moving grain-sub-step separates the cost of the kernel from the
   share of grains that move, which varies from bed to bed.
2. Stage: the reference bed (40 x 20 D50) at tau* = 0.03 to 0.4: wall time per simulated second
   against the share of grains moving, with a fit against the number of moving grains.
"""

import argparse
import time
import warnings

import numpy as np

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.options import SUBSTEP_RATES, PhysicsOptions
from _results import write_rows



def cost(bed, shields, spinup, window, substep_rates=PhysicsOptions.substep_rates):
    patch = Patch(bed, shields=shields, turbulence="synthetic", seed=1, substep_rates=substep_rates)
    patch.run(duration=spinup)
    t0 = time.perf_counter()
    res = patch.run(duration=window)
    wall = time.perf_counter() - t0
    return wall / window, float(res.moving_series.mean()), res.einstein_number, \
        1e6 * wall / max(res.diagnostics["grain_substeps"], 1)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two small beds, short windows")
    parser.add_argument("--substep-rates", default=PhysicsOptions.substep_rates, choices=sorted(SUBSTEP_RATES),
                        help="PhysicsOptions.substep_rates (another than the default writes scaling_<rates>.csv)")
    args = parser.parse_args(argv)
    rates = args.substep_rates
    warnings.simplefilter("ignore")
    sizes = [(16, 8), (24, 12)] if args.quick else [(16, 8), (40, 20), (80, 40), (160, 80)]
    spinup, window = (0.005, 0.005) if args.quick else (0.3, 0.1)
    stages = (0.05, 0.1) if args.quick else (0.03, 0.05, 0.1, 0.2, 0.4)
    rows = []
    cost(GrainBed.deposit(length=0.08, width=0.04, d50=0.005, sigma_phi=0.5, layers=2, seed=1), 0.1, 0.002, 0.002)
    print("| patch (D50) | grains | wall s per simulated s | mean moving | µs per moving grain-sub-step | q* |")
    print("|---|---|---|---|---|---|")
    for lx, ly in sizes:
        bed = GrainBed.deposit(length=lx * 0.005, width=ly * 0.005, d50=0.005, sigma_phi=0.5, layers=4, seed=1)
        c, moving, q, us = cost(bed, 0.1, spinup, window, rates)
        rows.append({"sweep": "grains", "patch": f"{lx}x{ly}", "grains": bed.n_grains, "shields": 0.1,
                     "wall_per_sim_s": c, "moving": moving, "q_star": q, "us_per_grain_substep": us})
        print(f"| {lx} x {ly} | {bed.n_grains} | {c:.3g} | {moving:.0f} | {us:.2f} | {q:.3g} |", flush=True)
    n = np.array([r["grains"] for r in rows], dtype=float)
    c = np.array([r["wall_per_sim_s"] for r in rows])
    m = np.array([r["moving"] for r in rows])
    us = np.array([r["us_per_grain_substep"] for r in rows])
    def exponent(x, y):
        return np.polyfit(np.log(x), np.log(y), 1)[0]

    # above the smallest bed too (it moves few grains per grain, and most of its cost is per step)
    above = f", N^{exponent(n[1:], c[1:]):.2f} from {int(n[1])}" if n.size > 2 else ""
    print(f"\nwall time per simulated second grows as N^{exponent(n, c):.2f} (N = {int(n.min())} to "
          f"{int(n.max())} grains){above}; the moving grains as N^{exponent(n, m):.2f}, the cost of a moving "
          f"grain-sub-step as N^{exponent(n, us):.2f}\n")
    ref = (24, 12) if args.quick else (40, 20)
    bed = GrainBed.deposit(length=ref[0] * 0.005, width=ref[1] * 0.005, d50=0.005, sigma_phi=0.5, layers=4, seed=1)
    print("| tau* | grains | mean moving | share moving | wall s per simulated s | q* |")
    print("|---|---|---|---|---|---|")
    stage_rows = []
    for ts in stages:
        cst, moving, q, us = cost(bed, ts, spinup, window, rates)
        stage_rows.append({"sweep": "stage", "patch": f"{ref[0]}x{ref[1]}", "grains": bed.n_grains, "shields": ts,
                           "wall_per_sim_s": cst, "moving": moving, "q_star": q, "us_per_grain_substep": us})
        print(f"| {ts} | {bed.n_grains} | {moving:.0f} | {moving / bed.n_grains:.3f} | {cst:.3g} | {q:.3g} |",
              flush=True)
    m = np.array([r["moving"] for r in stage_rows])
    cs = np.array([r["wall_per_sim_s"] for r in stage_rows])
    ok = m > 0
    if ok.sum() > 1:
        print(f"\nwall time per simulated second grows as (moving grains)^"
              f"{np.polyfit(np.log(m[ok]), np.log(cs[ok]), 1)[0]:.2f} over the stages")
    rows += stage_rows
    if not args.quick:
        write_rows("scaling" if rates == PhysicsOptions.substep_rates else f"scaling_{rates}", rows)


if __name__ == "__main__":
    main()
