"""Validation runs of issue 4: q* against tau*, against the fluctuation amplitude, grain velocity.

Each run deposits the reference bed (or a smaller one with ``--length/--width``), runs a
patch with a spin-up and a measurement window, and appends one row to a CSV file
that ``notebooks/03_validation.ipynb`` reads.  Rows record the scene, the options
(datum offset, ks, sheltering), the measured flux with its batch-means standard
error, the mean grain velocity, moving fraction, entrainment rate, and the wall time.

    python benchmarks/validation.py shields --values 0.06 0.1 0.2 --turbulence synthetic   # 1.5 s spin-up, 1 s window
    python benchmarks/validation.py amplitude --shields 0.05 --values 0 1 2
    python benchmarks/validation.py shields --values 0.1 --seed 1 2 3 --dt 5e-4   # an ensemble over beds
    python benchmarks/validation.py shields --values 0.2 0.3 --turbulence synthetic --moving-contacts paths \
        --out benchmarks/results/shields_paths.csv     # time-consistent meetings of moving grains
"""

import argparse
import csv
import itertools
import pathlib
import time

import numpy as np

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.options import SUBSTEP_RATES, PhysicsOptions
from _results import RESULTS, refuse_other_columns  # (benchmarks/ is on the path)

FIELDS = ["sweep", "shields", "amplitude", "turbulence", "length_d50", "width_d50", "layers", "sigma_phi",
          "d50", "seed", "dt", "spinup", "duration", "datum_offset", "ks_over_d50", "shelter", "shelter_eta",
          "shelter_decay", "q_star", "q_star_stderr", "mean_grain_velocity", "shear_velocity", "moving_fraction",
          "entrainment_rate", "pocket_median_d50", "pocket_p16_d50", "pocket_p84_d50", "wall_s", "grain_substeps",
          "stick_moving", "visible_grain_velocity", "settled", "moving_contacts", "waited_substeps",
          "impact_friction", "substep_rates", "substep_fraction", "fluid_feedback", "moving_drag_fraction",
          "critical_stokes", "mode", "track_spin", "flow_update_steps", "lift_coefficient",
          "feedback_min_speed", "flow_update_interval"]


def run_one(args, shields, amplitude, turbulence):
    d50 = args.d50
    bed = GrainBed.deposit(length=args.length * d50, width=args.width * d50, d50=d50, sigma_phi=args.sigma_phi,
                           layers=args.layers, seed=args.seed)
    opts = dict(datum_offset=args.datum_offset, ks_over_d50=args.ks, shelter=not args.no_shelter,
                shelter_eta=args.shelter_eta, shelter_decay=args.shelter_decay, moving_contacts=args.moving_contacts,
                impact_friction=args.impact_friction, substep_rates=args.substep_rates,
                substep_fraction=args.substep_fraction, fluid_feedback=args.fluid_feedback,
                critical_stokes=args.critical_stokes, mode=args.mode, track_spin=args.track_spin,
                flow_update_interval=args.flow_update_interval, lift=args.lift, lift_coefficient=args.lift_coefficient,
                feedback_min_speed=args.feedback_min_speed)
    patch = Patch(bed, shields=shields, turbulence=turbulence, amplitude=amplitude, dt=args.dt, seed=args.seed,
                  **opts)
    t0 = time.perf_counter()
    res = patch.run(duration=args.duration, spinup=args.spinup, progress=args.progress)
    wall = time.perf_counter() - t0
    if args.netcdf:
        name = f"{args.out.stem}_tau{shields:g}_A{amplitude:g}_dt{patch.dt:g}_seed{args.seed}.nc"
        res.to_netcdf(args.out.parent / name)
    pockets = res.pocket_angle_statistics()
    near = int(np.argmin(np.abs(pockets["size_class"].values - 1.0)))
    return {"shields": shields, "amplitude": amplitude, "turbulence": turbulence or "none",
            "length_d50": args.length, "width_d50": args.width, "layers": args.layers, "sigma_phi": args.sigma_phi,
            "d50": d50, "seed": args.seed, "dt": patch.dt, "spinup": args.spinup, "duration": args.duration,
            "datum_offset": args.datum_offset, "ks_over_d50": args.ks, "shelter": not args.no_shelter,
            "shelter_eta": args.shelter_eta, "shelter_decay": args.shelter_decay,
            "q_star": res.einstein_number, "q_star_stderr": res.einstein_stderr,
            "mean_grain_velocity": res.mean_grain_velocity, "shear_velocity": res.shear_velocity,
            "moving_fraction": res.moving_fraction, "entrainment_rate": res.entrainment_rate,
            "pocket_median_d50": float(pockets["median"][near]), "pocket_p16_d50": float(pockets["p16"][near]),
            "pocket_p84_d50": float(pockets["p84"][near]), "wall_s": wall,
            "grain_substeps": res.diagnostics["grain_substeps"], "stick_moving": res.diagnostics["stick_moving"],
            "visible_grain_velocity": res.visible_grain_velocity, "settled": res.diagnostics["settled"],
            "moving_contacts": args.moving_contacts, "waited_substeps": res.diagnostics["waited_substeps"],
            "impact_friction": args.impact_friction, "substep_rates": args.substep_rates,
            "substep_fraction": args.substep_fraction, "fluid_feedback": args.fluid_feedback,
            "moving_drag_fraction": res.moving_drag_fraction, "critical_stokes": args.critical_stokes,
            "mode": args.mode, "track_spin": patch.options.track_spin, "flow_update_steps": patch.flow_update_steps,
            "lift_coefficient": args.lift_coefficient if args.lift else 0.0,
            "feedback_min_speed": args.feedback_min_speed, "flow_update_interval": args.flow_update_interval}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", choices=["shields", "amplitude"])
    p.add_argument("--values", type=float, nargs="+", required=True, help="tau* or A values")
    p.add_argument("--shields", type=float, default=0.05, help="tau* of an amplitude sweep")
    p.add_argument("--turbulence", default=None, choices=[None, "synthetic"])
    p.add_argument("--amplitude", type=float, default=1.0)
    p.add_argument("--length", type=float, default=40.0, help="patch length in D50")
    p.add_argument("--width", type=float, default=20.0, help="patch width in D50")
    p.add_argument("--layers", type=int, default=4)
    p.add_argument("--sigma-phi", type=float, default=0.5)
    p.add_argument("--d50", type=float, default=0.005)
    p.add_argument("--seed", type=int, nargs="+", default=[1], help="bed (and record) seeds: one run each")
    p.add_argument("--dt", type=float, default=None)
    p.add_argument("--spinup", type=float, default=1.5,
                   help="s before the window (the deposited bed takes about 1 s to reach steady transport at "
                        "tau* = 0.1-0.3: benchmarks/spinup.py; 0.3 until 2026-12-18)")
    p.add_argument("--duration", type=float, default=1.0, help="window (s; 0.5 until 2026-12-18)")
    p.add_argument("--datum-offset", type=float, default=0.25)
    p.add_argument("--ks", type=float, default=PhysicsOptions.ks_over_d50, help="ks / D50")
    p.add_argument("--no-shelter", action="store_true")
    p.add_argument("--shelter-eta", type=float, default=0.5)
    p.add_argument("--shelter-decay", type=float, default=2.0)
    p.add_argument("--moving-contacts", default="paths", choices=["paths", "wait"],
                   help="how moving grains meet within a sub-step (PhysicsOptions.moving_contacts)")
    p.add_argument("--impact-friction", type=float, default=0.0,
                   help="PhysicsOptions.impact_friction (0: the paper's frictionless rebound)")
    p.add_argument("--substep-rates", default=PhysicsOptions.substep_rates, choices=sorted(SUBSTEP_RATES),
                   help="PhysicsOptions.substep_rates")
    p.add_argument("--substep-fraction", type=float, default=PhysicsOptions.substep_fraction,
                   help="PhysicsOptions.substep_fraction: the most a moving grain travels in a sub-step, in D_min")
    p.add_argument("--fluid-feedback", action=argparse.BooleanOptionalAction, default=PhysicsOptions.fluid_feedback,
                   help="PhysicsOptions.fluid_feedback: the flow loses the momentum the moving grains take")
    p.add_argument("--feedback-min-speed", type=float, default=PhysicsOptions.feedback_min_speed,
                   help="PhysicsOptions.feedback_min_speed: the flow loses the drag of grains at least this fast (u*)")
    p.add_argument("--critical-stokes", type=float, default=PhysicsOptions.critical_stokes,
                   help="PhysicsOptions.critical_stokes: no rebound at or below it (105, the paper's)")
    p.add_argument("--mode", default=PhysicsOptions.mode, choices=["roll", "slide"],
                   help="PhysicsOptions.mode: rolling without slip (the paper's) or frictionless sliding")
    p.add_argument("--track-spin", action=argparse.BooleanOptionalAction, default=None,
                   help="PhysicsOptions.track_spin: free grains keep their spin; landings keep angular momentum "
                        "(neither flag: where it applies, the default)")
    p.add_argument("--flow-update-interval", type=float, default=PhysicsOptions.flow_update_interval,
                   help="PhysicsOptions.flow_update_interval: s between updates of the datum and the bed's sheltering "
                        "(a whole number of steps; until 2026-12-18 --flow-update-steps, 10 steps)")
    p.add_argument("--lift", action="store_true",
                   help="PhysicsOptions.lift: the lift of Wiberg & Smith (1985) on exposed grains")
    p.add_argument("--lift-coefficient", type=float, default=PhysicsOptions.lift_coefficient,
                   help="PhysicsOptions.lift_coefficient, C_L (with --lift)")
    p.add_argument("--out", type=pathlib.Path, default=RESULTS / "validation.csv")
    p.add_argument("--progress", action="store_true")
    p.add_argument("--netcdf", action="store_true", help="also write each run's dataset next to the CSV")
    args = p.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    new = not args.out.exists()
    refuse_other_columns(args.out, FIELDS)
    seeds = list(args.seed)
    for v, seed in itertools.product(args.values, seeds):
        args.seed = seed
        if args.sweep == "shields":
            row = run_one(args, v, args.amplitude, args.turbulence)
        else:
            row = run_one(args, args.shields, v, "synthetic")
        row["sweep"] = args.sweep
        with args.out.open("a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=FIELDS)
            if new:
                w.writeheader()
                new = False
            w.writerow(row)
        print(", ".join(f"{k}={row[k]:.4g}" if isinstance(row[k], float) else f"{k}={row[k]}"
                        for k in ("shields", "amplitude", "seed", "q_star", "q_star_stderr", "mean_grain_velocity",
                                  "wall_s")), flush=True)

if __name__ == "__main__":
    main()
