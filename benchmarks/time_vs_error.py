"""Run time against error (issue 6): step size, sub-step fraction, patch size and window length.

Run: ``python benchmarks/time_vs_error.py [--quick] [--seeds 1 2 3 4 5 6]``.  One core.  Prints Markdown
tables, writes ``benchmarks/results/time_vs_error.csv`` and the Pareto plot
``benchmarks/results/time_vs_error.png``.

1. Analytic cases (the scenes of ``tests/test_integrator.py``) at time steps 0.25-4 ms: terminal
   settling of a 5 mm sphere (relative error of the velocity against the drag law solved with
   ``brentq``), a sphere leaving a fixed sphere in roll mode (error of the angle against
   arccos(10/17)), rolling in a groove (largest position error against ``solve_ivp``, in D).  The
   pocket angle (tilt test) is exact to round-off and does not depend on the step.
2. The reference scene (40 x 20 D50, 4 layers, sigma_phi = 0.5, D50 = 5 mm, tau* = 0.1, A = 1
   synthetic turbulence) on several beds (seeds: bed and record), each run spun up 1.5 s from its
   deposition (the bed takes about a second to reach steady transport: ``benchmarks/spinup.py``).
   Chaotic realisations of one bed part within a fraction of a second, so no single run is a
   reference for another; each variant (one setting of the defaults changed: the step, the flow's
   refresh interval, the sub-step fraction and rates, the patch) is judged by its mean
   over the beds against the mean of converged runs of the same beds (0.5 ms step, the flow refreshed
   at every step, sub-step fraction 0.025, every grain on the fastest grain's sub-steps, 2 s window),
   with the standard
   error of the paired per-bed differences, next to the rms error of a single run (the scatter of
   realisations included) and the wall time.  The windows 0.5, 1 and 2 s are the starts of one
   run with the defaults.
"""

import argparse
import math
import pathlib
import sys
import time
import warnings

import numpy as np
from scipy.optimize import brentq

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from landlab_bedload_dns import Patch  # noqa: E402
from tests.test_integrator import (  # noqa: E402  (the analytic scenes, not copied)
    G,
    NU,
    R,
    groove_error,
    leaving_angle,
    on_top_of_sphere,
    single_grain,
)
from _results import RESULTS, write_rows  # noqa: E402  (benchmarks/ is on the path)
from _scene import reference_patch  # noqa: E402
from paired import paired_difference  # noqa: E402


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def analytic_rows(steps):
    d = 0.005
    w = brentq(lambda w: w**2 - 4.0 / 3.0 * R * G * d / (0.44 + 24.4 / (w * d / NU)), 1e-6, 10.0)
    cos_ref = 10.0 / 17.0
    rows = []
    for dt in steps:
        res, wall = timed(lambda: Patch(single_grain(d, 50.0), dt=dt).run(duration=2.0))
        rows.append({"case": "terminal settling 5 mm", "dt_ms": 1e3 * dt, "error": abs(-res.bed.velocities[0, 2] - w) / w,
                     "unit": "relative", "wall_s": wall})
        res, wall = timed(lambda: Patch(on_top_of_sphere(1e-4), drag=False, added_mass_coefficient=0.0, mode="roll",
                                        dt=dt).run(duration=0.5))
        err = abs(math.degrees(math.acos(leaving_angle(res))) - math.degrees(math.acos(cos_ref)))
        rows.append({"case": "leaving a sphere (roll)", "dt_ms": 1e3 * dt, "error": err, "unit": "degrees",
                     "wall_s": wall})
        err, wall = timed(lambda: groove_error(dt))
        rows.append({"case": "rolling in a groove", "dt_ms": 1e3 * dt, "error": err / d, "unit": "D",
                     "wall_s": wall})
    return rows


# the reference scene's settings: the package's defaults, and the converged run every variant is judged against
DEFAULTS = {"dt": 1e-3, "substep_fraction": 0.05, "substep_rates": "multi_rate", "flow_update_interval": 0.01}
# (the flow refreshed at every step of the converged run)
CONVERGED = {"dt": 5e-4, "substep_fraction": 0.025, "substep_rates": "shared", "flow_update_interval": 5e-4}
# (label, settings, patch in D50): every variant changes one thing of the defaults
VARIANTS = [
    ("defaults", {}, (40, 20)),
    ("dt 2 ms", {"dt": 2e-3}, (40, 20)),
    ("dt 0.5 ms", {"dt": 5e-4}, (40, 20)),
    ("refresh 20 ms", {"flow_update_interval": 0.02}, (40, 20)),
    ("refresh 5 ms", {"flow_update_interval": 0.005}, (40, 20)),
    ("c 0.1", {"substep_fraction": 0.1}, (40, 20)),
    ("c 0.2", {"substep_fraction": 0.2}, (40, 20)),
    ("two rates", {"substep_rates": "two_rate"}, (40, 20)),
    ("shared rates", {"substep_rates": "shared"}, (40, 20)),
    ("patch 20x10", {}, (20, 10)),
]


def scene_run(settings, size, seed, spinup, windows):
    """One bed: spin up, then run the windows one after the other (a run in pieces is the same run).

    Returns the wall time of each piece, its q* and the median pocket angle at its end.
    """
    patch = reference_patch(seed, 0.1, size=size, **settings)
    _, spin_wall = timed(lambda: patch.run(duration=spinup))
    pieces = []
    for w in np.diff(np.concatenate([[0.0], windows])):
        res, wall = timed(lambda: patch.run(duration=float(w)))
        angles = res.pocket_angles[np.isfinite(res.pocket_angles)]
        pieces.append({"duration": float(w), "q_star": res.einstein_number, "wall": wall,
                       "median": float(np.median(angles)) if angles.size else math.nan,
                       "grain_substeps": res.diagnostics["grain_substeps"]})
    return spin_wall, pieces


def window_values(spin_wall, pieces, n):
    """q*, median angle, wall time (spin-up and window) and grain-sub-steps over the first ``n`` pieces."""
    first = pieces[:n]
    t = sum(p["duration"] for p in first)
    return {"q_star": sum(p["q_star"] * p["duration"] for p in first) / t, "median": first[-1]["median"],
            "wall_s": spin_wall + sum(p["wall"] for p in first), "window_wall_s": sum(p["wall"] for p in first),
            "grain_substeps": sum(p["grain_substeps"] for p in first), "window_s": t}


def paired_stats(values, reference):
    """:func:`paired.paired_difference` of ``values`` against ``reference`` over the beds where both are finite."""
    keep = np.isfinite(values) & np.isfinite(reference)
    if not keep.any():
        return math.nan, math.nan
    return paired_difference(np.asarray(reference)[keep].tolist(), np.asarray(values)[keep].tolist())


def scene_rows(quick, seeds):
    """Rows of the reference scene: each variant over the beds ``seeds``, against the converged run of each bed.

    ``q_bias`` is the variant's mean q* over the beds relative to the converged mean, with the standard error
    of the paired per-bed differences; ``q_single_rms`` the rms relative error of one run of the variant
    against the converged mean (what a single run of that length gives, the scatter of realisations
    included); the median pocket angle likewise, in degrees.  The patch variant deposits smaller beds, so its
    differences are not paired with the same grains.
    """
    spinup = 0.05 if quick else 1.5
    windows = [0.05, 0.1] if quick else [0.5, 1.0, 2.0]
    long_window = windows[-1]
    variants = [v for v in VARIANTS if v[0] in ("defaults", "c 0.1")] if quick else VARIANTS
    size_ref = (20, 10) if quick else (40, 20)
    for settings in (CONVERGED, DEFAULTS):        # compile the log-law kernels outside the timings
        scene_run(settings, (20, 10), seeds[0], 0.002, [0.002])
    ref = {s: window_values(*scene_run(CONVERGED, size_ref, s, spinup, [long_window]), 1) for s in seeds}
    q_ref = np.array([ref[s]["q_star"] for s in seeds])
    m_ref = np.array([ref[s]["median"] for s in seeds])
    q_mean = float(q_ref.mean())
    rows = [{"case": "reference scene", "variant": "converged", "converged": True, "beds": len(seeds),
             "dt_ms": 1e3 * CONVERGED["dt"], "refresh_ms": 1e3 * CONVERGED["flow_update_interval"],
             "substep_fraction": CONVERGED["substep_fraction"],
             "substep_rates": CONVERGED["substep_rates"], "patch": f"{size_ref[0]}x{size_ref[1]}",
             "window_s": long_window, "spinup_s": spinup, "q_star": q_mean, "q_bias": 0.0, "q_bias_se": 0.0,
             "q_single_rms": float(np.sqrt(np.mean((q_ref / q_mean - 1.0) ** 2))), "median": float(np.nanmean(m_ref)),
             "median_shift": 0.0, "median_shift_se": 0.0,
             "wall_s": float(np.mean([ref[s]["wall_s"] for s in seeds])),
             "sim_per_wall": long_window / float(np.mean([ref[s]["window_wall_s"] for s in seeds])),
             "grain_substeps": float(np.mean([ref[s]["grain_substeps"] for s in seeds]))}]
    for label, change, size in variants:
        settings = {**DEFAULTS, **change}
        size = (20, 10) if quick else size
        # the defaults run the longest window in pieces: each shorter window is the start of the same run
        runs = {s: scene_run(settings, size, s, spinup, windows if label == "defaults" else [windows[1]])
                for s in seeds}
        for n in (range(1, len(windows) + 1) if label == "defaults" else [1]):
            vals = {s: window_values(*runs[s], n) for s in seeds}
            q = np.array([vals[s]["q_star"] for s in seeds])
            m = np.array([vals[s]["median"] for s in seeds])
            bias, bias_se = paired_stats(q, q_ref)
            shift, shift_se = paired_stats(m, m_ref)
            window = vals[seeds[0]]["window_s"]
            rows.append({"case": "reference scene", "variant": label, "converged": False, "beds": len(seeds),
                         "dt_ms": 1e3 * settings["dt"], "refresh_ms": 1e3 * settings["flow_update_interval"],
                         "substep_fraction": settings["substep_fraction"],
                         "substep_rates": settings["substep_rates"], "patch": f"{size[0]}x{size[1]}",
                         "window_s": window, "spinup_s": spinup, "q_star": float(q.mean()),
                         "q_bias": bias / q_mean, "q_bias_se": bias_se / q_mean,
                         "q_single_rms": float(np.sqrt(np.mean((q / q_mean - 1.0) ** 2))),
                         "median": float(np.nanmean(m)), "median_shift": shift, "median_shift_se": shift_se,
                         "wall_s": float(np.mean([vals[s]["wall_s"] for s in seeds])),
                         "sim_per_wall": window / float(np.mean([vals[s]["window_wall_s"] for s in seeds])),
                         "grain_substeps": float(np.mean([vals[s]["grain_substeps"] for s in seeds]))})
    return rows


def plot(analytic, scene, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for case in sorted({r["case"] for r in analytic}):
        rs = [r for r in analytic if r["case"] == case]
        axes[0].loglog([r["wall_s"] for r in rs], [max(r["error"], 1e-12) for r in rs], "o-",
                       label=f"{case} ({rs[0]['unit']})")
        for r in rs:
            axes[0].annotate(f"{r['dt_ms']:g} ms", (r["wall_s"], max(r["error"], 1e-12)), fontsize=7)
    axes[0].set_xlabel("wall time (s)")
    axes[0].set_ylabel("error")
    axes[0].set_title("analytic cases, time step sweep")
    axes[0].legend(fontsize=7)
    for r in scene[1:]:
        axes[1].errorbar(r["wall_s"], abs(r["q_bias"]), yerr=r["q_bias_se"], fmt="o", capsize=3)
        axes[1].plot(r["wall_s"], r["q_single_rms"], "x", color="0.5")
        axes[1].annotate(f"{r['variant']}, {r['window_s']:g} s", (r["wall_s"], abs(r["q_bias"])), fontsize=7)
    axes[1].plot([], [], "o", color="C0", label="|bias| of the mean over the beds (+- s.e.)")
    axes[1].plot([], [], "x", color="0.5", label="rms error of one run")
    axes[1].legend(fontsize=7)
    axes[1].set_xscale("log")
    axes[1].set_yscale("log")
    axes[1].set_xlabel("wall time of one run, spin-up included (s)")
    axes[1].set_ylabel("q* error against the converged mean (rel.)")
    axes[1].set_title(f"reference scene, tau* = 0.1, A = 1, {scene[0]['beds']} beds")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two steps, a small scene, short windows, two beds")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6],
                        help="beds (and records) of the reference scene")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    Patch(single_grain(0.005, 50.0), dt=1e-3).run(duration=0.01)       # compile outside the timings
    steps = (1e-3, 2e-3) if args.quick else (2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3)
    analytic = analytic_rows(steps)
    print("| case | step (ms) | error | unit | wall (s) |")
    print("|---|---|---|---|---|")
    for r in analytic:
        print(f"| {r['case']} | {r['dt_ms']:g} | {r['error']:.3g} | {r['unit']} | {r['wall_s']:.2f} |", flush=True)
    seeds = [1, 2] if args.quick else list(args.seeds)
    scene = scene_rows(args.quick, seeds)
    print()
    print("| variant | step (ms) | refresh (ms) | c | sub-step rates | patch (D50) | window (s) | q* (mean) | q* bias (rel.) +- s.e. | "
          "q* rms of one run (rel.) | median pocket angle | shift (deg) +- s.e. | wall per run (s) | "
          "simulated s / wall s | grain-sub-steps |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in scene:
        print(f"| {r['variant']} | {r['dt_ms']:g} | {r['refresh_ms']:g} | {r['substep_fraction']:g} | {r['substep_rates']} | {r['patch']} | "
              f"{r['window_s']:g} | {r['q_star']:.4f} | {r['q_bias']:+.3f} +- {r['q_bias_se']:.3f} | "
              f"{r['q_single_rms']:.2f} | {r['median']:.1f} | {r['median_shift']:+.1f} +- {r['median_shift_se']:.1f} | "
              f"{r['wall_s']:.1f} | {r['sim_per_wall']:.3f} | {r['grain_substeps']:.3g} |", flush=True)
    if not args.quick:
        write_rows("time_vs_error", analytic + scene)
        plot(analytic, scene, RESULTS / "time_vs_error.png")


if __name__ == "__main__":
    main()
