"""Hierarchical periodic cell lists against brute force."""

import numpy as np

from landlab_bedload_dns.cells import CellList, cell_query, cell_query_box, cell_query_upstream, touching_pairs


def random_cloud(rng, n=2000, length=12.0, width=7.0):
    d = 2.0 ** rng.uniform(-2, 2, n)                    # 0.25 to 4 x D50
    p = np.c_[rng.uniform(0, length, n), rng.uniform(0, width, n), rng.uniform(0, 6, n)]
    return p, d, length, width


def periodic_distance(p, q, length, width):
    """Distances from ``q`` to the points ``p``, nearest image in x and y."""
    dx = p[:, 0] - q[0]
    dx -= length * np.round(dx / length)
    dy = p[:, 1] - q[1]
    dy -= width * np.round(dy / width)
    dz = p[:, 2] - q[2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


def brute_neighbours(p, d, q, rad, length, width):
    return set(np.nonzero(periodic_distance(p, q, length, width) < rad + 0.5 * d)[0].tolist())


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


def test_upstream_strip_finds_every_grain_in_reach_in_box_order():
    """cell_query_upstream: every grain j with 0 < x - x_j <= reach D_j (periodic), |y - y_j| <= half_y + r_j
    and its centre in the z range widened by r_j, listed in the order of the longer box query."""
    rng = np.random.default_rng(2)
    p, d, length, width = random_cloud(rng, n=1500, length=40.0, width=9.0)
    cl = CellList.build(p, d, length, width)
    out = np.empty(len(d), dtype=np.int64)
    box = np.empty(len(d), dtype=np.int64)
    reach = 2.0
    ext = reach * d.max()                                   # the one strip long enough for every class
    for _ in range(200):
        x, y = rng.uniform(0, length), rng.uniform(0, width)
        half_y = rng.uniform(0.1, 2.0)
        zlo, zhi = rng.uniform(-1, 4), rng.uniform(3, 8)
        k = cell_query_upstream(cl.levels, cl.z0, cl.head, cl.next, x, y, reach, half_y, zlo, zhi, out)
        got = out[:k].tolist()
        assert len(set(got)) == k
        dx = x - p[:, 0]
        dx -= length * np.floor(dx / length)                # upstream distance in [0, length)
        dy = p[:, 1] - y
        dy -= width * np.round(dy / width)
        r = 0.5 * d
        want = (dx > 0) & (dx <= reach * d) & (np.abs(dy) <= half_y + r) & (p[:, 2] >= zlo - r) & (p[:, 2] <= zhi + r)
        assert set(np.nonzero(want)[0].tolist()) <= set(got)
        n = cell_query_box(cl.levels, cl.z0, cl.head, cl.next, x - 0.5 * ext, y, 0.5 * ext, half_y, zlo, zhi, box)
        longer = box[:n].tolist()
        assert set(got) <= set(longer)
        assert [j for j in longer if j in set(got)] == got   # the same relative order
