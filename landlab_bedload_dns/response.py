"""A cached response curve q*(tau*) of one bed, built from patch runs on demand.

Points sit on a fixed geometric ladder ``tau*_k = 2**(k * spacing)`` so that
nodes whose Shields numbers fall in the same rung reuse the same two runs.  A
value between rungs is interpolated linearly in ``log tau*`` (q* itself
geometrically where both ends transport, linearly otherwise); its error
estimate is the interpolated standard error of the two runs.

Examples
--------
>>> curve = ResponseCurve(spacing=0.5)
>>> curve.rungs_for([0.1, 0.11])
[-7, -6]
>>> curve.rung_shields(-7) <= 0.1 < curve.rung_shields(-6)
True
"""

import dataclasses
import math

import numpy as np

#: PatchSample fields interpolated from the curve (besides q* and its error).
CURVE_FIELDS = ("moving_fraction", "pocket_mean", "pocket_median", "pocket_p16", "pocket_p84")


def combine_samples(samples):
    """One PatchSample from runs on independent beds: means, and the standard error of the mean.

    Examples
    --------
    >>> from landlab_bedload_dns.parallel import PatchSample
    >>> runs = [PatchSample(0.1, q, 0.0, q * 10, 0.0, 0.2, 30, 29, 12, 50, 0.1, 1.0) for q in (1.0, 3.0)]
    >>> both = combine_samples(runs)
    >>> both.einstein_number, both.einstein_stderr
    (20.0, 10.0)
    """
    if len(samples) == 1:
        return samples[0]
    values = {}
    for f in dataclasses.fields(samples[0]):
        v = np.array([getattr(s, f.name) for s in samples], dtype=float)
        values[f.name] = float(np.nanmean(v)) if np.isfinite(v).any() else math.nan
    n = len(samples)
    for name, err in (("flux", "flux_stderr"), ("einstein_number", "einstein_stderr")):
        v = np.array([getattr(s, name) for s in samples])
        values[err] = float(v.std(ddof=1) / math.sqrt(n))
    values["duration"] = float(sum(s.duration for s in samples))
    values["wall_time"] = float(sum(s.wall_time for s in samples))
    return type(samples[0])(**values)


class ResponseCurve:
    """q*(tau*) and the pocket-angle statistics of one bed, rung by rung.

    Parameters
    ----------
    spacing : float
        Rung spacing in ``log2 tau*`` (0.25: rungs 19 % apart).
    """

    def __init__(self, spacing=0.25):
        if not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"curve_spacing must be positive and finite, got {spacing!r}")
        self.spacing = float(spacing)
        self.points = {}

    def copy(self):
        """A curve with the same rungs (the runs themselves are immutable and shared)."""
        new = ResponseCurve(self.spacing)
        new.points = dict(self.points)
        return new

    def rung_shields(self, k):
        """Shields number of rung ``k``."""
        return 2.0 ** (k * self.spacing)

    def _lower_rung(self, shields):
        return np.floor(np.log2(np.asarray(shields, dtype=float)) / self.spacing).astype(int)

    def rungs_for(self, shields):
        """Sorted rungs needed to interpolate at ``shields`` (positive values)."""
        lo = self._lower_rung(shields)
        return sorted(set(lo.tolist()) | set((lo + 1).tolist()))

    def missing(self, shields):
        """Rungs needed at ``shields`` that have no run yet."""
        return [k for k in self.rungs_for(shields) if k not in self.points]

    def add(self, k, samples):
        """Store the runs of rung ``k`` (a :class:`~landlab_bedload_dns.parallel.PatchSample` or a list).

        Several runs on independent beds are averaged; the rung's standard
        error is then their scatter over ``sqrt(n)``, which includes the
        bed-to-bed variation a single run's blocking error cannot see.
        """
        self.points[int(k)] = combine_samples(samples if isinstance(samples, (list, tuple)) else [samples])

    def evaluate(self, shields):
        """Interpolated values at ``shields`` (each rung needed must be present).

        Returns
        -------
        dict of arrays
            ``einstein_number``, ``einstein_stderr`` and :data:`CURVE_FIELDS`.
        """
        s = np.asarray(shields, dtype=float)
        lo = self._lower_rung(s)
        x = np.log2(s) / self.spacing - lo              # 0..1 between the rungs
        a = [self.points[k] for k in lo.tolist()]
        b = [self.points[k + 1] for k in lo.tolist()]
        qa = np.array([p.einstein_number for p in a])
        qb = np.array([p.einstein_number for p in b])
        both = (qa > 0) & (qb > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            geo = np.exp((1 - x) * np.log(np.where(both, qa, 1.0)) + x * np.log(np.where(both, qb, 1.0)))
        out = {"einstein_number": np.where(both, geo, (1 - x) * qa + x * qb)}
        out["einstein_stderr"] = ((1 - x) * np.array([p.einstein_stderr for p in a])
                                  + x * np.array([p.einstein_stderr for p in b]))
        for name in CURVE_FIELDS:
            va = np.array([getattr(p, name) for p in a])
            vb = np.array([getattr(p, name) for p in b])
            out[name] = (1 - x) * va + x * vb
        return out
