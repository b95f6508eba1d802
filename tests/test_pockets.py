"""Pocket angles of a whole bed and their statistics."""

import numpy as np
import pytest

from landlab_bedload_dns import pocket_friction_angle
from landlab_bedload_dns.flow import exposed_grains
from landlab_bedload_dns.pockets import bed_pocket_angles, pocket_angle_statistics
from landlab_bedload_dns.states import REST


def test_bed_angles_equal_the_public_function(reference_bed):
    bed = reference_bed
    angles = bed_pocket_angles(bed)
    tested = np.isfinite(angles)
    np.testing.assert_array_equal(tested, exposed_grains(bed) & (bed.state == REST))
    rng = np.random.default_rng(0)
    for i in rng.choice(np.nonzero(tested)[0], 40, replace=False):
        sup = bed.supports[i][bed.supports[i] >= 0]
        centres = bed.positions[sup].copy()
        for axis, size in ((0, bed.length), (1, bed.width)):
            centres[:, axis] = bed.positions[i, axis] + (centres[:, axis] - bed.positions[i, axis]
                                                          + 0.5 * size) % size - 0.5 * size
        want = pocket_friction_angle(bed.positions[i], bed.diameters[i], centres, bed.diameters[sup])
        assert angles[i] == pytest.approx(want, abs=1e-9)
    # every deposited grain rests under vertical gravity, so no angle is NaN or negative
    assert np.all(angles[tested] >= 0) and np.all(angles[tested] <= 180)


def test_statistics_match_numpy_percentiles():
    rng = np.random.default_rng(2)
    d = 2.0 ** rng.normal(0, 0.5, 500)
    a = rng.uniform(5, 80, 500)
    edges = [0.5, 1.0, 2.0]
    ds = pocket_angle_statistics(a, d, 1.0, class_edges=edges)
    sel = (d >= 1.0) & (d < 2.0)
    assert int(ds["count"][1]) == sel.sum()
    assert float(ds["p16"][1]) == pytest.approx(np.percentile(a[sel], 16))
    assert float(ds["median"][1]) == pytest.approx(np.median(a[sel]))
    with pytest.raises(ValueError, match="class_edges"):
        pocket_angle_statistics(a, d, 1.0, class_edges=[2.0, 1.0])
