"""The flow over a grain bed (PHYSICS.md §3): log law, datum, sheltering, turbulence.

* **Profile** — ``U0(z) = (u*/kappa) ln((z - z_d)/z0)`` above ``z_d + z0``, else 0,
  with ``z0 = ks / 30`` and ``ks = ks_over_d50 * D50``.
* **Datum** — ``z_d = z_c - datum_offset * D50``; ``z_c`` is the mean top
  elevation of the surface grains of the bed (stationary grains whose top point
  no other stationary grain covers).  A grain is *exposed* when its top stands
  above ``z_d + z0``; a resting grain that is not exposed is *buried*.
* **Sheltering** — the velocity behind and below the tops of upstream grains is
  reduced by ``S_j(z) = 1 - (1 - s0) w clip(eta / eta_s, 0, 1) exp(-xi / lambda)``
  (§3.3); grain ``i`` feels ``min_j S_j``.  The lateral weight ``w`` is the
  part of grain ``i``'s width that lies in ``j``'s wake, the overlap of
  ``[y_i - r_i, y_i + r_i]`` and ``[y_j - r_j, y_j + r_j]`` over ``2 r_i``
  [choice]: it is §3.3's ``1 - |dy| / (r_i + r_j)`` for grains of one size, but a
  small grain no longer shades the whole width of a big one behind it (with
  §3.3's form the exposure factor of the coarsest grains fell below that of
  D50, against the paper's Fig. 10; see docs/calibration.md).  Each term is stored as the triple
  ``(top_j, eta_s D_j, a_j)`` with ``a_j = (1 - s0) w exp(-xi / lambda)``, so that
  ``S_j(z) = 1 - a_j clip((top_j - z) / (eta_s D_j), 0, 1)``.  Only grains in
  contact with the bed shelter (a grain in free flight does not), and the
  ``SHELTER_TERMS`` strongest terms of each grain are kept.
* **Turbulence** — ``U(x, z, t) = U0(z) (1 + A f(t - x/Uc))`` with ``f`` the
  normalised fluctuation of a :class:`TurbulenceRecord` or of a seeded
  :class:`SyntheticTurbulence` (Ornstein-Uhlenbeck) series.

Examples
--------
>>> from landlab_bedload_dns import GrainBed
>>> bed = GrainBed.deposit(length=0.1, width=0.05, d50=0.005, sigma_phi=0.5, layers=2, seed=3)
>>> zd = flow_datum(bed)
>>> bool(zd < bed.positions[:, 2].max())
True
>>> round(float(log_law(zd + 0.005, 0.05, zd, 0.005 / 15)), 3)
0.33
"""

import math

import numpy as np
from numba import njit
from scipy.signal import lfilter

from ._validation import finite, finite_array, non_negative, positive, positive_int
from .cells import CellList, cell_query, cell_query_upstream
from .contacts import min_image
from .states import FIXED, FREE, REST
from .unmanaged import njit_uncounted

#: von Karman's constant.
KAPPA = 0.41
#: Datum depth below the mean crest of the surface grains, in D50 [choice].
DATUM_OFFSET = 0.25
#: Nikuradse roughness in D50 [choice, calibrated against the flux: Nikuradse's ks = D, since 2026-12-18; 2
#: before]; ``z0 = ks / 30``.
KS_OVER_D50 = 1.0
#: Strongest sheltering terms kept per grain.
SHELTER_TERMS = 6
#: Codes of the flow kinds read by the kernels.
FLOW_UNIFORM, FLOW_LOG_LAW = 0, 1


# ------------------------------------------------------------------ profile
@njit(cache=True)
def profile_velocity(z, kind, u_uniform, u_star, z_d, z0):
    """Time-mean streamwise velocity at height ``z``: uniform or the log law."""
    if kind == FLOW_UNIFORM:
        return u_uniform
    h = z - z_d
    if h <= z0:
        return 0.0
    return u_star / KAPPA * math.log(h / z0)


def log_law(z, u_star, z_d, z0):
    """The log-law velocity ``U0(z)`` (m/s) at heights ``z`` (m); 0 below ``z_d + z0``."""
    z = np.asarray(z, dtype=float)
    h = np.maximum(z - z_d, z0)
    return u_star / KAPPA * np.log(h / z0)


def shear_velocity_from_shields(shields, d50, rho_s=2650.0, rho=1000.0, g=9.81):
    """``u* = sqrt(tau* R g D50)`` (m/s), ``R = rho_s / rho - 1``."""
    return math.sqrt(shields * (rho_s / rho - 1.0) * g * d50)


# ------------------------------------------------------------------ datum
@njit_uncounted
def highest_centre(positions, mask):
    """The highest centre ``z`` of the grains in ``mask`` (-inf when none): no query needs to look above it.

    Examples
    --------
    >>> highest_centre(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 3.0]]), np.array([True, False]))
    1.0
    """
    z = -math.inf
    for i in range(positions.shape[0]):
        if mask[i] and positions[i, 2] > z:
            z = positions[i, 2]
    return z


@njit_uncounted
def _is_surface(i, positions, radii, candidates, length, width, levels, z0, head, nxt, buf, z_cap):
    """Whether no other candidate grain covers the top point of candidate grain ``i``.

    ``z_cap``: the highest centre of a candidate (:func:`highest_centre`); the
    column above it holds none, and is not searched.
    """
    top = positions[i, 2] + radii[i]
    cnt = cell_query(levels, z0, head, nxt, positions[i, 0], positions[i, 1], 0.0, top, z_cap, buf)
    for q in range(cnt):
        j = buf[q]
        if j == i or not candidates[j]:
            continue
        dx = min_image(positions[j, 0] - positions[i, 0], length)
        dy = min_image(positions[j, 1] - positions[i, 1], width)
        rho2 = dx * dx + dy * dy
        rj2 = radii[j] * radii[j]
        if rho2 < rj2 and positions[j, 2] + math.sqrt(rj2 - rho2) > top:
            return False
    return True


@njit(cache=True)
def _surface_kernel(positions, radii, candidates, length, width, levels, z0, head, nxt):
    n = positions.shape[0]
    buf = np.empty(n, dtype=np.int64)
    surface = np.zeros(n, dtype=np.bool_)
    z_cap = highest_centre(positions, candidates)
    for i in range(n):
        if candidates[i]:
            surface[i] = _is_surface(i, positions, radii, candidates, length, width, levels, z0, head, nxt, buf,
                                     z_cap)
    return surface


@njit(cache=True)
def _surface_update(surface, changed, old_positions, positions, radii, candidates, length, width, levels, z0, head,
                    nxt):
    """Bring the mask of :func:`_surface_kernel` up to date where grains ``changed`` (moved or changed state).

    ``surface`` held the mask for the same candidate rule at ``old_positions``.
    A grain covers another's top point only within its own radius,
    horizontally, and below its own top, so only the grains with their top
    point so under a changed grain's old or new place (and the changed
    grains) are tested again; the result is the full kernel's, bit for bit.
    """
    n = positions.shape[0]
    buf = np.empty(n, dtype=np.int64)
    again = np.zeros(n, dtype=np.bool_)
    for q in range(changed.shape[0]):
        j = changed[q]
        again[j] = True
        rj = radii[j]
        for k in range(2):
            place = old_positions if k == 0 else positions
            z_top = place[j, 2] + rj
            # a grain whose top point j covers has its centre below j's top: the column above is not searched
            cnt = cell_query(levels, z0, head, nxt, place[j, 0], place[j, 1], rj, -1e300, z_top, buf)
            for c in range(cnt):
                i = buf[c]
                if again[i] or positions[i, 2] + radii[i] >= z_top:
                    continue
                dx = min_image(positions[i, 0] - place[j, 0], length)
                dy = min_image(positions[i, 1] - place[j, 1], width)
                if dx * dx + dy * dy < rj * rj:
                    again[i] = True
    z_cap = highest_centre(positions, candidates)
    for i in range(n):
        if again[i]:
            surface[i] = candidates[i] and _is_surface(i, positions, radii, candidates, length, width, levels, z0,
                                                       head, nxt, buf, z_cap)
    return surface


@njit(cache=True)
def changed_grains(positions, state, old_positions, old_state):
    """Indices of the grains that moved or changed state since ``old_positions``, ``old_state``.

    Examples
    --------
    >>> p = np.zeros((3, 3)); q = p.copy(); q[2, 1] = 1e-9
    >>> changed_grains(q, np.array([0, 1, 2]), p, np.array([0, 3, 2])).tolist()
    [1, 2]
    """
    n = positions.shape[0]
    out = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        if (state[i] != old_state[i] or positions[i, 0] != old_positions[i, 0]
                or positions[i, 1] != old_positions[i, 1] or positions[i, 2] != old_positions[i, 2]):
            out[k] = i
            k += 1
    return out[:k].copy()


def _stationary(bed):
    return (bed.state == REST) | (bed.state == FIXED)


def surface_grains(bed, cells=None):
    """Mask of the stationary grains whose top point no other stationary grain covers."""
    cl = cells if cells is not None else CellList.build(bed.positions, bed.diameters, bed.length, bed.width)
    return _surface_kernel(bed.positions, bed.radii, _stationary(bed), bed.length, bed.width, cl.levels,
                           cl.z0, cl.head, cl.next)


def mean_crest(bed, cells=None):
    """Mean top elevation ``z_c`` (m) of the surface grains; the floor (0) when no grain is stationary."""
    s = surface_grains(bed, cells)
    return float(np.mean(bed.positions[s, 2] + bed.radii[s])) if s.any() else 0.0


def flow_datum(bed, datum_offset=DATUM_OFFSET, cells=None):
    """Log-law datum ``z_d = z_c - datum_offset * D50`` (m)."""
    return mean_crest(bed, cells) - datum_offset * bed.d50


def exposed_grains(bed, datum_offset=DATUM_OFFSET, ks_over_d50=KS_OVER_D50):
    """Mask of grains whose top stands above ``z_d + z0``."""
    z0 = ks_over_d50 * bed.d50 / 30.0
    return bed.positions[:, 2] + bed.radii > flow_datum(bed, datum_offset) + z0


# ------------------------------------------------------------------ sheltering
@njit(cache=True)
def shelter_at(z, row, off, nterm):
    """Shelter factor ``min_j S_j(z)`` from the terms stored in ``row[off:]``."""
    worst = 0.0
    for k in range(nterm):
        b = off + 3 * k
        eta = (row[b] - z) / row[b + 1]
        if eta > 0.0:
            worst = max(worst, min(eta, 1.0) * row[b + 2])
    return 1.0 - worst


@njit(cache=True)
def shelter_terms(i, pos, radii, state, length, width, levels, cz0, head, nxt, buf, z_lo, s0, eta_s, decay,
                  reach, row, off, kmax, z_cap):
    """Write the ``kmax`` strongest sheltering terms of grain ``i`` into ``row[off:]``.

    Upstream grains ``j`` (periodic) with ``0 < x_i - x_j <= reach D_j``, lateral
    overlap ``w > 0`` and a top above ``z_lo`` (the lowest point of ``i`` the flow
    reaches) count; free-flying grains do not.  ``z_cap`` bounds the centres of
    the grains that can count (:func:`highest_centre` of those not flying).
    Returns the number written.
    """
    ri = radii[i]
    # the strip upstream: 0 < dx <= reach D_j, |dy| < r_i + r_j (the query widens by r_j)
    n = cell_query_upstream(levels, cz0, head, nxt, pos[i, 0], pos[i, 1], reach, ri, z_lo, z_cap, buf)
    count = 0
    for q in range(n):
        j = buf[q]
        if j == i or state[j] == FREE:
            continue
        rj = radii[j]
        top = pos[j, 2] + rj
        if top <= z_lo:
            continue
        dj = 2.0 * rj
        dx = min_image(pos[i, 0] - pos[j, 0], length)
        if dx <= 0.0 or dx > reach * dj:
            continue
        # the part of i's width in j's wake: 1 - |dy| / (r_i + r_j) for equal grains
        dy = abs(min_image(pos[i, 1] - pos[j, 1], width))
        w = (min(ri, dy + rj) - max(-ri, dy - rj)) / (2.0 * ri)
        if w <= 0.0:
            continue
        a = (1.0 - s0) * w * math.exp(-max(0.0, dx - ri - rj) / dj / decay)
        if count < kmax:
            k = count
            count += 1
        else:
            k = 0
            for m in range(1, kmax):
                if row[off + 3 * m + 2] < row[off + 3 * k + 2]:
                    k = m
            if row[off + 3 * k + 2] >= a:
                continue
        row[off + 3 * k] = top
        row[off + 3 * k + 1] = eta_s * dj
        row[off + 3 * k + 2] = a
    return count


def shelter_factor(bed, grain, z, s0=0.0, eta_s=0.5, decay=2.0, reach=5.0):
    """Shelter factor ``U_r / U`` of grain ``grain`` at heights ``z`` (m) (§3.3).

    Every upstream grain in contact with the bed counts (no cut to the
    strongest few).

    Examples
    --------
    A 5 mm grain touching the back of a 10 mm grain: at its centre, 0.75 D_j
    below the top of the big one, it is fully sheltered (eta > eta_s); at
    ``eta = 0.25`` the velocity is halved:

    >>> from landlab_bedload_dns import GrainBed
    >>> bed = GrainBed.from_arrays([[0.02, 0.02, 0.005], [0.0275, 0.02, 0.0025]], [0.01, 0.005],
    ...                            [True, True], 0.1, 0.05)
    >>> shelter_factor(bed, 1, [0.0025, 0.0075]).round(6).tolist()
    [0.0, 0.5]
    """
    grain = int(grain)
    if not 0 <= grain < bed.n_grains:
        raise ValueError(f"grain must be an index below {bed.n_grains}, got {grain}")
    z = np.atleast_1d(np.asarray(z, dtype=float))
    cl = CellList.build(bed.positions, bed.diameters, bed.length, bed.width)
    row = np.zeros(3 * bed.n_grains)
    buf = np.empty(bed.n_grains, dtype=np.int64)
    k = shelter_terms(grain, bed.positions, bed.radii, bed.state, bed.length, bed.width, cl.levels, cl.z0,
                      cl.head, cl.next, buf, float(z.min()), float(s0), float(eta_s), float(decay),
                      float(reach), row, 0, bed.n_grains, highest_centre(bed.positions, bed.state != FREE))
    return np.array([shelter_at(zz, row, 0, k) for zz in z])


# ------------------------------------------------------------------ turbulence
class TurbulenceRecord:
    """A near-bed streamwise velocity record ``u_m(t)`` (PHYSICS.md §3.2).

    Its normalised fluctuation ``f = (u_m - mean(u_m)) / mean(u_m)`` drives the
    flow: ``U = U0(z) (1 + A f)``.  Patch time 0 is the first sample (with
    frozen advection at ``Uc``, the sample at ``L / Uc``, so that the whole patch
    has a past); the record is resampled to the patch's time step by linear
    interpolation.

    Parameters
    ----------
    time : (n,) array
        Strictly increasing sample times (s), ``n >= 2``.
    velocity : (n,) array
        Velocity samples (m/s) with a positive mean.

    Examples
    --------
    >>> rec = TurbulenceRecord([0.0, 1.0, 2.0], [0.9, 1.1, 1.0])
    >>> rec.fluctuation_at([0.0, 0.5, 1.0]).round(3).tolist()
    [-0.1, 0.0, 0.1]
    >>> TurbulenceRecord([0.0, 2.0, 1.0], [1.0, 1.0, 1.0])
    Traceback (most recent call last):
    ...
    ValueError: time must be strictly increasing, but time[2] = 1.0 follows 2.0
    """

    def __init__(self, time, velocity):
        t = finite_array("time", time, shape=(None,))
        u = finite_array("velocity", velocity, shape=(t.size,))
        if t.size < 2:
            raise ValueError(f"time must hold at least 2 samples, got {t.size}")
        bad = np.nonzero(np.diff(t) <= 0.0)[0]
        if bad.size:
            k = int(bad[0]) + 1
            raise ValueError(f"time must be strictly increasing, but time[{k}] = {float(t[k])!r} follows {float(t[k - 1])!r}")
        mean = float(u.mean())
        if not mean > 0.0:
            raise ValueError(f"velocity must have a positive mean, got {mean!r}")
        self.time = t - t[0]
        self.velocity = u
        self.fluctuation = (u - mean) / mean

    @property
    def duration(self):
        """Length of the record (s)."""
        return float(self.time[-1])

    def fluctuation_at(self, times):
        """``f`` at patch times ``times`` (s), linearly interpolated."""
        times = np.asarray(times, dtype=float)
        if times.size and (times.min() < 0.0 or times.max() > self.duration):
            raise ValueError(f"the turbulence record spans {self.duration:.6g} s, too short for patch times "
                             f"{times.min():.6g} to {times.max():.6g} s")
        return np.interp(times, self.time, self.fluctuation)

    @classmethod
    def from_csv(cls, path, time="time", velocity="velocity"):
        """Read a record from a CSV file with a header naming its columns."""
        data = np.genfromtxt(path, delimiter=",", names=True, dtype=float)
        names = data.dtype.names or ()
        for col in (time, velocity):
            if col not in names:
                raise ValueError(f"column {col!r} is missing from {path}; it has {list(names)}")
        return cls(np.atleast_1d(data[time]), np.atleast_1d(data[velocity]))

    @classmethod
    def from_netcdf(cls, path, velocity="velocity", time="time"):
        """Read the variable ``velocity`` and its coordinate ``time`` from a netCDF file."""
        import xarray as xr

        with xr.open_dataset(path) as ds:
            if velocity not in ds:
                raise ValueError(f"variable {velocity!r} is missing from {path}; it has {list(ds.data_vars)}")
            t = ds[time].values if time in ds.variables else None
            if t is None:
                raise ValueError(f"coordinate {time!r} is missing from {path}")
            return cls(np.asarray(t, dtype=float), ds[velocity].values)


class SyntheticTurbulence:
    """Seeded Ornstein-Uhlenbeck fluctuation ``f`` (PHYSICS.md §3.2, [choice]).

    ``f`` has standard deviation ``intensity * u* / U0(z_ref)`` and integral
    time ``integral_time * D50 / u*``, with ``z_ref = z_c + D50``.  Values come
    on the patch's time-step grid by the exact OU update, so a run continued
    in pieces gives the same series as one run.

    Parameters
    ----------
    intensity : float
        ``sigma_u / u*`` at ``z_ref`` (2.0: Nezu & Nakagawa near the bed).
    integral_time : float
        Integral time in ``D50 / u*``.
    points_per_integral_time : int
        Resolution of the record's own time grid (:meth:`grid_step`); linear
        interpolation between its points keeps 99.5 % of the variance at 64.

    Examples
    --------
    >>> turb = SyntheticTurbulence()
    >>> turb.start(u_star=0.05, d50=0.005, dt=1e-3, seed=1)
    >>> f = turb.next(200000)
    >>> round(float(f.std() / turb.sigma), 1), bool(abs(f.mean()) < 0.1 * turb.sigma)
    (1.0, True)
    """

    def __init__(self, intensity=2.0, integral_time=5.0, datum_offset=DATUM_OFFSET, ks_over_d50=KS_OVER_D50,
                 points_per_integral_time=64):
        self.intensity = non_negative("intensity", intensity)
        self.integral_time = positive("integral_time", integral_time)
        self.points_per_integral_time = positive_int("points_per_integral_time", points_per_integral_time)
        self.datum_offset = finite("datum_offset", datum_offset)
        self.ks_over_d50 = positive("ks_over_d50", ks_over_d50)
        self._rng = None

    def grid_step(self, u_star, d50):
        """Spacing (s) of the record's own time grid: the integral time over ``points_per_integral_time``.

        A Patch draws the record on this grid and interpolates it at its step
        times, so the realisation does not depend on the patch's step.
        """
        return self.integral_time * d50 / u_star / self.points_per_integral_time

    def start(self, u_star, d50, dt, seed):
        """Fix the scales and seed; the first value is drawn from the stationary law."""
        z_ref = (1.0 + self.datum_offset) * d50            # above the datum
        z0 = self.ks_over_d50 * d50 / 30.0
        u_ref = u_star / KAPPA * math.log(z_ref / z0) if z_ref > z0 else 0.0
        self.sigma = self.intensity * u_star / u_ref if u_ref > 0 else 0.0
        self.tau = self.integral_time * d50 / u_star if u_star > 0 else math.inf
        self.phi = math.exp(-dt / self.tau)
        self._rng = np.random.default_rng(seed)
        self._last = self.sigma * self._rng.standard_normal()
        self._fresh = True

    def next(self, n):
        """The next ``n`` values of ``f``, one per time step."""
        if self._rng is None:
            raise RuntimeError("SyntheticTurbulence.start must be called before next")
        n = positive_int("n", n)
        noise = self.sigma * math.sqrt(1.0 - self.phi**2) * self._rng.standard_normal(n)
        if self._fresh:                     # the first value is the stationary draw itself
            noise[0] = self._last
            zi = [0.0]
            self._fresh = False
        else:
            zi = [self.phi * self._last]
        out, _ = lfilter([1.0], [1.0, -self.phi], noise, zi=zi)
        self._last = float(out[-1])
        return out
