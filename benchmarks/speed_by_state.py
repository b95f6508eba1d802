"""Streamwise speed of the moving grains by contact state on the evolved reference beds (issue 4, grain velocity).

Run: ``python benchmarks/speed_by_state.py [--shields 0.1 0.3] [--seed 1 2 3] [--no-fluid-feedback]
[--critical-stokes 105]``.

Each bed (synthetic turbulence A = 1, the package's defaults otherwise) is spun up, then recorded
every ``--every`` steps through the window.  Over the recorded grains faster than 0.1 u* (the
package's "visible" grains), the mean streamwise velocity (in u*) and the share of each moving state
(FREE: saltating; ROLL1 and ROLL2: on one or two stationary supports) is printed next to Fernandez
Luque & van Beek's ``11.5 (u* - 0.7 u*c)`` with tau*c = 0.047, and the share of the grains in a moving
state (of any speed) that stood still from one record to the next (:func:`standing_share`; the bed
mean of the shares).  Prints a Markdown table.
"""

import argparse
import math

import numpy as np

from landlab_bedload_dns.states import FREE, ROLL1, ROLL2
from _scene import reference_patch  # (benchmarks/ is on the path)

STATES = {"FREE": FREE, "ROLL1": ROLL1, "ROLL2": ROLL2}


def speeds_by_state(u, state, u_star, min_speed=0.1):
    """Per moving state: ``(sum of u / u*, count)`` over the entries with ``u > min_speed u*``.

    ``u`` and ``state`` are arrays of the same shape (records by grains).

    Examples
    --------
    >>> u = np.array([[0.5, 0.01, 0.2], [0.3, 0.4, 0.0]])
    >>> st = np.array([[FREE, FREE, ROLL1], [FREE, ROLL2, ROLL1]])
    >>> {k: (round(s, 6), n) for k, (s, n) in speeds_by_state(u, st, 0.1).items()}
    {'FREE': (8.0, 2), 'ROLL1': (2.0, 1), 'ROLL2': (4.0, 1)}
    """
    fast = u > min_speed * u_star
    return {name: (float(u[fast & (state == code)].sum() / u_star), int((fast & (state == code)).sum()))
            for name, code in STATES.items()}


def standing_share(x, state, diameters, interval, length, width, g=9.81, settle_speed=1e-3):
    """Share of the grains in a moving state that stood still between two records, and per state.

    A grain stands still when it travels less than ``settle_speed sqrt(g D)`` times the ``interval``
    between the records (s), the speed below which the package lets slow grains held by their
    neighbours come to rest.  ``x`` holds the positions (records by grains by 3, periodic in x and y),
    ``state`` the states; a grain counts at each record where it is in a moving state at both ends.
    Returns ``(share of all, {state: share})``.

    Examples
    --------
    >>> x = np.zeros((2, 3, 3)); x[1, 0, 0] = 1e-3                   # grain 0 moves 1 mm in 10 ms
    >>> st = np.array([[FREE, ROLL1, ROLL2], [FREE, ROLL1, ROLL2]])
    >>> share, by = standing_share(x, st, np.full(3, 0.005), 0.01, 1.0, 1.0)
    >>> round(share, 3), {k: round(v, 3) for k, v in by.items()}
    (0.667, {'FREE': 0.0, 'ROLL1': 1.0, 'ROLL2': 1.0})
    """
    d = np.diff(x, axis=0)
    d[..., 0] -= length * np.round(d[..., 0] / length)
    d[..., 1] -= width * np.round(d[..., 1] / width)
    travel = np.linalg.norm(d, axis=2)
    moving = np.isin(state[1:], list(STATES.values())) & np.isin(state[:-1], list(STATES.values()))
    still = moving & (travel < settle_speed * np.sqrt(g * diameters)[None, :] * interval)
    by = {k: float(still[state[1:] == code].sum() / max(1, (moving & (state[1:] == code)).sum()))
          for k, code in STATES.items()}
    return float(still.sum() / max(1, moving.sum())), by


def flvb(shields, critical=0.047):
    """Fernandez Luque & van Beek's grain velocity in u*: ``11.5 (1 - 0.7 sqrt(tau*c / tau*))``."""
    return 11.5 * (1.0 - 0.7 * math.sqrt(critical / shields))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shields", type=float, nargs="+", default=[0.1, 0.3])
    p.add_argument("--seed", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--spinup", type=float, default=1.5)
    p.add_argument("--duration", type=float, default=0.5)
    p.add_argument("--every", type=int, default=10, help="steps between records")
    p.add_argument("--fluid-feedback", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--critical-stokes", type=float, default=None, help="St_c (the package's default if left out)")
    args = p.parse_args(argv)
    options = {"fluid_feedback": args.fluid_feedback}
    if args.critical_stokes is not None:
        options["critical_stokes"] = args.critical_stokes
    print(f"{options}, beds {args.seed}, {args.spinup} s + {args.duration} s, A = 1\n")
    print("| tau* | FLvB (u*) | " + " | ".join(f"{k} (u*) | {k} share" for k in STATES) +
          " | moving states standing still | FREE, ROLL1, ROLL2 standing still |")
    print("|---|---|" + "---|---|" * len(STATES) + "---|---|")
    for tau in args.shields:
        total = {k: [0.0, 0] for k in STATES}
        standing, standing_by = [], []
        for seed in args.seed:
            patch = reference_patch(seed, tau, **options)
            patch.run(duration=args.spinup)
            ds = patch.run(duration=args.duration, record_every=args.every).to_dataset()
            for k, (s, n) in speeds_by_state(ds["velocity"].values[..., 0], ds["state"].values,
                                             patch.shear_velocity).items():
                total[k][0] += s
                total[k][1] += n
            share, by = standing_share(ds["position"].values, ds["state"].values, patch.bed.diameters,
                                       args.every * patch.dt, patch.bed.length, patch.bed.width)
            standing.append(share)
            standing_by.append(by)
        n_all = max(1, sum(n for _, n in total.values()))
        cells = " | ".join(f"{s / max(1, n):.2f} | {n / n_all:.0%}" for s, n in total.values())
        still = ", ".join(f"{np.mean([b[k] for b in standing_by]):.0%}" for k in STATES)
        print(f"| {tau:g} | {flvb(tau):.2f} | {cells} | {np.mean(standing):.0%} | {still} |", flush=True)


if __name__ == "__main__":
    main()
