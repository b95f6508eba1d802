"""Which moving grains take the drag the flow loses (``fluid_feedback``), by grain speed.

Run: ``python benchmarks/drag_by_speed.py [--shields 0.1] [--seed 1 2 3] [--min-speed 0]``.  Prints a
Markdown table.

Each bed (the reference bed, A = 1, the flow's loss and ``track_spin`` on) is spun up for 0.3 s; then,
every 5 ms for 0.2 s, the drag of every moving grain that the loss counts (centre above the mean crest,
speed at least ``--min-speed`` u*) is summed by the grain's speed, with the flux those grains carry.
With ``--min-speed 0`` (the rule before ``feedback_min_speed``) the grains slower than 0.1 u* took a
third of the counted drag at tau* = 0.1 and carried under 1 % of the flux (docs/validation.md §1f).
"""

import argparse

import numpy as np

from landlab_bedload_dns.layout import G_EXPOSED, G_FACTOR, G_VOL
from landlab_bedload_dns.motion import _force_at
from landlab_bedload_dns.options import P_FB_FLOOR, P_GX, P_RHO, P_RHO_S, P_ZD
from landlab_bedload_dns.states import ROLL1
from _scene import reference_patch  # (benchmarks/ is on the path)

EDGES = (0.0, 0.02, 0.1, 0.5, 1.0, 2.0, 4.0, np.inf)     # grain speed, in u*


def counted_drag(patch, min_speed):
    """Streamwise drag (N) and ``V v_x`` (m**4/s) of the moving grains the loss counts, and their speeds in u*."""
    par, g = patch._par, patch._gconst
    pos, vel = patch.bed.positions, patch.bed.velocities
    weight_x = (par[P_RHO_S] - par[P_RHO]) * par[P_GX]
    drag, flux, speed = [], [], []
    for i in np.flatnonzero(patch.bed.state >= ROLL1):
        s = float(np.linalg.norm(vel[i])) / patch.shear_velocity
        if g[i, G_EXPOSED] <= 0.0 or pos[i, 2] - par[P_ZD] <= par[P_FB_FLOOR] or s < min_speed:
            continue
        f = _force_at(i, tuple(pos[i]), tuple(vel[i]), g[i, G_FACTOR], g, par)
        drag.append(f[0] - weight_x * g[i, G_VOL])
        flux.append(g[i, G_VOL] * vel[i, 0])
        speed.append(s)
    return np.array(drag), np.array(flux), np.array(speed)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shields", type=float, default=0.1)
    parser.add_argument("--seed", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--min-speed", type=float, default=0.0, help="feedback_min_speed of the runs (u*)")
    args = parser.parse_args(argv)
    k = len(EDGES) - 1
    drag, flux, count = np.zeros(k), np.zeros(k), np.zeros(k)
    samples = 0
    for seed in args.seed:
        patch = reference_patch(seed, args.shields, fluid_feedback=True, track_spin=True,
                                feedback_min_speed=args.min_speed)
        patch.run(duration=0.3)
        for _ in range(40):
            patch.run(duration=0.005)
            d, q, s = counted_drag(patch, args.min_speed)
            b = np.searchsorted(EDGES, s, side="right") - 1
            np.add.at(drag, b, d)
            np.add.at(flux, b, q)
            np.add.at(count, b, 1.0)
            samples += 1
    print(f"tau* = {args.shields}, beds {args.seed}, min speed {args.min_speed} u*, {samples} samples\n")
    print("| speed (u*) | grains counted per sample | share of the counted drag | share of their flux |")
    print("|---|---|---|---|")
    for b in range(k):
        print(f"| {EDGES[b]:g}–{EDGES[b + 1]:g} | {count[b] / samples:.1f} | {drag[b] / drag.sum():.3f} | "
              f"{flux[b] / flux.sum():.3f} |")


if __name__ == "__main__":
    main()
