"""The package against YADE (DEM with HydroForceEngine), same bed and flow, side by side (issue 6).

Run: ``python benchmarks/yade_compare.py [--quick]`` where YADE is installed (Debian package
``yade``; the script says so and stops otherwise).  One core for each code.  Prints a Markdown table
and writes ``benchmarks/results/yade_compare.csv``.

The bed: uniform 5 mm grains deposited by the package (20 x 10 D50 periodic box, 4 layers, seed 1),
the same centres and fixed bottom layer given to YADE (``benchmarks/yade/scene.py``).  The flow: the
package's log law (datum 0.25 D50 below the mean crest, z0 = 2 D50 / 30, kappa = 0.41), steady, no
turbulence, no lift, Dallavalle drag at the grain centre, buoyancy; YADE gets the profile on a
D50 / 20 grid, fixed in time.  The package runs with ``shelter=False``, ``added_mass_coefficient=0``
and ``drag_evaluation="centre"`` so that both codes apply the same fluid force (its default model,
with sheltering, added mass and drag integrated over the exposed height, is shown too).  Contacts
differ by construction: the package's rigid grains with event-located impacts and the Stokes-number
restitution rule; YADE's soft spheres (ViscElMat, restitution 0.5, friction tan = 0.5, contact time
5e-4 s, step 2.5e-5 s).  The same-force run is repeated with the package's Coulomb friction at
impacts at YADE's coefficient (``impact_friction=0.5``; the package's default is the paper's
frictionless rebound).

``--beds N`` repeats the comparison on the beds of seeds 1 to N (``yade_compare_beds.csv``, a row per
bed and stage) and prints the means over the beds: single beds of this small scene scatter far more
than a run's own standard error says, in both codes.
"""

import argparse
import json
import math
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.options import P_Z0, SUBSTEP_RATES, PhysicsOptions
from _results import write_rows

HERE = pathlib.Path(__file__).resolve().parent
# (YADE's HydroForceEngine runs uncoupled here: its profile does not lose what the grains take)
SAME_FORCE = {"shelter": False, "added_mass_coefficient": 0.0, "drag_evaluation": "centre", "fluid_feedback": False}
FRICTION = 0.5      # YADE's tan(friction angle)


def run_ours(bed, shields, spinup, window, **options):
    patch = Patch(bed, shields=shields, **options)
    t0 = time.perf_counter()
    res = patch.run(duration=window, spinup=spinup)
    wall = time.perf_counter() - t0
    return res.einstein_number, res.einstein_stderr, wall


def run_yade(bed, shields, spinup, window, folder):
    datum_patch = Patch(bed, shields=shields, **SAME_FORCE)
    path = folder / "bed.npz"
    np.savez(path, positions=bed.positions, diameters=bed.diameters, fixed=bed.fixed, length=bed.length,
             width=bed.width, datum=datum_patch.datum, z0=datum_patch._par[P_Z0], d50=bed.d50)
    out = folder / f"yade_{shields}.json"
    cmd = ["yade", "-n", "-j1", "-x", str(HERE / "yade" / "scene.py"), str(path), str(shields), str(spinup),
           str(window), str(out)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=3600)
    result = json.loads(out.read_text())
    q = np.asarray(result["q_series"])
    # standard error by blocking the 1 ms samples, as the package does
    best = math.nan
    x = q.copy()
    while x.size >= 8:
        se = x.std(ddof=1) / math.sqrt(x.size)
        best = se if not best >= se else best
        x = 0.5 * (x[: 2 * (x.size // 2): 2] + x[1: 2 * (x.size // 2): 2])
    scale = math.sqrt(1.65 * 9.81 * bed.d50**3)
    return result["q_star"], best / scale, result["wall_s"], result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one stage, short windows")
    parser.add_argument("--moving-contacts", default="paths", choices=["paths", "wait"],
                        help="the package's PhysicsOptions.moving_contacts (results: yade_compare_paths.csv)")
    parser.add_argument("--substep-rates", default=PhysicsOptions.substep_rates, choices=sorted(SUBSTEP_RATES),
                        help="the package's PhysicsOptions.substep_rates (other than shared, one bed: "
                             "yade_compare_paths_<rates>.csv)")
    parser.add_argument("--beds", type=int, default=1,
                        help="beds of seeds 1 to N, with means over them (results: yade_compare_beds.csv)")
    args = parser.parse_args(argv)
    if args.beds < 1:
        parser.error(f"--beds must be at least 1, got {args.beds}")
    if shutil.which("yade") is None:
        print("YADE is not installed (Debian package 'yade'): nothing to compare.")
        return
    warnings.simplefilter("ignore")
    stages = (0.1,) if args.quick else (0.06, 0.1, 0.2, 0.4)
    spinup, window = (0.01, 0.02) if args.quick else (0.1, 0.3)
    beds = [GrainBed.deposit(length=20 * 0.005, width=10 * 0.005, d50=0.005, sigma_phi=0.0, layers=4, seed=seed)
            for seed in range(1, args.beds + 1)]
    Patch(beds[0], shields=0.1).run(duration=0.005)                 # compile outside the timings
    rows = []
    for seed, bed in enumerate(beds, start=1):
        print(f"bed {seed}: {bed.n_grains} uniform 5 mm grains ({int(bed.fixed.sum())} fixed), {spinup} s spin-up, "
              f"{window} s window")
        print()
        print("| tau* | q* YADE | q* package (same fluid force) | q* package (default model) | ratio package / YADE | "
              "wall s per simulated s: YADE | package | YADE / package | q* package (same force, impact friction "
              f"{FRICTION}) | ratio / YADE | wall s per simulated s |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        with tempfile.TemporaryDirectory() as tmp:
            for ts in stages:
                row = compare(bed, ts, spinup, window, pathlib.Path(tmp), args)
                row["seed"] = seed
                rows.append(row)
        print()
    if args.beds > 1:
        print_means(rows, stages)
    if not args.quick:
        name = "yade_compare" if args.moving_contacts == "wait" else "yade_compare_paths"
        name += "" if args.substep_rates == "shared" else f"_{args.substep_rates}"
        write_rows(name if args.beds == 1 else "yade_compare_beds", rows)


def compare(bed, ts, spinup, window, folder, args):
    """One stage on one bed: YADE, the package with the same fluid force (without and with impact
    friction) and with its default model; prints the table row and returns it."""
    qy, sey, wy, info = run_yade(bed, ts, spinup, window, folder)
    ours = {"moving_contacts": args.moving_contacts, "substep_rates": args.substep_rates}
    qo, seo, wo = run_ours(bed, ts, spinup, window, **ours, **SAME_FORCE)
    qd, sed, _ = run_ours(bed, ts, spinup, window, **ours)
    qf, sef, wf = run_ours(bed, ts, spinup, window, **ours, impact_friction=FRICTION, **SAME_FORCE)
    sim = spinup + window
    print(f"| {ts} | {qy:.4g} +- {sey:.2g} | {qo:.4g} +- {seo:.2g} | {qd:.4g} +- {sed:.2g} | {qo / qy:.2f} | "
          f"{wy / sim:.3g} | {wo / sim:.3g} | {wy / wo:.1f} | {qf:.4g} +- {sef:.2g} | {qf / qy:.2f} | "
          f"{wf / sim:.3g} |", flush=True)
    return {"shields": ts, "q_star_yade": qy, "q_star_yade_se": sey, "q_star_same_force": qo,
            "q_star_same_force_se": seo, "q_star_default": qd, "q_star_default_se": sed,
            "wall_per_sim_yade": wy / sim, "wall_per_sim_package": wo / sim, "speed_ratio": wy / wo,
            "yade_steps": info["steps"], "yade_dt": info["dt"], "q_star_friction": qf,
            "q_star_friction_se": sef, "wall_per_sim_friction": wf / sim}


def print_means(rows, stages):
    """Means over the beds per stage: q* of each code and setting, the ratios of the means, and the
    spread of the per-bed ratios."""
    print("Means over the beds:")
    print()
    print("| tau* | beds | q* YADE | q* package (same force) | ratio | q* package (impact friction) | ratio | "
          "per-bed ratios with friction | YADE / package wall time |")
    print("|---|---|---|---|---|---|---|---|---|")
    for ts in stages:
        sel = [r for r in rows if r["shields"] == ts]
        qy = np.mean([r["q_star_yade"] for r in sel])
        qo = np.mean([r["q_star_same_force"] for r in sel])
        qf = np.mean([r["q_star_friction"] for r in sel])
        per = " ".join(f"{r['q_star_friction'] / r['q_star_yade']:.2f}" for r in sel)
        speed = sum(r["wall_per_sim_yade"] for r in sel) / sum(r["wall_per_sim_package"] for r in sel)
        print(f"| {ts} | {len(sel)} | {qy:.4g} | {qo:.4g} | {qo / qy:.2f} | {qf:.4g} | {qf / qy:.2f} | {per} | "
              f"{speed:.1f} |")


if __name__ == "__main__":
    sys.exit(main())
