import numpy as np
import pytest

from landlab_bedload_dns import GrainBed

D50 = 0.005


@pytest.fixture(scope="session")
def reference_bed():
    """The reference bed of DESIGN.md: 40 x 20 D50, 4 layers, sigma_phi = 0.5, D50 = 5 mm."""
    return GrainBed.deposit(length=40 * D50, width=20 * D50, d50=D50, sigma_phi=0.5, layers=4, seed=1)


def periodic_gaps(positions, radii, length, width, cutoff):
    """All pair gaps closer than ``cutoff`` (brute force, periodic in x and y)."""
    from scipy.spatial import cKDTree

    p = positions.copy()
    p[:, 2] -= p[:, 2].min()
    tree = cKDTree(p, boxsize=[length, width, 1e6])
    pairs = tree.query_pairs(cutoff, output_type="ndarray")
    i, j = pairs.T
    d = positions[i] - positions[j]
    d[:, 0] -= length * np.round(d[:, 0] / length)
    d[:, 1] -= width * np.round(d[:, 1] / width)
    return i, j, np.linalg.norm(d, axis=1) - radii[i] - radii[j]


def pocket_scene(d_over_k, k=1.0):
    """A grain of diameter D = d_over_k * K on three touching spheres of diameter K.

    Returns (centre, D, support centres, support diameters) from plane geometry.
    """
    d = d_over_k * k
    supports = np.array([[0.0, 0.0, 0.0], [k, 0.0, 0.0], [0.5 * k, np.sqrt(0.75) * k, 0.0]])
    centroid = supports.mean(axis=0)
    h = np.sqrt((0.5 * (d + k)) ** 2 - k**2 / 3.0)
    return centroid + [0.0, 0.0, h], d, supports, np.full(3, k)
