"""Integrator cost: moving grains, and what resting and buried grains cost beside them.

Run: ``python benchmarks/kernel.py [--quick]``.  One core.  Prints a Markdown table.

* moving: a loose cloud of equal free grains settling in still water (every grain moves,
  none touches another yet): grain-sub-steps and grain-steps per second.  No grain can meet another
  within a step, so each takes its sub-steps at once (``Patch.set_skips(isolated_free=True)``, the
  default); a second row runs the same cloud through every sub-step with the others, as grains
  that have neighbours go (``isolated_free=False``).
* resting / buried: a deposited bed in still water, where every grain rests and its
  forcing never changes; its cost per grain and step is set against a moving grain's.
  Neither exposed nor buried resting grains are visited in a step whose forcing did
  not change; the third row is what a REST re-test costs when it did.
"""

import argparse
import copy
import time

import numpy as np

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.flow import exposed_grains


def cloud(n, d50=0.005, seed=0):
    rng = np.random.default_rng(seed)
    length = width = 0.2
    step = 3.0 * d50
    nx = int(length // step)
    k = np.arange(n)
    pos = np.c_[(k % nx + 0.5) * step, (k // nx % nx + 0.5) * step, 1.0 + (k // (nx * nx)) * step]
    d = np.full(n, d50)          # one size: equal fall speeds, so no grain overtakes another
    return GrainBed.from_arrays(pos, d, np.zeros(n, bool), length, width)


def time_run(patch, duration):
    t0 = time.perf_counter()
    res = patch.run(duration=duration)
    return time.perf_counter() - t0, res


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    n_cloud = 500 if args.quick else 4000
    steps = 50 if args.quick else 200
    Patch(cloud(50)).run(duration=0.002)                 # compile outside timing
    p = Patch(cloud(n_cloud), dt=1e-3)
    p.run(duration=0.05)                                 # grains at speed
    rows = []
    for isolated in (True, False):
        q = copy.deepcopy(p)
        q.set_skips(isolated_free=isolated)
        wall, res = time_run(q, steps * 1e-3)
        gs = res.diagnostics["grain_substeps"]
        if isolated:
            per_substep, per_step = wall / gs, wall / (n_cloud * steps)
        rows.append(("moving (free, settling)" if isolated else "moving, through every sub-step (isolated_free off)",
                     n_cloud, wall, f"{gs / wall:.3g} grain-sub-steps/s, {n_cloud * steps / wall:.3g} grain-steps/s",
                     wall / (n_cloud * steps) / per_step))
    bed = GrainBed.deposit(length=0.2, width=0.1, d50=0.005, sigma_phi=0.5, layers=4, seed=1)
    n_rest_steps = 20 * steps
    empty = Patch(GrainBed.from_arrays([[0.05, 0.05, 0.0025]], [0.005], [True], 0.1, 0.1), dt=1e-3)
    w_empty, _ = time_run(empty, n_rest_steps * 1e-3)
    rest = Patch(bed, dt=1e-3)
    rest.run(duration=0.001)                             # the one REST test at the start
    w_rest, _ = time_run(rest, n_rest_steps * 1e-3)
    n_rest = int((bed.state == 1).sum())
    n_buried = int(((bed.state == 1) & ~exposed_grains(bed)).sum())
    cost_rest = max(w_rest - w_empty, 0.0) / (n_rest * n_rest_steps)
    rows.append(("resting, unchanged forcing (deposited bed, exposed and buried)", n_rest, w_rest,
                 f"{cost_rest * 1e9:.3g} ns per grain-step", cost_rest / per_step))
    # the first step of a fresh patch tests every resting grain; the kernel's own clock (profile=True, under 1 %
    # of the run) times that phase: a difference of two one-step wall times would be lost in the noise of the
    # result's statistics
    res_t = Patch(bed, dt=1e-3).run(duration=1e-3, profile=True)
    tests = res_t.diagnostics["rest_retests"]
    w_test = res_t.costs["rest_tests"]
    cost_test = w_test / tests
    rows.append(("REST re-test when forcing changes (one step, every resting grain)", tests, w_test,
                 f"{cost_test * 1e9:.3g} ns per test", cost_test / per_step))
    print("| grains | count | wall (s) | rate | cost / moving grain-step |")
    print("|---|---|---|---|---|")
    for name, n, w, rate, rel in rows:
        print(f"| {name} | {n} | {w:.4f} | {rate} | {rel:.3g} |")
    print(f"\nmoving grain: {per_substep * 1e6:.2f} us per grain-sub-step, {per_step * 1e6:.2f} us per "
          f"grain-step; {n_buried} of the {n_rest} resting grains are buried (cost as resting: zero work)")


if __name__ == "__main__":
    main()
