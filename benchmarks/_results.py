"""Where the benchmarks write their tables (not a benchmark itself: ``bedload-dns bench`` skips ``_*.py``)."""

import csv
import pathlib

RESULTS = pathlib.Path(__file__).resolve().parent / "results"


def refuse_other_columns(path, fields):
    """Stop (``SystemExit``) if the CSV ``path`` exists with a header other than ``fields``: rows appended to it
    would land under the wrong columns (an older file of the script)."""
    if not path.exists():
        return
    with path.open(newline="") as fh:
        header = next(csv.reader(fh), [])
    if header != list(fields):
        raise SystemExit(f"--out {path}: its columns are not this script's (an older file?); "
                         "write the rows to a new file")


def write_rows(name, rows):
    """Write dict rows to ``benchmarks/results/<name>.csv`` (columns: every key seen, sorted)."""
    RESULTS.mkdir(exist_ok=True)
    keys = sorted({k for r in rows for k in r})
    with open(RESULTS / f"{name}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
