"""How long the reference bed takes to reach steady transport: q* in blocks of time from the deposited bed.

Run: ``python benchmarks/spinup.py --shields 0.1 --seed 1 2 3 --duration 3 [--no-fluid-feedback --no-track-spin
--ks 2] [--out results/spinup.csv]`` (without those flags: the package's defaults).

Each bed (the reference bed, synthetic turbulence at ``--amplitude``, its own record) runs ``--duration`` seconds
from the deposited bed with no spin-up; the flux is averaged in blocks of ``--block`` seconds.  Next to
each block's q* the record's gust factor, the block mean of ``(1 + A f)**2``, tells a gust from a
trend: over several beds the gusts average out and what is left is the bed's own spin-up.  One CSV
row per bed and block; the printed table gives the mean over beds by block.
"""

import argparse
import csv
import pathlib

import numpy as np

from landlab_bedload_dns.options import PhysicsOptions
from _results import refuse_other_columns  # (benchmarks/ is on the path)
from _scene import reference_patch

FIELDS = ["shields", "amplitude", "seed", "block_start", "block_end", "q_star", "gust_factor", "fluid_feedback",
          "track_spin", "ks_over_d50"]


def blocks(patch, duration, block):
    """q* and the gust factor of each ``block`` s of a run of ``duration`` s from the patch's present state."""
    res = patch.run(duration=duration)
    q = res.flux_series / np.sqrt((patch.options.rho_s / patch.options.rho - 1.0) * patch.options.g
                                  * patch.bed.d50**3)
    n = int(round(block / patch.dt))
    k = q.size // n
    q_b = q[:k * n].reshape(k, n).mean(axis=1)
    f = res.fluctuation if res.fluctuation is not None else np.zeros(q.size)
    g_b = ((1.0 + patch.amplitude * f[:k * n]) ** 2).reshape(k, n).mean(axis=1)
    return q_b, g_b


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shields", type=float, default=0.1)
    p.add_argument("--seed", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--duration", type=float, default=3.0)
    p.add_argument("--block", type=float, default=0.25)
    p.add_argument("--amplitude", type=float, default=1.0, help="A (0: steady flow)")
    p.add_argument("--fluid-feedback", action=argparse.BooleanOptionalAction, default=PhysicsOptions.fluid_feedback)
    p.add_argument("--track-spin", action=argparse.BooleanOptionalAction, default=None,
                   help="neither flag: where it applies (the default)")
    p.add_argument("--ks", type=float, default=PhysicsOptions.ks_over_d50, help="ks / D50")
    p.add_argument("--out", type=pathlib.Path, default=None, help="CSV to append the blocks to")
    args = p.parse_args(argv)
    rows = []
    if args.out is not None:
        refuse_other_columns(args.out, FIELDS)
    for seed in args.seed:
        patch = reference_patch(seed, args.shields, args.amplitude, fluid_feedback=args.fluid_feedback,
                                track_spin=args.track_spin, ks_over_d50=args.ks)
        q_b, g_b = blocks(patch, args.duration, args.block)
        for b, (q, g) in enumerate(zip(q_b, g_b)):
            rows.append({"shields": args.shields, "amplitude": args.amplitude, "seed": seed,
                         "block_start": b * args.block, "block_end": (b + 1) * args.block, "q_star": q,
                         "gust_factor": g, "fluid_feedback": args.fluid_feedback,
                         "track_spin": patch.options.track_spin,
                         "ks_over_d50": args.ks})
    if args.out is not None:
        new = not args.out.exists()
        with args.out.open("a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=FIELDS)
            if new:
                w.writeheader()
            w.writerows(rows)
    n_blocks = len(rows) // len(args.seed)
    print(f"tau* = {args.shields}, A = {args.amplitude}, beds {args.seed}: mean over beds by block\n")
    print("| block (s) | q* | gust factor |")
    print("|---|---|---|")
    for b in range(n_blocks):
        sel = rows[b::n_blocks]
        print(f"| {sel[0]['block_start']:g}–{sel[0]['block_end']:g} | {np.mean([r['q_star'] for r in sel]):.4g} | "
              f"{np.mean([r['gust_factor'] for r in sel]):.2f} |")


if __name__ == "__main__":
    main()
