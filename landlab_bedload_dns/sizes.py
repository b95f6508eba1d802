"""Grain-size distributions: log-normal in psi = log2(D), or a sieve table.

Distributions are given **by mass** (volume), as sieve analyses and
Landlab's ``RiverBedDynamics`` ``gsd`` tables are: ``d50`` is the median of
the mass distribution.  A bed is built grain by grain, so sizes are drawn
**by number**: the number density of psi is the mass density times
``2**(-3 psi)`` (a grain's volume is proportional to D**3), renormalised.
For a log-normal mass distribution with standard deviation ``sigma_phi``
this is the same log-normal shifted by ``-3 ln(2) sigma_phi**2`` in psi.

Examples
--------
>>> import numpy as np
>>> dist = GrainSizeDistribution.lognormal(d50=0.005, sigma_phi=0.5)
>>> round(dist.d_max / 0.005, 3)           # truncated at +2 sigma_phi
2.0
>>> d = np.sort(dist.sample(20000, np.random.default_rng(1)))
>>> mass_finer = np.cumsum(d**3) / np.sum(d**3)
>>> round(float(np.interp(0.5, mass_finer, d)) / 0.005, 1)   # median by mass
1.0
"""

import numpy as np

from ._validation import finite_array, non_negative, positive

_N_GRID = 4001


class GrainSizeDistribution:
    """A mass distribution of grain diameters, sampled by number.

    Parameters
    ----------
    psi : (m,) array
        Increasing grid of psi = log2(D / 1 m).
    mass_cdf : (m,) array
        Mass fraction finer than each psi, from 0 to 1, non-decreasing.
    """

    def __init__(self, psi, mass_cdf):
        self.psi = np.asarray(psi, dtype=float)
        self.mass_cdf = np.asarray(mass_cdf, dtype=float)
        dm = np.diff(self.mass_cdf)
        dpsi = np.diff(self.psi)
        # number weight of each psi interval: mass / D**3, integrated exactly
        # for a density uniform in psi within the interval
        lo, hi = self.psi[:-1], self.psi[1:]
        with np.errstate(divide="ignore", invalid="ignore"):
            mean_inv_volume = np.where(
                dpsi > 0,
                (2.0 ** (-3 * lo) - 2.0 ** (-3 * hi)) / (3 * np.log(2.0) * dpsi),
                2.0 ** (-3 * lo),
            )
        w = dm * mean_inv_volume
        self._number_cdf = np.concatenate([[0.0], np.cumsum(w)]) / w.sum()

    @classmethod
    def lognormal(cls, d50, sigma_phi=0.5, truncate=2.0):
        """Log-normal by mass in psi, truncated at ``truncate`` standard deviations."""
        d50 = positive("d50", d50)
        sigma = non_negative("sigma_phi", sigma_phi)
        mu = np.log2(d50)
        if sigma == 0.0:
            return cls(np.array([mu, mu]), np.array([0.0, 1.0]))
        psi = np.linspace(mu - truncate * sigma, mu + truncate * sigma, _N_GRID)
        z = (psi - mu) / sigma
        pdf = np.exp(-0.5 * z * z)
        cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(psi))])
        return cls(psi, cdf / cdf[-1])

    @classmethod
    def from_table(cls, gsd):
        """From rows of ``(diameter in mm, percent finer by mass)`` in any order.

        The percent finer is interpolated linearly in psi between rows, as
        Landlab's RiverBedDynamics does; it must run from 0 to 100.
        """
        table = finite_array("gsd", gsd)
        if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] < 2:
            raise ValueError(f"gsd must be rows of (diameter_mm, percent_finer), got shape {table.shape}")
        order = np.argsort(table[:, 0])
        d_mm, finer = table[order, 0], table[order, 1]
        if np.any(d_mm <= 0):
            raise ValueError(f"gsd diameters must be positive, got {d_mm.min()!r}")
        if np.any(np.diff(d_mm) == 0):
            raise ValueError("gsd diameters must be distinct")
        if np.any(np.diff(finer) < 0):
            raise ValueError(f"gsd percent finer must grow with diameter, got {finer.tolist()!r}")
        if finer[0] != 0 or finer[-1] != 100:
            raise ValueError(f"gsd percent finer must run from 0 to 100, got {finer[0]!r} to {finer[-1]!r}")
        psi = np.log2(d_mm / 1000.0)
        # fine grid so that the number CDF, exponential within each row
        # interval, is interpolated accurately
        fine = np.unique(np.concatenate([np.linspace(a, b, 200) for a, b in zip(psi[:-1], psi[1:])]))
        return cls(fine, np.interp(fine, psi, finer / 100.0))

    @property
    def d_min(self):
        """Smallest diameter (m)."""
        return float(2.0 ** self.psi[0])

    @property
    def d_max(self):
        """Largest diameter (m)."""
        return float(2.0 ** self.psi[-1])

    def mass_percentile(self, fraction):
        """Diameter (m) finer than ``fraction`` of the mass (0.5: D50)."""
        return float(2.0 ** np.interp(fraction, self.mass_cdf, self.psi))

    def number_cdf(self, diameters):
        """Fraction of grains, by number, finer than ``diameters``."""
        return np.interp(np.log2(diameters), self.psi, self._number_cdf)

    def sample(self, n, rng):
        """``n`` diameters (m) drawn by number with generator ``rng``."""
        u = rng.random(n)
        return 2.0 ** np.interp(u, self._number_cdf, self.psi)

    def mean_number_volume(self):
        """Mean grain volume (m**3) of grains drawn by number.

        Since number density is mass density over D**3, this is
        ``pi/6 / E_mass[D**-3]``.
        """
        psi_mid = 0.5 * (self.psi[1:] + self.psi[:-1]) if self.psi.size > 1 else self.psi
        dm = np.diff(self.mass_cdf)
        e_inv = np.sum(dm * 2.0 ** (-3.0 * psi_mid)) / np.sum(dm)
        return float(np.pi / 6.0 / e_inv)
