"""Per-step neighbour lists of the moving grains against brute force, and a run with them against one without."""

import copy

import numpy as np
import pytest

from landlab_bedload_dns import GrainBed, Patch
from landlab_bedload_dns.layout import COUNT_NAMES, G_R, N_COUNTS
from landlab_bedload_dns.cells import CellList, cell_move
from landlab_bedload_dns.neighbours import F_CELLS, F_LISTED, R_COLUMN, build_lists, neighbours, new_lists, note_move

from .test_cells import periodic_distance, random_cloud


def brute_within(p, r, x, reach, length, width):
    """Indices (ascending) of the grains whose centre is within ``reach + r_j`` of ``x`` (periodic in x, y)."""
    return np.nonzero(periodic_distance(p, x, length, width) <= reach + r)[0].tolist()


def cloud_with_lists(seed, skin, n_moving=200):
    rng = np.random.default_rng(seed)
    p, d, length, width = random_cloud(rng)
    cl = CellList.build(p, d, length, width)
    gconst = np.zeros((len(d), 1))
    gconst[:, 0] = 0.5 * d
    moving = rng.choice(len(d), n_moving, replace=False).astype(np.int64)
    nbl, nbf = new_lists(len(d), 64 * len(d), True)
    build_lists(7, moving, n_moving, np.zeros(len(d), bool), p, gconst, skin, length, width, cl.levels, cl.z0,
                cl.head, cl.next, np.empty(len(d), dtype=np.int64), nbl, nbf)
    return rng, p, gconst, length, width, cl, moving, nbl, nbf


def query(o, x, reach, p, gconst, length, width, cl, nbl, nbf):
    out = np.empty(len(p), dtype=np.int64)
    k = neighbours(o, x, reach, out, p, gconst, length, width, cl.levels, cl.z0, cl.head, cl.next, nbl, nbf)
    return out[:k].tolist()


def test_list_and_cell_queries_give_the_brute_force_grains_by_index():
    rng, p, gconst, length, width, cl, moving, nbl, nbf = cloud_with_lists(0, skin=0.4)
    r = gconst[:, 0]
    for o in moving[:100]:
        for _ in range(3):
            # a point near the grain, a reach that fits its list, and one that does not
            x = p[o] + rng.uniform(-0.1, 0.1, 3)
            for reach in (r[o] + rng.uniform(0.0, 0.25), r[o] + rng.uniform(0.35, 1.0)):
                assert query(o, x, reach, p, gconst, length, width, cl, nbl, nbf) == \
                    brute_within(p, r, x, reach, length, width)
    assert nbf[F_LISTED] > 0 and nbf[F_CELLS] > 0          # both ways were taken


def test_moves_within_the_step_widen_the_drift_until_the_lists_give_way():
    rng, p, gconst, length, width, cl, moving, nbl, nbf = cloud_with_lists(1, skin=0.4)
    r = gconst[:, 0]
    o = int(moving[0])
    # move moving grains by up to 0.15 (the drift), keeping the cells current
    for g in moving[1:60]:
        x = p[g] + rng.uniform(-0.15, 0.15, 3) / np.sqrt(3.0)
        note_move(g, x, p, length, width, nbl, nbf)
        cell_move(cl.levels, cl.z0, cl.head, cl.next, cl.grain_class, p, g, x[0] % length, x[1] % width, x[2])
    assert 0.1 < nbf[1] <= 0.15 + 1e-12                     # the drift: the farthest move
    answered = []
    for reach in (r[o] + 0.2, r[o] + 0.3):          # with the drift: within the skin, then past it
        listed = nbf[F_LISTED]
        assert query(o, p[o], reach, p, gconst, length, width, cl, nbl, nbf) == \
            brute_within(p, r, p[o], reach, length, width)
        answered.append(nbf[F_LISTED] > listed)
    assert answered == [True, False]
    # a grain that had no list moves: no list answers any more
    still = next(g for g in range(len(p)) if g not in set(moving.tolist()))
    note_move(still, p[still] + 0.01, p, length, width, nbl, nbf)
    cells = nbf[F_CELLS]
    query(o, p[o], r[o] + 0.01, p, gconst, length, width, cl, nbl, nbf)
    assert nbf[F_CELLS] == cells + 1


@pytest.mark.parametrize("shields, substep_rates", [(0.2, "shared"), (0.3, "two_rate"), (0.3, "multi_rate")])
def test_a_run_with_neighbour_lists_equals_one_with_cell_queries(shields, substep_rates):
    """The lists are an exact skip: the same grains in the same order, so the same run to the last bit."""
    bed = GrainBed.deposit(length=0.08, width=0.04, d50=0.005, sigma_phi=0.5, layers=2, seed=2)
    spun = Patch(bed, shields=shields, turbulence="synthetic", seed=2, substep_rates=substep_rates)
    spun.run(duration=0.02)
    runs = {}
    for on in (True, False):
        p = copy.deepcopy(spun)
        p.set_skips(neighbour_lists=on)
        runs[on] = (p, p.run(duration=0.03))
    (p1, r1), (p0, r0) = runs[True], runs[False]
    assert r1.diagnostics["grain_substeps"] > 1000                # grains moved
    assert r1.diagnostics["neighbour_queries_listed"] > 0.9 * r0.diagnostics["neighbour_queries_cells"]
    assert r0.diagnostics["neighbour_queries_listed"] == 0
    np.testing.assert_array_equal(p1.bed.positions, p0.bed.positions)
    np.testing.assert_array_equal(p1.bed.velocities, p0.bed.velocities)
    np.testing.assert_array_equal(p1.bed.state, p0.bed.state)
    np.testing.assert_array_equal(r1.flux_series, r0.flux_series)
    assert N_COUNTS == len(COUNT_NAMES)
    assert R_COLUMN == G_R
    # separating meetings with a partner that sits the sub-step out: a part of them, none under one rate
    d = r1.diagnostics
    assert d["separating_idle_partners"] <= d["separating_impacts"]
    if substep_rates == "shared":
        assert d["separating_idle_partners"] == 0
