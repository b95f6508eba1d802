"""Deposition speed: grains per second, the reference bed, and scaling with grain count.

Run: ``python benchmarks/deposit.py`` (add ``--quick`` for a short run).  Prints a
Markdown table; ``benchmarks/README.md`` holds the last committed one.  Grain
count grows with the patch area at fixed depth (4 layers), as patches do.
It also counts the candidates a neighbour query returns with the hierarchical
cell list against a single grid sized for the largest grain, on a bed with
D/D50 from 0.25 to 4.
"""

import argparse
import time

import numpy as np

from landlab_bedload_dns import GrainBed
from landlab_bedload_dns.cells import CellList, cell_query

D50 = 0.005


def timed_deposit(length_d50, width_d50, sigma_phi=0.5, seed=1, repeats=1):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        bed = GrainBed.deposit(length=length_d50 * D50, width=width_d50 * D50, d50=D50,
                               sigma_phi=sigma_phi, layers=4, seed=seed)
        best = min(best, time.perf_counter() - t0)
    return bed, best


def candidates_per_query(bed, single_grid):
    cl = CellList(bed.diameters, bed.length, bed.width, z_top=bed.positions[:, 2].max() + 1e-9,
                  max_levels=1 if single_grid else None)
    for i in range(bed.n_grains):
        cl.insert(bed.positions, i)
    out = np.empty(bed.n_grains, dtype=np.int64)
    total = 0
    small = np.nonzero(bed.diameters < np.median(bed.diameters))[0]
    for i in small:
        p = bed.positions[i]
        r = bed.radii[i]
        total += cell_query(cl.levels, cl.z0, cl.head, cl.next, p[0], p[1], r, p[2] - r, p[2] + r, out)
    return total / small.size


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes only")
    args = parser.parse_args(argv)
    timed_deposit(10, 10)                                   # compile (numba cache) outside timing
    sizes = [(16, 8), (40, 20)] if args.quick else [(16, 8), (40, 20), (50, 25), (113, 56), (200, 100)]
    print("| patch (D50) | grains | wall time (s) | grains/s | s per grain x 1e6 |")
    print("|---|---|---|---|---|")
    rows = []
    for lx, ly in sizes:
        bed, t = timed_deposit(lx, ly, repeats=1 if lx > 100 else 3)
        rows.append((bed.n_grains, t))
        print(f"| {lx} x {ly} | {bed.n_grains} | {t:.3f} | {bed.n_grains / t:.3g} | {1e6 * t / bed.n_grains:.2f} |")
    n = np.array([r[0] for r in rows], dtype=float)
    t = np.array([r[1] for r in rows])
    slope = np.polyfit(np.log(n[n > 2000]), np.log(t[n > 2000]), 1)[0] if (n > 2000).sum() >= 2 else np.nan
    print(f"\nfitted exponent of wall time against grain count (N > 2000): {slope:.3f}")
    wide, _ = timed_deposit(40, 20, sigma_phi=1.0)
    h = candidates_per_query(wide, single_grid=False)
    s = candidates_per_query(wide, single_grid=True)
    print(f"\nsigma_phi = 1.0 bed (D/D50 0.25-4, {wide.n_grains} grains): candidates per query of a "
          f"small grain: hierarchical {h:.1f}, single grid {s:.1f} (ratio {s / h:.1f})")


if __name__ == "__main__":
    main()
