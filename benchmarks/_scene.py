"""The reference scene of the benchmarks (not a benchmark itself: ``bedload-dns bench`` skips ``_*.py``).

The reference bed of the issues: 40 x 20 D50 (or another size in D50), 4 layers, sigma_phi = 0.5,
D50 = 5 mm, deposited with the bed's seed; its patch runs under the synthetic turbulence record of
the same seed.
"""

from landlab_bedload_dns import GrainBed, Patch

D50 = 0.005


def reference_bed(seed, size=(40, 20)):
    """The reference bed deposited with ``seed``; ``size`` (length, width) in D50."""
    return GrainBed.deposit(length=size[0] * D50, width=size[1] * D50, d50=D50, sigma_phi=0.5, layers=4, seed=seed)


def reference_patch(seed, shields, amplitude=1.0, size=(40, 20), **options):
    """A patch of :func:`reference_bed` at ``shields`` under the synthetic record of ``seed`` scaled by
    ``amplitude``; ``options`` are :class:`~landlab_bedload_dns.options.PhysicsOptions` (and ``dt``)."""
    return Patch(reference_bed(seed, size), shields=shields, turbulence="synthetic", amplitude=amplitude, seed=seed,
                 **options)
