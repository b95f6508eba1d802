"""Pocket friction angles and exposure factors by D/D50 class on the evolved reference beds (issue 4).

Run: ``python benchmarks/pocket_classes.py [--shields 0.1] [--seed 1 2 3 4 5 6] [--spinup 1.5] [--duration 1]
[--substep-rates two_rate]``.

Each bed (synthetic turbulence A = 1, the package's defaults) runs the validation protocol; the
exposed resting grains of the evolved beds are pooled by class (median and 16-84 % band of the pocket
angle, mean exposure factor), and each bed's class medians (classes of at least 10 grains) are fitted
on ln D/D50: the acceptance asks for a median that falls with D/D50 and a spread of at least 10° at
D/D50 of about 1.  Prints Markdown tables.
"""

import argparse

import numpy as np

from landlab_bedload_dns.options import SUBSTEP_RATES, PhysicsOptions
from _scene import reference_patch  # (benchmarks/ is on the path)



def class_stats(angle, rel, expo, rel_e, edges, min_grains=10):
    """Per D/D50 class of at least ``min_grains`` finite angles: ``(lo, hi, n, p16, p50, p84, mean exposure)``.

    ``angle`` (deg) of grains of relative size ``rel``; ``expo`` the exposure factors of grains of
    relative size ``rel_e`` (NaN when the class has none).
    """
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (rel >= lo) & (rel < hi) & np.isfinite(angle)
        if m.sum() < min_grains:
            continue
        p16, p50, p84 = np.percentile(angle[m], [16, 50, 84])
        e = expo[(rel_e >= lo) & (rel_e < hi)]
        rows.append((lo, hi, int(m.sum()), p16, p50, p84, e.mean() if e.size else np.nan))
    return rows


def median_slope(angle, rel, edges, min_grains=10):
    """Slope (deg per e-fold of D/D50) of the class medians fitted on the log of the classes' geometric centres."""
    stats = class_stats(angle, rel, np.empty(0), np.empty(0), edges, min_grains)
    x = [np.log(np.sqrt(lo * hi)) for lo, hi, *_ in stats]
    return float(np.polyfit(x, [r[4] for r in stats], 1)[0])


def spread(angle, rel, lo=0.841, hi=1.0):
    """The 16-84 % spread (deg) of the angles of grains with ``lo <= D/D50 < hi`` (the acceptance's D/D50 ~ 1)."""
    m = (rel >= lo) & (rel < hi) & np.isfinite(angle)
    p16, p84 = np.percentile(angle[m], [16, 84])
    return float(p84 - p16)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shields", type=float, default=0.1)
    p.add_argument("--seed", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    p.add_argument("--spinup", type=float, default=1.5)
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--substep-rates", default=PhysicsOptions.substep_rates, choices=sorted(SUBSTEP_RATES),
                   help="PhysicsOptions.substep_rates")
    args = p.parse_args(argv)
    beds = []
    for seed in args.seed:
        patch = reference_patch(seed, args.shields, substep_rates=args.substep_rates)
        res = patch.run(duration=args.duration, spinup=args.spinup)
        bed = patch.bed
        beds.append((res.pocket_angles, res.pocket_angle_diameters / bed.d50, res.exposure_factors,
                     res.exposure_diameters / bed.d50))
        edges = res.class_edges
    angle, rel, expo, rel_e = (np.concatenate([b[k] for b in beds]) for k in range(4))
    print(f"tau* = {args.shields}, beds {args.seed}, pooled\n")
    print("| D/D50 | grains | median (deg) | 16 % | 84 % | spread | exposure factor |")
    print("|---|---|---|---|---|---|---|")
    for lo, hi, n, p16, p50, p84, e in class_stats(angle, rel, expo, rel_e, edges):
        print(f"| {lo:.2f}–{hi:.2f} | {n} | {p50:.1f} | {p16:.1f} | {p84:.1f} | {p84 - p16:.1f} | {e:.3f} |")
    print("\n| bed | slope of the class median on ln D/D50 (deg) | spread at D/D50 0.84–1.0 (deg) |")
    print("|---|---|---|")
    for seed, (a, d, _, _) in zip(args.seed, beds):
        print(f"| {seed} | {median_slope(a, d, edges):.1f} | {spread(a, d):.1f} |")


if __name__ == "__main__":
    main()
