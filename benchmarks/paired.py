"""Paired comparison of two sets of validation runs over the same beds (run time against error).

Chaotic realisations scatter q* far more than one run's batch-means standard error says (on the
reference bed at tau* = 0.1 single beds range over two decades).  A setting is therefore judged
against a reference setting run on the same beds (``--seed`` of ``benchmarks/validation.py``): per
tau*, the ratio of the mean q*, the mean of the per-bed differences in units of its standard error
(from the spread of the differences over the beds), the per-bed ratios, and the ratios of wall time
and of grain-sub-steps (reference over setting: > 1 means the setting is cheaper).

    python benchmarks/paired.py benchmarks/results/substep_fraction_c0.05.csv \\
        benchmarks/results/substep_fraction_c0.1.csv benchmarks/results/substep_fraction_c0.2.csv

Prints one Markdown table per compared file.  A run that compiled the kernels (the first of a
process) can be left out of the wall-time ratio with ``--skip-first``.
"""

import argparse
import csv
import math
import pathlib
from collections import defaultdict


def read_runs(path, skip_first=False):
    """``{tau*: {seed: row}}`` of a validation CSV (numbers as floats); with ``skip_first``, the
    first row's wall time is marked missing (NaN)."""
    runs = defaultdict(dict)
    with open(path, newline="") as fh:
        for k, row in enumerate(csv.DictReader(fh)):
            vals = {key: _number(v) for key, v in row.items()}
            if skip_first and k == 0:
                vals["wall_s"] = math.nan
            runs[vals["shields"]][int(vals["seed"])] = vals
    return runs


def _number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return text


def paired_difference(reference, other):
    """Mean of the per-bed differences ``other - reference`` and its standard error (from their spread; NaN for
    one bed).

    Examples
    --------
    >>> [round(x, 4) for x in paired_difference([1.0, 2.0, 3.0], [1.1, 2.3, 3.2])]
    [0.2, 0.0577]
    """
    d = [y - x for x, y in zip(reference, other)]
    n = len(d)
    mean_d = sum(d) / n
    return mean_d, math.sqrt(sum((x - mean_d) ** 2 for x in d) / (n - 1) / n) if n > 1 else math.nan


def paired_rows(reference, other):
    """One dict per tau* found in both: n beds, mean q* of each, ratio of means, paired difference
    over its standard error, per-bed ratios, wall and grain-sub-step ratios, pocket median shift.

    Examples
    --------
    >>> ref = {0.1: {1: dict(q_star=1.0, wall_s=2.0, grain_substeps=4, pocket_median_d50=40.0),
    ...              2: dict(q_star=2.0, wall_s=2.0, grain_substeps=4, pocket_median_d50=42.0)}}
    >>> new = {0.1: {1: dict(q_star=1.1, wall_s=1.0, grain_substeps=2, pocket_median_d50=40.0),
    ...              2: dict(q_star=2.3, wall_s=1.0, grain_substeps=2, pocket_median_d50=43.0)}}
    >>> row = paired_rows(ref, new)[0]
    >>> round(row["ratio_of_means"], 3), round(row["diff_over_se"], 2), row["wall_ratio"]
    (1.133, 2.0, 2.0)
    """
    rows = []
    for tau in sorted(set(reference) & set(other)):
        seeds = sorted(set(reference[tau]) & set(other[tau]))
        if not seeds:
            continue
        a = [reference[tau][s] for s in seeds]
        b = [other[tau][s] for s in seeds]
        qa = [r["q_star"] for r in a]
        qb = [r["q_star"] for r in b]
        n = len(seeds)
        mean_d, se = paired_difference(qa, qb)
        timed = [(x["wall_s"], y["wall_s"]) for x, y in zip(a, b)
                 if math.isfinite(x["wall_s"]) and math.isfinite(y["wall_s"])]
        shift = [y["pocket_median_d50"] - x["pocket_median_d50"] for x, y in zip(a, b)]
        rows.append({
            "shields": tau, "beds": n, "q_reference": sum(qa) / n, "q_setting": sum(qb) / n,
            "ratio_of_means": sum(qb) / sum(qa), "diff_over_se": mean_d / se if se > 0 else math.nan,
            "per_bed": [y / x if x > 0 else math.nan for x, y in zip(qa, qb)],
            "wall_ratio": (sum(x for x, _ in timed) / sum(y for _, y in timed)) if timed else math.nan,
            "substep_ratio": sum(x["grain_substeps"] for x in a) / sum(y["grain_substeps"] for y in b),
            "pocket_shift": sum(shift) / n,
        })
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("reference", type=pathlib.Path)
    p.add_argument("other", type=pathlib.Path, nargs="+")
    p.add_argument("--skip-first", action="store_true", help="leave each file's first run out of the wall ratio")
    args = p.parse_args(argv)
    ref = read_runs(args.reference, args.skip_first)
    for path in args.other:
        print(f"\n{path.name} against {args.reference.name}\n")
        print("| tau* | beds | q* reference | q* setting | ratio of means | paired difference / s.e. | per bed | "
              "wall-time ratio | grain-sub-step ratio | pocket median shift (deg) |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in paired_rows(ref, read_runs(path, args.skip_first)):
            print(f"| {r['shields']:g} | {r['beds']} | {r['q_reference']:.3g} | {r['q_setting']:.3g} | "
                  f"{r['ratio_of_means']:.3f} | {r['diff_over_se']:+.2f} | "
                  f"{' '.join(f'{x:.2f}' for x in r['per_bed'])} | {r['wall_ratio']:.2f} | "
                  f"{r['substep_ratio']:.2f} | {r['pocket_shift']:+.1f} |")


if __name__ == "__main__":
    main()
