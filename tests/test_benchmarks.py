"""``bedload-dns bench --quick`` runs the benchmark scripts' quick presets, so that they cannot rot."""

import numpy as np
import pytest

from landlab_bedload_dns.cli import benchmark_dir, main


def _script(name):
    """Module ``benchmarks/<name>.py``, loaded with ``benchmarks/`` on the path as ``bedload-dns bench`` has it
    (the scripts share ``_results.py``)."""
    import importlib.util
    import sys

    folder = str(benchmark_dir())
    if folder not in sys.path:
        sys.path.insert(0, folder)
    spec = importlib.util.spec_from_file_location(name, benchmark_dir() / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["component", "deposit", "realtime", "scaling", "skips", "time_vs_error"])
def test_quick_preset_runs(name, capsys):
    assert main(["bench", "--quick", name]) == 0
    out = capsys.readouterr().out
    assert f"## {name} (quick)" in out and "|---|" in out


def test_bench_names_the_available_benchmarks(capsys):
    assert main(["bench", "--quick", "no_such_benchmark"]) == 2
    err = capsys.readouterr().err
    assert "no_such_benchmark" in err and "component" in err
    assert (benchmark_dir() / "component.py").is_file()


def test_paired_comparison_of_validation_runs(tmp_path, capsys):
    """benchmarks/paired.py: ratio of means and the paired difference over its standard error."""
    import csv
    import math

    paired = _script("paired")
    fields = ["shields", "seed", "q_star", "wall_s", "grain_substeps", "pocket_median_d50"]
    # per-bed differences 0.1, 0.3, 0.2: mean 0.2, sd 0.1, s.e. 0.1 / sqrt(3)
    runs = {"ref.csv": [(0.1, 1, 1.0, 9.0, 40, 40.0), (0.1, 2, 2.0, 3.0, 40, 41.0), (0.1, 3, 3.0, 3.0, 40, 42.0)],
            "new.csv": [(0.1, 1, 1.1, 9.0, 10, 41.0), (0.1, 2, 2.3, 1.0, 10, 41.0), (0.1, 3, 3.2, 1.0, 10, 42.0)]}
    for name, rows in runs.items():
        with open(tmp_path / name, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(fields)
            w.writerows(rows)
    row, = paired.paired_rows(paired.read_runs(tmp_path / "ref.csv", skip_first=True),
                              paired.read_runs(tmp_path / "new.csv", skip_first=True))
    assert math.isclose(row["ratio_of_means"], 6.6 / 6.0)
    assert math.isclose(row["diff_over_se"], 0.2 / (0.1 / math.sqrt(3.0)))
    assert row["wall_ratio"] == 3.0                 # the first (compiling) run left out
    assert row["substep_ratio"] == 4.0
    assert math.isclose(row["pocket_shift"], 1.0 / 3.0)
    paired.main([str(tmp_path / "ref.csv"), str(tmp_path / "new.csv")])
    assert "| 0.1 | 3 |" in capsys.readouterr().out


def test_validation_runs_refuse_a_file_of_other_columns(tmp_path):
    """benchmarks/validation.py appends rows only to a CSV with its own columns, and says so before any run."""
    validation = _script("validation")
    old = tmp_path / "old.csv"
    old.write_text(",".join(validation.FIELDS[:-1]) + "\n")
    with pytest.raises(SystemExit, match="old.csv"):
        validation.main(["shields", "--values", "0.1", "--out", str(old)])
    assert old.read_text().count("\n") == 1         # nothing appended


def test_spinup_blocks_average_to_the_runs_q_star(tmp_path):
    """benchmarks/spinup.py: the blocks of a run average to its window-mean q*, and the gust factor of steady
    flow is 1."""
    import csv

    from landlab_bedload_dns import GrainBed, Patch

    spinup = _script("spinup")
    out = tmp_path / "blocks.csv"
    spinup.main(["--shields", "0.2", "--seed", "2", "--duration", "0.02", "--block", "0.01", "--out", str(out)])
    rows = list(csv.DictReader(out.open()))
    assert [float(r["block_start"]) for r in rows] == [0.0, 0.01]
    bed = GrainBed.deposit(length=0.2, width=0.1, d50=0.005, sigma_phi=0.5, layers=4, seed=2)
    res = Patch(bed, shields=0.2, turbulence="synthetic", amplitude=1.0, seed=2).run(duration=0.02)
    assert sum(float(r["q_star"]) for r in rows) / 2 == pytest.approx(res.einstein_number, rel=1e-12)
    steady = Patch(bed, shields=0.2, turbulence="synthetic", amplitude=0.0, seed=2)
    _, gust = spinup.blocks(steady, 0.01, 0.005)
    assert np.all(gust == 1.0)


def test_drag_by_speed_counts_the_drag_the_kernel_reports():
    """benchmarks/drag_by_speed.py recomputes, in Python, the drag of the moving grains the loss counts: for one
    free grain high above a fixed layer it is the kernel's moving-drag series of the step (per bed area)."""
    from landlab_bedload_dns import GrainBed, Patch

    drag_by_speed = _script("drag_by_speed")
    d, n = 0.005, 8
    xy = (np.arange(n) + 0.5) * d
    x, y = np.meshgrid(xy, xy)
    pos = np.vstack([np.c_[x.ravel(), y.ravel(), np.full(n * n, 0.5 * d)], [0.02, 0.02, 0.03]])
    bed = GrainBed.from_arrays(pos, np.full(n * n + 1, d), np.r_[np.ones(n * n, bool), False], n * d, n * d)
    patch = Patch(bed, shields=0.1, dt=1e-4)
    res = patch.run(duration=2e-3)
    drag, flux, speed = drag_by_speed.counted_drag(patch, 0.0)
    assert drag.size == 1 and speed[0] > 0.1                     # the free grain, already faster than 0.1 u*
    assert drag[0] / (bed.length * bed.width) == pytest.approx(res.moving_drag_series[-1], rel=1e-12)
    assert flux[0] == pytest.approx(np.pi / 6 * d**3 * patch.bed.velocities[-1, 0], rel=1e-12)
    assert drag_by_speed.counted_drag(patch, 10.0 * speed[0])[0].size == 0    # slower than the least speed


def test_pocket_classes_statistics_of_a_constructed_bed():
    """benchmarks/pocket_classes.py on angles built so that each class median is 40 - 10 ln(centre): the
    fitted slope is -10 deg per e-fold, and 11 angles spaced 1 deg apart have the 16-84 % spread 6.8 deg
    (numpy's linear percentiles: positions 1.6 and 8.4 of 0-10)."""
    pockets = _script("pocket_classes")
    edges = 2.0 ** np.arange(-2.0, 2.01, 0.25)
    centres = np.sqrt(edges[:-1] * edges[1:])
    rel = np.repeat(centres, 11)
    angle = np.concatenate([40.0 - 10.0 * np.log(c) + np.linspace(-5.0, 5.0, 11) for c in centres])
    expo = np.repeat(centres**2, 3)
    stats = pockets.class_stats(angle, rel, expo, np.repeat(centres, 3), edges)
    assert len(stats) == centres.size and all(n == 11 for _, _, n, *_ in stats)
    np.testing.assert_allclose([r[4] for r in stats], 40.0 - 10.0 * np.log(centres), rtol=1e-12)
    np.testing.assert_allclose([r[6] for r in stats], centres**2, rtol=1e-12)
    assert pockets.median_slope(angle, rel, edges) == pytest.approx(-10.0, rel=1e-9)
    assert pockets.spread(angle, rel, lo=edges[7], hi=edges[8]) == pytest.approx(6.8, rel=1e-12)
    # a class of nine grains is left out, one of ten is kept
    assert len(pockets.class_stats(angle[2:], rel[2:], expo, np.repeat(centres, 3), edges)) == centres.size - 1
    assert len(pockets.class_stats(angle[1:], rel[1:], expo, np.repeat(centres, 3), edges)) == centres.size


def test_speed_by_state_sums_the_visible_grains_of_each_state():
    """benchmarks/speed_by_state.py: only grains faster than 0.1 u* count, each under its own state; FLvB's
    11.5 (u* - 0.7 u*c) at tau* = 0.1 with tau*c = 0.047 is 11.5 (1 - 0.7 sqrt(0.47)) = 5.9812 u*."""
    from landlab_bedload_dns.states import FREE, REST, ROLL1, ROLL2

    by_state = _script("speed_by_state")
    u_star = 0.05
    u = np.array([[0.2, 0.004, 0.05, 0.3], [0.1, 0.02, 0.5, 0.0]])
    state = np.array([[FREE, FREE, ROLL1, REST], [FREE, ROLL2, ROLL2, ROLL1]])
    out = by_state.speeds_by_state(u, state, u_star)
    assert out["FREE"] == (pytest.approx(6.0), 2)          # (0.2 + 0.1) / 0.05; 0.004 is below 0.005
    assert out["ROLL1"] == (pytest.approx(1.0), 1)
    assert out["ROLL2"] == (pytest.approx(10.4), 2)        # (0.02 + 0.5) / 0.05
    assert by_state.flvb(0.1) == pytest.approx(5.9812, abs=1e-4)


def test_standing_share_counts_moving_states_that_stood_still_between_records():
    """benchmarks/speed_by_state.py: a grain stands still when it travels less than 1e-3 sqrt(g D) per unit
    time between two records (sqrt(9.81 * 0.005) = 0.2215 m/s: 2.215e-6 m in 10 ms), across the periodic
    edge too; a grain that is resting at either record is not counted."""
    from landlab_bedload_dns.states import FREE, REST, ROLL1, ROLL2

    by_state = _script("speed_by_state")
    x = np.zeros((2, 4, 3))
    x[0, :, 0] = [0.1, 0.2, 0.0999999, 0.3]
    x[1, :, 0] = [0.1 + 2.0e-6, 0.2 + 2.5e-6, 0.0 + 1.0e-7, 0.4]    # grain 2 wraps at x = 0.1: travels 2e-7
    state = np.array([[FREE, ROLL1, ROLL2, REST], [FREE, ROLL1, ROLL2, ROLL2]])
    share, by = by_state.standing_share(x, state, np.full(4, 0.005), 0.01, 0.1, 0.1)
    assert share == pytest.approx(2.0 / 3.0)
    assert by == {"FREE": 1.0, "ROLL1": 0.0, "ROLL2": 1.0}
