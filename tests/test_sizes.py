import numpy as np
import pytest

from landlab_bedload_dns.sizes import GrainSizeDistribution


def test_lognormal_bounds_and_percentiles():
    dist = GrainSizeDistribution.lognormal(0.004, 0.75)
    assert dist.d_min == pytest.approx(0.004 * 2**-1.5)
    assert dist.d_max == pytest.approx(0.004 * 2**1.5)
    assert dist.mass_percentile(0.5) == pytest.approx(0.004, rel=1e-6)
    # 84th percentile of a normal in psi (truncated at 2 sigma: renormalised)
    from scipy import stats
    tn = stats.truncnorm(-2, 2)
    assert np.log2(dist.mass_percentile(0.84) / 0.004) / 0.75 == pytest.approx(tn.ppf(0.84), abs=1e-3)


def test_mean_number_volume_matches_samples():
    dist = GrainSizeDistribution.lognormal(0.005, 0.5)
    d = dist.sample(200000, np.random.default_rng(0))
    v = np.pi / 6 * d**3
    assert dist.mean_number_volume() == pytest.approx(v.mean(), rel=3 * v.std() / v.mean() / np.sqrt(v.size) + 1e-3)


@pytest.mark.parametrize("gsd", [[[4, 0]], [[4, 0], [4, 100]], [[-1, 0], [4, 100]], [[2, 5], [4, 100]]])
def test_bad_tables(gsd):
    with pytest.raises(ValueError, match="gsd"):
        GrainSizeDistribution.from_table(gsd)
