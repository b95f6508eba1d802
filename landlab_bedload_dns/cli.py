"""The ``bedload-dns`` command.

``bedload-dns demo`` runs BedloadDNS on a small sloping channel grid and
writes ``bedload_demo.nc`` and ``bedload_demo.png``; ``bedload-dns bed``
deposits the default bed (40 x 20 D50, 4 layers, sigma_phi = 0.5, D50 = 5 mm)
and prints its pocket friction angles by size class; ``bedload-dns patch
--shields 0.1`` runs one patch under a log-law flow and writes its dataset;
``bedload-dns bench [--quick] [names]`` runs the benchmarks of ``benchmarks/``.
"""

import argparse
import sys
import time

import numpy as np

from . import __version__
from .bed import GrainBed
from .flow import exposed_grains
from .patch import Patch
from .pockets import bed_pocket_angles, pocket_angle_statistics


def _demo(args):
    from .demo import run_demo

    t0 = time.perf_counter()
    grid, comp, rows = run_demo(output=args.output, figure=args.figure, steps=args.steps, workers=args.workers,
                                seed=args.seed, progress=not args.quiet, strategy=args.strategy,
                                sample_duration=args.sample_duration)
    wall = time.perf_counter() - t0
    core = grid.core_nodes
    print(f"landlab_bedload_dns {__version__}: BedloadDNS on a {grid.shape[0]} x {grid.shape[1]} sloping channel "
          f"({core.size} core nodes, {grid.dx:g} m spacing), {args.strategy} strategy")
    st = comp.settings
    print(f"  patches {st['patch_length']:g} x {st['patch_width']:g} D50, {st['layers']:g} layers, "
          f"{st['sample_duration']:g} s of grain motion per node and step: small for speed, so node fluxes are "
          "noisy (docs/component.md)")
    print("   time (s)  nodes run  dry  below  steady   mean q*    max q*   bed change (mm)   wall (s)")
    for r in rows:
        print(f"  {r['time']:9.0f} {r['run']:10d} {r['dry']:4d} {r['below']:6d} {r['steady']:7d} "
              f"{r['q_star_mean']:9.3g} {r['q_star_max']:9.3g}   {1e3 * r['dz_min']:+7.3f} {1e3 * r['dz_max']:+7.3f}"
              f" {r['wall']:10.1f}")
    mid = grid.shape[1] // 2
    print()
    print(f"  cross-section at x = {grid.x_of_node[mid]:g} m after the last step:")
    print("       y (m)  depth (m)    tau*       q*   q (mm**2/s)  pocket angle median (p16-p84, deg)")
    for row in range(1, grid.shape[0] - 1):
        n = row * grid.shape[1] + mid
        f = grid.at_node
        print(f"  {grid.y_of_node[n]:10g} {f['surface_water__depth'][n]:10.3f} {f['bed_surface__shields_number'][n]:7.3f}"
              f" {f['bedload_sediment__einstein_number'][n]:8.3g} "
              f"{1e6 * f['bedload_sediment__unit_volume_flux_magnitude'][n]:13.3g}"
              f"   {f['bed_surface_grain__pocket_friction_angle_median'][n]:6.1f} "
              f"({f['bed_surface_grain__pocket_friction_angle_p16'][n]:.1f}-"
              f"{f['bed_surface_grain__pocket_friction_angle_p84'][n]:.1f})")
    wrote = args.output + (f" and {args.figure}" if args.figure else "")
    print(f"\n  wrote {wrote}; {wall:.1f} s in all")
    return 0


def _bed(args):
    t0 = time.perf_counter()
    bed = _bed_from(args)
    t_bed = time.perf_counter() - t0
    angles = bed_pocket_angles(bed)
    stats = pocket_angle_statistics(angles, bed.diameters, bed.d50, class_edges=2.0 ** np.arange(-1, 1.01, 0.25))
    n_exposed = int(exposed_grains(bed).sum())
    print(f"landlab_bedload_dns {__version__}: deposited bed")
    print(f"  {bed.n_grains} grains ({int(bed.fixed.sum())} fixed), box {bed.length:.3f} x {bed.width:.3f} m, "
          f"D50 = {bed.d50 * 1000:.1f} mm, sigma_phi = {args.sigma_phi}, seed {args.seed}")
    print(f"  deposited in {t_bed:.2f} s; {n_exposed} exposed grains, "
          f"{int(np.isfinite(angles).sum())} exposed resting grains tilt-tested downstream")
    print()
    print("  D/D50 class    count   mean   median   p16    p84   (pocket friction angle, degrees)")
    for i in range(stats.sizes["size_class"]):
        row = stats.isel(size_class=i)
        if int(row["count"]) == 0:
            continue
        print(f"  {float(row.class_lower):5.2f}-{float(row.class_upper):4.2f}  {int(row['count']):8d} "
              f"{float(row['mean']):6.1f} {float(row['median']):8.1f} {float(row.p16):6.1f} {float(row.p84):6.1f}")
    return 0


_SCRIPTS = {"validation", "paired", "spinup", "drag_by_speed", "pocket_classes", "speed_by_state"}


def benchmark_dir():
    """The ``benchmarks/`` folder of the source tree this package runs from (editable installs)."""
    import pathlib

    return pathlib.Path(__file__).resolve().parents[1] / "benchmarks"


def _bench(args):
    import importlib.util

    folder = benchmark_dir()
    # validation.py (a sweep), paired.py (its comparison) and the studies of the validation's runs
    # (spinup.py, drag_by_speed.py, pocket_classes.py, speed_by_state.py) take their own arguments: run them as scripts
    available = (sorted(p.stem for p in folder.glob("*.py")
                        if p.stem not in _SCRIPTS and not p.stem.startswith("_")) if folder.is_dir() else [])
    if not available:
        raise ValueError(f"no benchmarks found in {folder}: bedload-dns bench runs from a source checkout "
                         "(pip install -e .)")
    names = args.names or available
    unknown = sorted(set(names) - set(available))
    if unknown:
        raise ValueError(f"unknown benchmark {', '.join(unknown)}; available: {', '.join(available)}")
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))           # the scripts share benchmarks/_results.py
    for name in names:
        print(f"## {name}{' (quick)' if args.quick else ''}\n", flush=True)
        spec = importlib.util.spec_from_file_location(f"benchmark_{name}", folder / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        module.main(["--quick"] if args.quick else [])
        print(flush=True)
    return 0


def _bed_from(args):
    return GrainBed.deposit(length=args.length * args.d50, width=args.width * args.d50, d50=args.d50,
                            sigma_phi=args.sigma_phi, layers=args.layers, seed=args.seed)


def _patch(args):
    bed = _bed_from(args)
    turbulence = None if args.turbulence == "none" else args.turbulence
    patch = Patch(bed, shields=args.shields, turbulence=turbulence, amplitude=args.amplitude, dt=args.dt,
                  seed=args.seed)
    t0 = time.perf_counter()
    res = patch.run(duration=args.duration, spinup=args.spinup, progress=not args.quiet)
    wall = time.perf_counter() - t0
    res.to_netcdf(args.output)
    print(f"tau* = {res.shields_number:.4g}, u* = {res.shear_velocity:.4g} m/s, {bed.n_grains} grains, "
          f"{args.spinup + args.duration:.3g} s simulated in {wall:.1f} s")
    print(f"q = {res.flux:.4g} +- {res.flux_stderr:.2g} m**2/s, q* = {res.einstein_number:.4g} "
          f"+- {res.einstein_stderr:.2g}; moving fraction {res.moving_fraction:.3g}; wrote {args.output}")
    return 0


def _add_bed_arguments(p):
    p.add_argument("--d50", type=float, default=0.005, help="median grain size by mass (m)")
    p.add_argument("--sigma-phi", type=float, default=0.5, help="spread in psi = log2(D)")
    p.add_argument("--length", type=float, default=40.0, help="patch length in D50")
    p.add_argument("--width", type=float, default=20.0, help="patch width in D50")
    p.add_argument("--layers", type=float, default=4.0, help="mobile bed thickness in D50")
    p.add_argument("--seed", type=int, default=1)


def build_parser():
    parser = argparse.ArgumentParser(prog="bedload-dns", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run BedloadDNS on a small sloping channel; write netCDF and a PNG map")
    demo.add_argument("--steps", type=int, default=3, help="component steps (60 s each)")
    demo.add_argument("--workers", type=int, default=2, help="worker processes (1: in-process)")
    demo.add_argument("--strategy", choices=["direct", "response-curve"], default="direct")
    demo.add_argument("--sample-duration", type=float, default=0.2,
                      help="simulated seconds of grain motion per node and step")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--output", default="bedload_demo.nc", help="netCDF file to write")
    demo.add_argument("--figure", default="bedload_demo.png", help="PNG map to write ('' for none)")
    demo.add_argument("--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=_demo)
    bench = sub.add_parser("bench", help="run the benchmarks of benchmarks/ (validation.py runs as a script)")
    bench.add_argument("names", nargs="*", help="benchmark names (file stems in benchmarks/)")
    bench.add_argument("--quick", action="store_true", help="each benchmark's quick preset")
    bench.set_defaults(func=_bench)
    bed = sub.add_parser("bed", help="deposit the default bed and print its pocket angles")
    _add_bed_arguments(bed)
    bed.set_defaults(func=_bed)
    patch = sub.add_parser("patch", help="run one patch under a log-law flow and write its dataset")
    _add_bed_arguments(patch)
    patch.add_argument("--shields", type=float, required=True, help="Shields number tau*")
    patch.add_argument("--turbulence", choices=["none", "synthetic"], default="none")
    patch.add_argument("--amplitude", type=float, default=1.0, help="fluctuation amplitude A")
    patch.add_argument("--dt", type=float, default=None, help="time step (s)")
    patch.add_argument("--spinup", type=float, default=1.5,
                       help="spin-up (s; the reference bed takes about 1.25 s to steady transport at tau* = 0.1)")
    patch.add_argument("--duration", type=float, default=0.5, help="measurement window (s)")
    patch.add_argument("--output", default="bedload_patch.nc", help="netCDF file to write")
    patch.add_argument("--quiet", action="store_true", help="no progress bar")
    patch.set_defaults(func=_patch)
    return parser


def main(argv=None):
    """Entry point of the ``bedload-dns`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:
        print(f"bedload-dns: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
