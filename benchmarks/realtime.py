"""Simulated seconds per wall second of the reference scene over many beds (issue 4's real-time target).

Run: ``python benchmarks/realtime.py [--quick] [--shields 0.1] [--amplitude 1] [--seed 1 ... 12]``.  One
core, the package's defaults, no profiling.  Each bed of the reference scene (40 x 20 D50, 4 layers,
sigma_phi = 0.5, D50 = 5 mm, the synthetic record scaled by A) spins up as in the validation (1.5 s)
and then runs a 1 s window; the table gives each window's wall time and q*, and the last line the
simulated time over the wall time of all the windows together (1 or more is faster than real time).
Single beds scatter 6x (some move ten times the grains of others), so the target is judged on the sum.
Writes ``benchmarks/results/realtime.csv`` (not with ``--quick``).
"""

import argparse
import time

from _results import write_rows
from _scene import reference_patch  # (benchmarks/ is on the path)


def window_speed(seed, shields, amplitude, spinup, window, size=(40, 20)):
    """Wall time of a ``window`` after ``spinup`` on bed ``seed``, and the window's q*."""
    patch = reference_patch(seed, shields, amplitude=amplitude, size=size)
    patch.run(duration=spinup)
    t0 = time.perf_counter()
    res = patch.run(duration=window)
    return time.perf_counter() - t0, res.einstein_number


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two small beds, short windows")
    parser.add_argument("--shields", type=float, default=0.1)
    parser.add_argument("--amplitude", type=float, default=1.0)
    parser.add_argument("--seed", type=int, nargs="+", default=list(range(1, 13)))
    args = parser.parse_args(argv)
    seeds, spinup, window, size = ([1, 2], 0.02, 0.02, (16, 8)) if args.quick else (args.seed, 1.5, 1.0, (40, 20))
    window_speed(seeds[0], args.shields, args.amplitude, 0.002, 0.002, (16, 8))     # compile outside the timings
    print(f"tau* = {args.shields}, A = {args.amplitude}, {spinup} s spin-up, {window} s window, patch "
          f"{size[0]} x {size[1]} D50\n")
    print("| bed | window wall time (s) | simulated s / wall s | q* of the window |")
    print("|---|---|---|---|")
    rows = []
    for seed in seeds:
        wall, q = window_speed(seed, args.shields, args.amplitude, spinup, window, size)
        rows.append({"seed": seed, "shields": args.shields, "amplitude": args.amplitude, "spinup_s": spinup,
                     "window_s": window, "wall_s": wall, "q_star": q})
        print(f"| {seed} | {wall:.3g} | {window / wall:.3g} | {q:.3g} |", flush=True)
    total = sum(r["wall_s"] for r in rows)
    print(f"\nall {len(rows)} windows: {window * len(rows) / total:.3g} simulated s per wall s")
    if not args.quick:
        write_rows("realtime", rows)


if __name__ == "__main__":
    main()
