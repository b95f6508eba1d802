"""Speed of the reference scene under flow (issue 4): simulated seconds per wall second.

Run: ``python benchmarks/flow_speed.py [--quick]``.  One core.  Prints three Markdown tables.

1. The reference bed (40 x 20 D50, 4 layers, sigma_phi = 0.5, D50 = 5 mm, seed 1) at tau* = 0.06,
   0.1 and 0.2, steady (A = 0) and with the synthetic record (A = 1): after a spin-up, the
   simulated time per wall time of a window, with what a step did on average (moving grains,
   grain-sub-steps, located events, REST re-tests).  The same spun-up patch, copied, runs the
   window with every moving grain on the sub-steps of the fastest (``substep_rates="shared"``)
   and with ``"two_rate"``, each at the default sub-step fraction (c = 0.05: no grain travels more
   than c D_min in a sub-step) and at c = 0.2, and with ``"multi_rate"`` at c = 0.05: the speed-up
   is the ratio of the wall time to the first row's, and q* of each window shows what the setting
   changes (within one window's noise;
   ``benchmarks/paired.py`` compares settings over beds).
2. What parts of a step cost at tau* = 0.1 (steady): the same spun-up patch, copied, run over the
   same window with the moving grains' sheltering update switched off, and with the drag taken at
   the grain centre instead of four Gauss points.  The differences bound the cost of sheltering
   and of the profile integration; the rest is contacts and collisions (event location, state
   changes, REST tests).
3. Where the time of a step goes, measured without changing the run: each spun-up scene of table 1,
   copied, runs the window again with ``profile=True`` (``landlab_bedload_dns.costs``: the kernel's
   phases timed by the cycle counter), and the share of each phase is printed, a column per scene.
"""

import argparse
import copy
import time

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.options import P_CENTRE, P_SHELTER, P_SUBSTEP, P_RATES, SUBSTEP_RATES


def timed(patch, duration):
    t0 = time.perf_counter()
    res = patch.run(duration=duration)
    return time.perf_counter() - t0, res


def per_step(res, name):
    return res.diagnostics[name] / res.flux_series.size


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    spinup, window = (0.05, 0.05) if args.quick else (0.3, 0.3)
    bed = GrainBed.deposit(length=0.2, width=0.1, d50=0.005, sigma_phi=0.5, layers=4, seed=1)
    Patch(bed, shields=0.1, turbulence="synthetic").run(duration=0.003)      # compile outside timing
    print("| tau* | flow | sub-step rates | c | simulated s / wall s | speed-up | q* of the window | moving grains | "
          "grain-sub-steps / step | events / step | REST re-tests / step |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    spun = None
    scenes = {}
    for tau in (0.06, 0.1, 0.2):
        for turb in (None, "synthetic"):
            patch = Patch(bed, shields=tau, turbulence=turb, amplitude=1.0, seed=1)
            patch.run(duration=spinup)
            if tau == 0.1 and turb is None:
                spun = copy.deepcopy(patch)
            scenes[f"{tau}, {'A = 1' if turb else 'steady'}"] = copy.deepcopy(patch)
            base = None
            for c, rates in ((0.05, "shared"), (0.05, "two_rate"), (0.05, "multi_rate"), (0.2, "shared"),
                             (0.2, "two_rate")):
                p = copy.deepcopy(patch)
                p._par[P_RATES] = SUBSTEP_RATES[rates]
                p._par[P_SUBSTEP] = c
                wall, res = timed(p, window)
                base = base or wall
                print(f"| {tau} | {'A = 1 synthetic' if turb else 'steady'} | {rates} | {c:g} | {window / wall:.3g} | "
                      f"{base / wall:.2f} | {res.einstein_number:.3g} | {res.moving_series.mean():.0f} | "
                      f"{per_step(res, 'grain_substeps'):.0f} | {per_step(res, 'event_bisections'):.0f} | "
                      f"{per_step(res, 'rest_retests'):.1f} |", flush=True)
    print()
    print("| tau* = 0.1, steady, same spun-up state | wall (s) | relative |")
    print("|---|---|---|")
    variants = {"full model": {}, "no sheltering update of moving grains": {P_SHELTER: 0.0},
                "drag at the grain centre (1 point instead of 4)": {P_CENTRE: 1.0}}
    base = None
    for name, changes in variants.items():
        p = copy.deepcopy(spun)
        for k, v in changes.items():
            p._par[k] = v
        wall, _ = timed(p, window)
        base = base or wall
        print(f"| {name} | {wall:.2f} | {wall / base:.2f} |", flush=True)
    print()
    cost_table(scenes, window)


def cost_table(scenes, window):
    """Table 3: the share of the run in each phase (%), a column per scene, from profiled runs."""
    shares = {}
    for name, patch in scenes.items():
        res = copy.deepcopy(patch).run(duration=window, profile=True)
        total = sum(res.costs.values())
        shares[name] = {k: 100.0 * v / total for k, v in res.costs.items()}
    phases = list(next(iter(shares.values())))
    print("| phase (% of the run) | " + " | ".join(f"tau* = {n}" for n in shares) + " |")
    print("|---|" + "---|" * len(shares))
    for k in phases:
        print(f"| {k} | " + " | ".join(f"{shares[n][k]:.1f}" for n in shares) + " |")


if __name__ == "__main__":
    main()
