"""GrainBed: hand-made scenes, deposition, bad input."""

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import nnls

from landlab_bedload_dns import GrainBed
from landlab_bedload_dns.flow import mean_crest
from landlab_bedload_dns.states import FIXED, FREE, REST, ROLL1, ROLL2

from .conftest import D50, periodic_gaps, pocket_scene


def test_from_arrays_infers_states():
    c, d, s, sd = pocket_scene(1.0)
    s = s + [1.0, 1.0, 0.5]
    c = c + [1.0, 1.0, 0.5]
    pos = np.vstack([s, c])
    bed = GrainBed.from_arrays(pos, np.ones(4), [1, 1, 1, 0], length=6.0, width=6.0)
    assert list(bed.state) == [FIXED, FIXED, FIXED, REST]
    assert sorted(bed.supports[3][bed.supports[3] >= 0]) == [0, 1, 2]
    # on top of a single fixed grain, just off its apex: ROLL1
    one = GrainBed.from_arrays([[1, 1, 0.5], [1.001, 1, 0.5 + np.sqrt(1 - 1e-6)]], [1, 1], [1, 0], 6.0, 6.0)
    assert one.state[1] == ROLL1
    # in the groove of two: ROLL2; far from everything: FREE
    y = 0.1
    pos = [[1, 1, 0.5], [2, 1, 0.5], [1.5, 1 + y, 0.5 + np.sqrt(0.75 - y * y)], [4, 4, 3]]
    two = GrainBed.from_arrays(pos, [1, 1, 1, 1], [1, 1, 0, 0], 6.0, 6.0)
    assert list(two.state[2:]) == [ROLL2, FREE]


def test_from_arrays_contacts_across_periodic_edge():
    c, d, s, sd = pocket_scene(1.0)
    pos = np.vstack([s, c]) + [-0.2, -0.2, 0.5]     # straddles x = 0 and y = 0
    bed = GrainBed.from_arrays(pos, np.ones(4), [1, 1, 1, 0], length=6.0, width=6.0)
    assert bed.state[3] == REST
    assert np.all((bed.positions[:, :2] >= 0) & (bed.positions[:, :2] < 6.0))


def test_from_arrays_rejects_overlap_and_bad_shapes():
    with pytest.raises(ValueError, match="overlap"):
        GrainBed.from_arrays([[1, 1, 1], [1.5, 1, 1]], [1, 1], [0, 0], 6.0, 6.0)
    with pytest.raises(ValueError, match="positions"):
        GrainBed.from_arrays([[1, 1]], [1], [0], 6.0, 6.0)
    with pytest.raises(ValueError, match="diameters"):
        GrainBed.from_arrays([[1, 1, 1]], [1, 2], [0], 6.0, 6.0)
    with pytest.raises(ValueError, match="positions"):
        GrainBed.from_arrays([[1, np.nan, 1]], [1], [0], 6.0, 6.0)
    with pytest.raises(ValueError, match="fixed"):
        GrainBed.from_arrays([[1, 1, 1]], [1], [0, 1], 6.0, 6.0)
    with pytest.raises(ValueError, match="width"):
        GrainBed.from_arrays([[1, 1, 1]], [1], [0], 6.0, 3.0)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(length=0.2, width=0.1, d50=-0.005), "d50"),
        (dict(length=0.2, width=0.1, d50=float("nan")), "d50"),
        (dict(length=0.0, width=0.1, d50=0.005), "length"),
        (dict(length=0.2, width=0.015, d50=0.005), "width"),
        (dict(length=0.2, width=0.1, d50=0.005, sigma_phi=-0.1), "sigma_phi"),
        (dict(length=0.2, width=0.1, d50=0.005, layers=0), "layers"),
        (dict(length=0.2, width=0.1, d50=0.005, seed=-1), "seed"),
        (dict(length=0.2, width=0.1), "d50"),
        (dict(length=0.2, width=0.1, gsd=[[8, 0], [4, 100]]), "gsd"),
        (dict(length=0.2, width=0.1, gsd=[[8, 100], [4, 10]]), "gsd"),
        (dict(length=0.2, width=0.1, gsd=[[8, 100], [4, 0]], d50=0.005), "gsd"),
    ],
)
def test_deposit_bad_input_names_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        GrainBed.deposit(**kwargs)


def test_deposited_bed_has_no_overlap(reference_bed):
    bed = reference_bed
    i, j, gap = periodic_gaps(bed.positions, bed.radii, bed.length, bed.width, bed.diameters.max())
    rel = gap / np.minimum(bed.diameters[i], bed.diameters[j])
    assert rel.min() > -1e-6


def test_deposited_grains_rest_on_three_touching_supports(reference_bed):
    bed = reference_bed
    mobile = np.nonzero(~bed.fixed)[0]
    assert np.all(bed.state[mobile] == REST)
    assert np.all(bed.state[bed.fixed] == FIXED)
    # fixed grains sit on the floor; mobile grains above it
    np.testing.assert_allclose(bed.positions[bed.fixed, 2], bed.radii[bed.fixed], rtol=1e-12)
    assert np.all(bed.positions[mobile, 2] - bed.radii[mobile] > 0)
    for i in mobile:
        sup = bed.supports[i][bed.supports[i] >= 0]
        assert sup.size >= 3
        d = bed.positions[i] - bed.positions[sup]
        d[:, 0] -= bed.length * np.round(d[:, 0] / bed.length)
        d[:, 1] -= bed.width * np.round(d[:, 1] / bed.width)
        dist = np.linalg.norm(d, axis=1)
        np.testing.assert_allclose(dist, bed.radii[i] + bed.radii[sup], rtol=1e-6)
        # independent REST test: non-negative normal forces balance the weight
        forces, residual = nnls((d / dist[:, None]).T, np.array([0.0, 0.0, 1.0]))
        assert residual < 1e-8


def test_deposited_solid_fraction(reference_bed):
    bed = reference_bed
    z_low = np.mean(bed.positions[bed.fixed, 2] + bed.radii[bed.fixed])
    z_high = mean_crest(bed) - 1.5 * bed.d50
    phi = bed.solid_fraction(z_low, z_high)
    print(f"solid fraction between {z_low:.4f} and {z_high:.4f} m: {phi:.3f}")
    assert 0.50 <= phi <= 0.64


def test_solid_fraction_of_one_sphere_is_exact():
    bed = GrainBed.from_arrays([[2.0, 2.0, 1.0]], [2.0], [True], 8.0, 8.0)
    assert bed.solid_fraction(0.0, 2.0) == pytest.approx(4 / 3 * np.pi / (64 * 2))
    # a cap of height 0.5 of a unit sphere: pi h^2 (3 - h) / 3
    assert bed.solid_fraction(1.5, 2.5) == pytest.approx(np.pi * 0.25 * 2.5 / 3 / 64)


def truncated_number_cdf(sigma):
    """Number distribution of psi for a log-normal mass distribution truncated at +-2 sigma.

    Number density = mass density * 2**(-3 psi): a normal of the same sigma whose mean
    moves by -3 ln(2) sigma**2, with the bounds where they were.
    """
    mu = np.log2(D50)
    loc = mu - 3 * np.log(2) * sigma**2
    a, b = (mu - 2 * sigma - loc) / sigma, (mu + 2 * sigma - loc) / sigma
    return stats.truncnorm(a, b, loc=loc, scale=sigma).cdf


def test_deposited_sizes_follow_the_distribution(reference_bed):
    psi = np.log2(reference_bed.diameters)
    result = stats.kstest(psi, truncated_number_cdf(0.5))
    assert result.pvalue > 0.01, result


def test_deposited_mass_median_is_d50(reference_bed):
    d = np.sort(reference_bed.diameters)
    finer = np.cumsum(d**3) / np.sum(d**3)
    # sampling error of a median of ~6000 grains by mass: a few percent
    assert np.interp(0.5, finer, d) == pytest.approx(D50, rel=0.04)


def test_deposit_from_gsd_table():
    gsd = [[16.0, 100.0], [8.0, 60.0], [4.0, 0.0]]  # mm, percent finer by mass
    bed = GrainBed.deposit(length=0.1, width=0.07, gsd=gsd, layers=2, seed=4)
    psi = np.log2(bed.diameters * 1000.0)
    # mass uniform in psi within each row interval, so number density ~ 2**(-3 psi) there
    lo, mid, hi = 2.0, 3.0, 4.0
    w1 = 0.6 * (2**(-3 * lo) - 2**(-3 * mid))
    w2 = 0.4 * (2**(-3 * mid) - 2**(-3 * hi))

    def cdf(x):
        x = np.clip(x, lo, hi)
        part1 = 0.6 * (2**(-3 * lo) - 2**(-3 * np.minimum(x, mid)))
        part2 = 0.4 * (2**(-3 * mid) - 2**(-3 * np.maximum(x, mid)))
        return (part1 + np.where(x > mid, part2, 0.0)) / (w1 + w2)

    assert stats.kstest(psi, cdf).pvalue > 0.01


def test_gsd_d50_is_interpolated_in_psi():
    gsd = [[16.0, 100.0], [8.0, 60.0], [4.0, 0.0]]
    bed = GrainBed.deposit(length=0.1, width=0.07, gsd=gsd, layers=1, seed=4)
    # 50 % finer lies 50/60 of the way from 4 mm to 8 mm in psi
    assert bed.d50 == pytest.approx(2 ** (2 + 50 / 60) / 1000, rel=1e-6)


def test_deposit_is_reproducible():
    kw = dict(length=0.1, width=0.05, d50=0.005, sigma_phi=0.5, layers=2)
    a = GrainBed.deposit(seed=7, **kw)
    b = GrainBed.deposit(seed=7, **kw)
    c = GrainBed.deposit(seed=8, **kw)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.supports, b.supports)
    assert a.n_grains != c.n_grains or not np.array_equal(a.positions, c.positions)


def test_uniform_bed_deposits():
    bed = GrainBed.deposit(length=0.1, width=0.05, d50=0.005, sigma_phi=0.0, layers=2, seed=2)
    np.testing.assert_allclose(bed.diameters, 0.005, rtol=1e-12)
    assert np.all(bed.state[~bed.fixed] == REST)
