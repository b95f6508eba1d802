"""The ``bedload-dns`` command.

``bedload-dns demo`` deposits the default bed (40 x 20 D50, 4 layers,
sigma_phi = 0.5, D50 = 5 mm) and prints its pocket friction angles by size
class.
"""

import argparse
import sys
import time

import numpy as np

from . import __version__
from .bed import GrainBed
from .flow import exposed_grains
from .pockets import bed_pocket_angles, pocket_angle_statistics


def _demo(args):
    t0 = time.perf_counter()
    bed = GrainBed.deposit(length=args.length * args.d50, width=args.width * args.d50, d50=args.d50,
                           sigma_phi=args.sigma_phi, layers=args.layers, seed=args.seed)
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


def build_parser():
    parser = argparse.ArgumentParser(prog="bedload-dns", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="deposit the default bed and print its pocket angles")
    demo.add_argument("--d50", type=float, default=0.005, help="median grain size by mass (m)")
    demo.add_argument("--sigma-phi", type=float, default=0.5, help="spread in psi = log2(D)")
    demo.add_argument("--length", type=float, default=40.0, help="patch length in D50")
    demo.add_argument("--width", type=float, default=20.0, help="patch width in D50")
    demo.add_argument("--layers", type=float, default=4.0, help="mobile bed thickness in D50")
    demo.add_argument("--seed", type=int, default=1)
    demo.set_defaults(func=_demo)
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
