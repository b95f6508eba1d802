"""GrainBed: the grains of a doubly periodic bed patch, as arrays.

Examples
--------
Build a small mixed bed and look at it:

>>> from landlab_bedload_dns import GrainBed
>>> bed = GrainBed.deposit(length=0.1, width=0.05, d50=0.005, sigma_phi=0.5, layers=2, seed=1)
>>> bed.n_grains > 100, bool(bed.fixed.any()), bool((bed.state[~bed.fixed] == 1).all())
(True, True, True)

A grain placed by hand in the pocket of three fixed grains rests on them:

>>> import numpy as np
>>> s = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.5, np.sqrt(0.75), 0.5]])
>>> top = s.mean(axis=0) + [0.0, 0.0, np.sqrt(2.0 / 3.0)]
>>> hand = GrainBed.from_arrays(np.vstack([s, top]), np.ones(4), [True, True, True, False],
...                             length=5.0, width=5.0)
>>> [STATE_NAMES[s] for s in hand.state]
['FIXED', 'FIXED', 'FIXED', 'REST']
"""

import numpy as np

from ._validation import finite_array, non_negative, positive
from .cells import CellList, touching_pairs
from .contacts import classify_states
from .deposition import deposit_kernel
from .sizes import GrainSizeDistribution
from .states import FIXED, MAX_SUPPORTS, REST, STATE_NAMES  # noqa: F401  (STATE_NAMES for doctests)

#: Solid fraction that converts ``layers`` (a thickness) into a volume of grains.
NOMINAL_PACKING = 0.58
#: Relative tolerance (of the grain radius) within which deposition sees a contact.
_DEPOSIT_TOL = 1e-9
_GRAVITY = (0.0, 0.0, -1.0)


class GrainBed:
    """Grains of a bed patch that is periodic in x (downstream) and y.

    Use :meth:`deposit` or :meth:`from_arrays` to make one.  Arrays are held
    as a structure of arrays, so numba kernels take them as they are.

    Attributes
    ----------
    positions : (n, 3) float array
        Centres (m); x in ``[0, length)``, y in ``[0, width)``, z up.
    diameters : (n,) float array
        Grain diameters (m).
    fixed : (n,) bool array
        Bottom-layer grains that never move.
    state : (n,) int8 array
        Grain states (:mod:`landlab_bedload_dns.states`).
    supports : (n, MAX_SUPPORTS) int array
        Indices of the grains each grain leans on, ``-1`` padded.
    length, width : float
        Periodic box (m).
    d50 : float
        Median diameter by mass (m).
    contacts : (n, 2) int array
        The grains a ROLL1 (first column) or ROLL2 (both) grain rolls on, ``-1`` padded.
    velocities : (n, 3) float array
        Grain velocities (m/s); zero for FIXED and REST grains.
    metadata : dict
        How the bed was made (seed, distribution, deposition counts).
    """

    def __init__(self, positions, diameters, fixed, supports, length, width, d50, state=None,
                 contacts=None, velocities=None, metadata=None):
        self.positions = positions
        self.diameters = diameters
        self.fixed = fixed
        self.supports = supports
        self.length = length
        self.width = width
        self.d50 = d50
        if state is None:
            state, contacts = classify_states(positions, 0.5 * diameters, supports, fixed, length, width,
                                              _GRAVITY)
        self.state = state
        n = diameters.shape[0]
        self.contacts = np.full((n, 2), -1, dtype=np.int64) if contacts is None else contacts
        self.velocities = np.zeros((n, 3)) if velocities is None else velocities
        self.metadata = dict(metadata or {})

    # ------------------------------------------------------------ builders
    @classmethod
    def from_arrays(cls, positions, diameters, fixed, length, width, *, d50=None,
                    contact_tolerance=1e-6):
        """A bed from hand-made arrays; contacts and states follow from geometry.

        Two grains touch when their gap is within ``contact_tolerance`` times
        the smaller diameter; every touching neighbour is a support (the
        ``MAX_SUPPORTS`` most upward-pointing ones are kept).  A non-fixed
        grain whose supports hold it under gravity is REST; otherwise it gets
        the state of the motion it starts (ROLL2, ROLL1 or FREE).

        Parameters
        ----------
        positions : (n, 3) array
            Grain centres (m); x and y are wrapped into the box.
        diameters : (n,) array
            Grain diameters (m), positive.
        fixed : (n,) bool array
            Grains that never move.
        length, width : float
            Periodic box (m), at least four of the largest grain.
        d50 : float, optional
            Median diameter by mass; computed from the grains when omitted.
        contact_tolerance : float
            Relative gap within which grains touch; deeper overlaps are errors.
        """
        pos = finite_array("positions", positions, shape=(None, 3)).copy()
        n = pos.shape[0]
        if n == 0:
            raise ValueError("positions must hold at least one grain, got 0")
        d = finite_array("diameters", diameters, shape=(n,))
        if np.any(d <= 0):
            raise ValueError(f"diameters must be positive, got {d.min()!r}")
        fx = np.asarray(fixed)
        if fx.shape != (n,):
            raise ValueError(f"fixed must have shape ({n},), got {fx.shape}")
        fx = fx.astype(bool)
        length, width = _box("length", length, d.max()), _box("width", width, d.max())
        tol = non_negative("contact_tolerance", contact_tolerance)
        d50 = positive("d50", d50) if d50 is not None else _mass_median(d)
        pos[:, 0] %= length
        pos[:, 1] %= width
        cl = CellList.build(pos, d, length, width)
        r = 0.5 * d
        pi, pj, gap = touching_pairs(pos, r, length, width, cl.levels, cl.z0, cl.head, cl.next, tol)
        dmin = np.minimum(d[pi], d[pj])
        bad = gap < -tol * dmin
        if bad.any():
            k = int(np.argmin(gap / dmin))
            raise ValueError(
                f"positions: grains {pi[k]} and {pj[k]} overlap by {-gap[k]:.3g} m, more than "
                f"contact_tolerance={tol} of the smaller diameter"
            )
        supports = _supports_from_pairs(pos, n, pi, pj, length, width)
        supports[fx] = -1
        return cls(pos, d, fx, supports, length, width, d50,
                   metadata={"built_by": "from_arrays", "contact_tolerance": tol})

    @classmethod
    def deposit(cls, length, width, d50=None, sigma_phi=None, layers=4, seed=0, gsd=None):
        """Deposit a bed grain by grain under gravity (PHYSICS.md §1).

        Grains drawn from the size distribution fall at random ``(x, y)`` onto
        the floor and the grains already there; they roll over one grain and in
        the groove of two until three supports hold them.  Grains that reach
        the floor form the fixed bottom layer.  Deposition stops when the
        mobile grains make ``layers`` D50 of bed at a solid fraction of
        ``NOMINAL_PACKING``.

        Parameters
        ----------
        length, width : float
            Periodic box (m), at least four of the largest grain.
        d50 : float
            Median diameter by mass (m) of the log-normal distribution.
        sigma_phi : float, optional
            Standard deviation in psi = log2(D) (default 0.5); sizes are
            truncated at +-2 sigma_phi.
        layers : float
            Mobile bed thickness in D50.
        seed : int
            Seed of the random sizes and drop positions.
        gsd : (m, 2) array, optional
            Instead of ``d50``/``sigma_phi``: rows of diameter (mm) and
            percent finer by mass, as Landlab's RiverBedDynamics takes.
        """
        if gsd is not None:
            if d50 is not None or sigma_phi is not None:
                raise ValueError("give either gsd or d50 and sigma_phi, not both")
            dist = GrainSizeDistribution.from_table(gsd)
            d50 = dist.mass_percentile(0.5)
        else:
            if d50 is None:
                raise ValueError("d50 is required when no gsd table is given")
            sigma_phi = 0.5 if sigma_phi is None else sigma_phi
            dist = GrainSizeDistribution.lognormal(d50, sigma_phi)
        d50 = positive("d50", d50)
        length, width = _box("length", length, dist.d_max), _box("width", width, dist.d_max)
        layers = positive("layers", layers)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")

        rng_sizes, rng_drops = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        area = length * width
        target = layers * d50 * area * NOMINAL_PACKING
        floor_volume = area * dist.d_max * 0.6
        n_max = int(2.0 * (target + floor_volume) / dist.mean_number_volume()) + 100
        diameters = dist.sample(n_max, rng_sizes)
        draws = rng_drops.random((4 * n_max, 2))
        height = (target + floor_volume) / (area * 0.5) + 2 * dist.d_max
        cl = CellList(diameters, length, width, z_top=height)
        positions = np.zeros((n_max, 3))
        fixed = np.zeros(n_max, dtype=bool)
        supports = np.full((n_max, MAX_SUPPORTS), -1, dtype=np.int64)
        n, retries, used = deposit_kernel(diameters, draws, length, width, target, cl.levels, cl.z0,
                                          cl.head, cl.next, cl.grain_class, positions, fixed,
                                          supports, _DEPOSIT_TOL, 1e-6)
        if n <= 0:
            raise RuntimeError(f"deposition ran out of pre-drawn grains after {-n} grains")
        state = np.where(fixed[:n], FIXED, REST).astype(np.int8)
        meta = {"built_by": "deposit", "seed": int(seed), "layers": layers, "d50": d50,
                "sigma_phi": None if gsd is not None else float(sigma_phi),
                "gsd": None if gsd is None else np.asarray(gsd, dtype=float).tolist(),
                "deposit_retries": int(retries), "deposit_draws": int(used)}
        return cls(positions[:n].copy(), diameters[:n].copy(), fixed[:n].copy(), supports[:n].copy(),
                   length, width, d50, state=state, metadata=meta)

    # ------------------------------------------------------------ views
    @property
    def n_grains(self):
        """Number of grains."""
        return self.diameters.shape[0]

    @property
    def radii(self):
        """Grain radii (m)."""
        return 0.5 * self.diameters

    @property
    def volumes(self):
        """Grain volumes (m**3)."""
        return np.pi / 6.0 * self.diameters**3

    def copy(self):
        """An independent copy of the bed."""
        return GrainBed(self.positions.copy(), self.diameters.copy(), self.fixed.copy(),
                        self.supports.copy(), self.length, self.width, self.d50,
                        state=self.state.copy(), contacts=self.contacts.copy(),
                        velocities=self.velocities.copy(), metadata=self.metadata)

    def solid_fraction(self, z_low, z_high):
        """Volume fraction of grains between the planes ``z_low`` and ``z_high``.

        Each sphere contributes the exact volume of its slice between the planes.
        """
        z_low, z_high = float(z_low), float(z_high)
        if not z_high > z_low:
            raise ValueError(f"z_high must exceed z_low, got {z_low!r} and {z_high!r}")
        r = self.radii
        a = np.clip(z_low - self.positions[:, 2], -r, r)
        b = np.clip(z_high - self.positions[:, 2], -r, r)
        # volume of a sphere slice between heights a and b about its centre
        slice_volume = np.pi * (r**2 * (b - a) - (b**3 - a**3) / 3.0)
        return float(slice_volume.sum() / (self.length * self.width * (z_high - z_low)))

    def __repr__(self):
        return (f"GrainBed(n_grains={self.n_grains}, fixed={int(self.fixed.sum())}, "
                f"length={self.length:g}, width={self.width:g}, d50={self.d50:g})")


def _box(name, value, d_max):
    v = positive(name, value)
    if v < 4.0 * d_max * (1.0 - 1e-9):
        raise ValueError(f"{name}={value!r} is smaller than 4 of the largest grain ({4.0 * d_max:.4g} m)")
    return v


def _mass_median(d):
    d_sorted = np.sort(d)
    finer = np.cumsum(d_sorted**3) / np.sum(d_sorted**3)
    return float(np.interp(0.5, finer, d_sorted))


def _supports_from_pairs(pos, n, pi, pj, length, width):
    """Supports of each grain: its touching neighbours, most upward normals first."""
    ii = np.concatenate([pi, pj])
    jj = np.concatenate([pj, pi])
    d = pos[ii] - pos[jj]
    d[:, 0] -= length * np.round(d[:, 0] / length)
    d[:, 1] -= width * np.round(d[:, 1] / width)
    nz = d[:, 2] / np.linalg.norm(d, axis=1)
    order = np.lexsort((-nz, ii))
    ii, jj = ii[order], jj[order]
    supports = np.full((n, MAX_SUPPORTS), -1, dtype=np.int64)
    start = np.searchsorted(ii, np.arange(n))
    rank = np.arange(ii.size) - start[ii]
    keep = rank < MAX_SUPPORTS
    supports[ii[keep], rank[keep]] = jj[keep]
    return supports
