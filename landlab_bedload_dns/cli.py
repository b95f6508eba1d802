"""The ``bedload-dns`` command.

``bedload-dns demo`` deposits the default bed (40 x 20 D50, 4 layers,
sigma_phi = 0.5, D50 = 5 mm) and prints its pocket friction angles by size
class.  ``bedload-dns patch --shields 0.1`` runs one patch under a log-law
flow and writes its dataset (netCDF).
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
    t0 = time.perf_counter()
    bed = _bed_from(args)
    t_bed = time.perf_counter() - t0
    angles = bed_pocket_angles(bed)
    stats = pocket_angle_statistics(angles, bed.diameters, bed.d50, class_edges=2.0 ** np.arange(-1, 1.01, 0.25))
    n_exposed = int(exposed_grains(bed).sum())
    print(f"landlab_bedload_dns {__version__}: demo bed")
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
    demo = sub.add_parser("demo", help="deposit the default bed and print its pocket angles")
    _add_bed_arguments(demo)
    demo.set_defaults(func=_demo)
    patch = sub.add_parser("patch", help="run one patch under a log-law flow and write its dataset")
    _add_bed_arguments(patch)
    patch.add_argument("--shields", type=float, required=True, help="Shields number tau*")
    patch.add_argument("--turbulence", choices=["none", "synthetic"], default="none")
    patch.add_argument("--amplitude", type=float, default=1.0, help="fluctuation amplitude A")
    patch.add_argument("--dt", type=float, default=None, help="time step (s)")
    patch.add_argument("--spinup", type=float, default=0.2, help="spin-up (s)")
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
