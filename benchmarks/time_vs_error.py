"""Run time against error (issue 6): step size, patch size and window length.

Run: ``python benchmarks/time_vs_error.py [--quick]``.  One core.  Prints Markdown tables, writes
``benchmarks/results/time_vs_error.csv`` and the Pareto plot ``benchmarks/results/time_vs_error.png``.

1. Analytic cases (the scenes of ``tests/test_integrator.py``) at time steps 0.25-4 ms: terminal
   settling of a 5 mm sphere (relative error of the velocity against the drag law solved with
   ``brentq``), a sphere leaving a fixed sphere in roll mode (error of the angle against
   arccos(10/17)), rolling in a groove (largest position error against ``solve_ivp``, in D).  The
   pocket angle (tilt test) is exact to round-off and does not depend on the step.
2. The reference scene (40 x 20 D50, 4 layers, sigma_phi = 0.5, D50 = 5 mm, tau* = 0.1, 0.1 s
   spin-up, A = 1 with one synthetic realisation shared by all runs as a record): q* and the median
   pocket angle of runs with other steps, a smaller patch and shorter or longer windows, against a
   converged run (0.5 ms step, 40 x 20 D50, 1.2 s window, every grain on the fastest grain's
   sub-steps); error bars combine both runs' standard errors.  Runs with ``substep_rates="two_rate"``
   at 1 and 0.5 ms show what the slow grains' single sub-step costs in accuracy and saves in time.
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

from landlab_bedload_dns import GrainBed, Patch  # noqa: E402
from landlab_bedload_dns.flow import SyntheticTurbulence, TurbulenceRecord  # noqa: E402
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


def shared_record(duration, shields=0.1, d50=0.005, dt=2.5e-4, seed=1):
    """One synthetic realisation on a fine grid, as a record: every run of the sweep feels the same forcing.

    (``turbulence="synthetic"`` draws its noise per time step, so runs with different steps would see
    different realisations; with an integral time of 5 D50 / u* = 0.28 s the realisation dominates
    q* over windows of a few tenths of a second.)
    """
    u_star = math.sqrt(shields * R * G * d50)
    synth = SyntheticTurbulence()
    synth.start(u_star=u_star, d50=d50, dt=dt, seed=seed)
    n = int(math.ceil(duration / dt)) + 1
    return TurbulenceRecord(dt * np.arange(n), 1.0 + synth.next(n))


def scene_run(dt, size, window, rates, spinup, bed_cache, record):
    if size not in bed_cache:
        bed_cache[size] = GrainBed.deposit(length=size[0] * 0.005, width=size[1] * 0.005, d50=0.005, sigma_phi=0.5,
                                           layers=4, seed=1)
    patch = Patch(bed_cache[size], shields=0.1, turbulence=record, dt=dt, seed=1, substep_rates=rates)
    res, wall = timed(lambda: patch.run(duration=window, spinup=spinup))
    angles = res.pocket_angles[np.isfinite(res.pocket_angles)]
    # standard error of the median by the normal approximation: 1.2533 sd / sqrt(n)
    med_se = 1.2533 * angles.std(ddof=1) / math.sqrt(angles.size)
    return {"q_star": res.einstein_number, "q_se": res.einstein_stderr, "median": float(np.median(angles)),
            "median_se": med_se, "wall_s": wall, "sim_per_wall": (window + spinup) / wall}


def scene_rows(quick):
    cache = {}
    spin = 0.02 if quick else 0.1
    base = (1e-3, (20, 10) if quick else (40, 20), 0.05 if quick else 0.6, "shared")
    ref_cfg = (5e-4, base[1], 2 * base[2], "shared")
    variants = [base, (2e-3, *base[1:]), (5e-4, *base[1:]), (1e-3, (20, 10), *base[2:]),
                (1e-3, base[1], base[2] / 2, "shared"), (1e-3, base[1], 2 * base[2], "shared"),
                (1e-3, *base[1:3], "two_rate"), (5e-4, *base[1:3], "two_rate"), (1e-3, base[1], 2 * base[2], "two_rate")]
    if quick:
        variants = [variants[0], variants[6]]
    record = shared_record(spin + ref_cfg[2] + 0.05)
    ref = scene_run(*ref_cfg, spin, cache, record)
    rows = [{"case": "reference scene", "dt_ms": 1e3 * ref_cfg[0], "patch": f"{ref_cfg[1][0]}x{ref_cfg[1][1]}",
             "window_s": ref_cfg[2], "substep_rates": ref_cfg[3], **ref, "q_error": 0.0, "q_error_se": 0.0, "median_error": 0.0,
             "median_error_se": 0.0, "converged": True}]
    for dt, size, window, rates in variants:
        r = scene_run(dt, size, window, rates, spin, cache, record)
        q_err_se = math.hypot(r["q_se"], ref["q_se"])
        m_err_se = math.hypot(r["median_se"], ref["median_se"])
        rows.append({"case": "reference scene", "dt_ms": 1e3 * dt, "patch": f"{size[0]}x{size[1]}", "window_s": window,
                     "substep_rates": rates, **r, "q_error": (r["q_star"] - ref["q_star"]) / ref["q_star"], "q_error_se": q_err_se / ref["q_star"],
                     "median_error": r["median"] - ref["median"], "median_error_se": m_err_se, "converged": False})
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
        axes[1].errorbar(r["wall_s"], abs(r["q_error"]), yerr=r["q_error_se"], fmt="o", capsize=3)
        axes[1].annotate(f"{r['dt_ms']:g} ms, {r['patch']}, {r['window_s']:g} s, {r['substep_rates']}",
                         (r["wall_s"], abs(r["q_error"])), fontsize=7)
    axes[1].set_xscale("log")
    axes[1].set_xlabel("wall time (s)")
    axes[1].set_ylabel("|q* - q*_converged| / q*_converged")
    axes[1].set_title("reference scene, tau* = 0.1")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two steps, a small scene, short windows")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    Patch(single_grain(0.005, 50.0), dt=1e-3).run(duration=0.01)       # compile outside the timings
    steps = (1e-3, 2e-3) if args.quick else (2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3)
    analytic = analytic_rows(steps)
    print("| case | step (ms) | error | unit | wall (s) |")
    print("|---|---|---|---|---|")
    for r in analytic:
        print(f"| {r['case']} | {r['dt_ms']:g} | {r['error']:.3g} | {r['unit']} | {r['wall_s']:.2f} |", flush=True)
    scene = scene_rows(args.quick)
    print()
    print("| step (ms) | patch (D50) | window (s) | sub-step rates | q* +- s.e. | q* error (rel.) +- s.e. | "
          "median pocket angle | angle error (deg) +- s.e. | wall (s) | simulated s / wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in scene:
        tag = " (converged reference)" if r["converged"] else ""
        print(f"| {r['dt_ms']:g}{tag} | {r['patch']} | {r['window_s']:g} | {r['substep_rates']} | "
              f"{r['q_star']:.4f} +- {r['q_se']:.4f} | "
              f"{r['q_error']:+.2f} +- {r['q_error_se']:.2f} | {r['median']:.1f} | "
              f"{r['median_error']:+.1f} +- {r['median_error_se']:.1f} | {r['wall_s']:.1f} | {r['sim_per_wall']:.3f} |",
              flush=True)
    if not args.quick:
        write_rows("time_vs_error", analytic + scene)
        plot(analytic, scene, RESULTS / "time_vs_error.png")


if __name__ == "__main__":
    main()
