"""The cost profile of a patch run (``Patch.run(..., profile=True)``, :mod:`landlab_bedload_dns.costs`)."""

import time

import numpy as np

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.costs import PHASES


def small_patch():
    bed = GrainBed.deposit(length=0.05, width=0.05, d50=0.005, sigma_phi=0.5, layers=2, seed=4)
    return Patch(bed, shields=0.2, turbulence="synthetic", amplitude=1.0, seed=4)


def test_profiling_changes_nothing_but_the_costs():
    """A profiled run is the unprofiled one to the last bit: the clock only reads the cycle counter."""
    runs = []
    for profile in (False, True):
        patch = small_patch()
        res = patch.run(duration=0.05, profile=profile)
        runs.append((patch.bed.positions.copy(), patch.bed.velocities.copy(), patch.bed.state.copy(),
                     {k: v for k, v in res.diagnostics.items() if k != "transitions"}, res.costs))
    (p0, v0, s0, d0, c0), (p1, v1, s1, d1, c1) = runs
    assert np.array_equal(p0, p1) and np.array_equal(v0, v1) and np.array_equal(s0, s1)
    assert d0 == d1 and d0["grain_substeps"] > 0
    assert c0 is None
    assert set(c1) == set(PHASES) | {"flow_update", "other"} and all(v >= 0.0 for v in c1.values())
    assert c1["integration"] > 0.0 and c1["rest_tests"] > 0.0


def test_the_phases_are_parts_of_the_run():
    """Each phase is a share of the run's wall time: together no more than it (no time counted twice)."""
    patch = small_patch()
    patch.run(duration=0.01)
    t0 = time.perf_counter()
    res = patch.run(duration=0.05, profile=True)
    wall = time.perf_counter() - t0
    assert sum(res.costs.values()) <= wall
    assert sum(res.costs[k] for k in PHASES) > 0.0


def test_a_cloud_in_still_water_goes_all_to_isolated_grains():
    """Every grain of a dilute settling cloud is isolated (nothing within reach in a step): it is advanced
    whole at the step's start, so no time goes to the per-grain integration or to events."""
    d, box, n = 0.005, 0.06, 8
    k = np.arange(n * n)
    pos = np.c_[(k % n + 0.5) * box / n, (k // n + 0.5) * box / n, 0.2 + 0.3 * box * (k % 3)]
    patch = Patch(GrainBed.from_arrays(pos, np.full(len(pos), d), np.zeros(len(pos), bool), box, box), dt=1e-3)
    res = patch.run(duration=0.03, profile=True)
    assert res.diagnostics["isolated_grain_substeps"] == res.diagnostics["grain_substeps"] > 0
    c = res.costs
    for name in ("integration", "neighbour_queries", "event_search", "event_location", "event_resolution",
                 "standing_still"):
        assert c[name] == 0.0, name
    assert c["isolated_grains"] > 0.0
