"""Hierarchical periodic cell lists against brute force."""

import numpy as np

from landlab_bedload_dns.cells import CellList, cell_query, touching_pairs


def random_cloud(rng, n=2000, length=12.0, width=7.0):
    d = 2.0 ** rng.uniform(-2, 2, n)                    # 0.25 to 4 x D50
    p = np.c_[rng.uniform(0, length, n), rng.uniform(0, width, n), rng.uniform(0, 6, n)]
    return p, d, length, width


def brute_neighbours(p, d, q, rad, length, width):
    dx = p[:, 0] - q[0]
    dx -= length * np.round(dx / length)
    dy = p[:, 1] - q[1]
    dy -= width * np.round(dy / width)
    dz = p[:, 2] - q[2]
    return set(np.nonzero(np.sqrt(dx * dx + dy * dy + dz * dz) < rad + 0.5 * d)[0].tolist())


def test_sphere_query_finds_every_neighbour_once():
    rng = np.random.default_rng(0)
    p, d, length, width = random_cloud(rng)
    cl = CellList.build(p, d, length, width)
    assert cl.n_levels >= 4
    out = np.empty(len(d), dtype=np.int64)
    for _ in range(300):
        q = (rng.uniform(-1, length + 1), rng.uniform(-1, width + 1), rng.uniform(-1, 7))
        rad = rng.uniform(0.05, 2.5)
        k = cell_query(cl.levels, cl.z0, cl.head, cl.next, q[0], q[1], rad, q[2] - rad, q[2] + rad, out)
        got = out[:k]
        assert len(set(got.tolist())) == k
        assert brute_neighbours(p, d, q, rad, length, width) <= set(got.tolist())


def test_touching_pairs_match_brute_force():
    rng = np.random.default_rng(1)
    p, d, length, width = random_cloud(rng, n=800, length=9.0, width=9.0)
    cl = CellList.build(p, d, length, width)
    i, j, gap = touching_pairs(p, 0.5 * d, length, width, cl.levels, cl.z0, cl.head, cl.next, 0.0)
    got = set(zip(i.tolist(), j.tolist()))
    want = set()
    for a in range(len(d)):
        dx = p[a + 1:] - p[a]
        dx[:, 0] -= length * np.round(dx[:, 0] / length)
        dx[:, 1] -= width * np.round(dx[:, 1] / width)
        g = np.linalg.norm(dx, axis=1) - 0.5 * (d[a] + d[a + 1:])
        want |= {(a, a + 1 + b) for b in np.nonzero(g <= 0)[0]}
    assert got == want
