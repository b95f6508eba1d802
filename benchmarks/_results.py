"""Where the benchmarks write their tables (not a benchmark itself: ``bedload-dns bench`` skips ``_*.py``)."""

import csv
import pathlib

RESULTS = pathlib.Path(__file__).resolve().parent / "results"


def write_rows(name, rows):
    """Write dict rows to ``benchmarks/results/<name>.csv`` (columns: every key seen, sorted)."""
    RESULTS.mkdir(exist_ok=True)
    keys = sorted({k for r in rows for k in r})
    with open(RESULTS / f"{name}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
