"""Patch and PatchResult: one bed scene, its run, and what it measured.

Examples
--------
A 1 mm grain released in still water lands too slowly to rebound
(Stokes number below 105) and comes to rest in the pocket below it:

>>> import numpy as np
>>> from landlab_bedload_dns import GrainBed, Patch
>>> s = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.5, np.sqrt(0.75), 0.5]]) * 0.001
>>> top = s.mean(axis=0) + [0.0, 0.0, 0.003]
>>> bed = GrainBed.from_arrays(np.vstack([s, top]), np.full(4, 0.001), [1, 1, 1, 0], 0.006, 0.006)
>>> res = Patch(bed).run(duration=0.2)
>>> [STATE_NAMES[k] for k in res.bed.state]
['FIXED', 'FIXED', 'FIXED', 'REST']
"""

import numpy as np
import xarray as xr
from tqdm import tqdm

from . import integrator as kern
from ._validation import non_negative, positive
from .bed import GrainBed
from .cells import CellList
from .flow import exposed_grains
from .options import PhysicsOptions
from .states import FIXED, FREE, REST, ROLL1, ROLL2, STATE_NAMES  # noqa: F401  (doctest)

#: Default time step (s), pending the run-time against error benchmark.
DEFAULT_DT = 1.0e-3
_EVENT_LOG = 20000
_STATE_ORDER = tuple(STATE_NAMES[k] for k in sorted(STATE_NAMES))


class Patch:
    """A doubly periodic bed patch and the integrator that moves its grains.

    Parameters
    ----------
    bed : GrainBed
        The scene; the patch works on its own copy (``patch.bed``).
    shields : float
        Shields number of the flow.  The flow model of PHYSICS.md §3 is not
        in this version: only ``0`` (still water, or the ``uniform_flow``
        option) is accepted.
    shear_velocity : float, optional
        Alternative to ``shields`` (m/s); same restriction.
    dt : float, optional
        Time step (s); default ``DEFAULT_DT``.  Sub-steps keep every grain
        within ``substep_fraction`` of the smallest diameter per sub-step.
    seed : int
        Seed for the random parts of the forcing.
    **physics_options
        Keywords of :class:`~landlab_bedload_dns.options.PhysicsOptions`.
    """

    def __init__(self, bed, shields=0.0, shear_velocity=None, turbulence=None, amplitude=1.0, dt=None,
                 seed=0, **physics_options):
        if not isinstance(bed, GrainBed):
            raise TypeError(f"bed must be a GrainBed, got {type(bed).__name__}")
        shields = non_negative("shields", shields)
        if shields > 0.0 or (shear_velocity is not None and non_negative("shear_velocity", shear_velocity) > 0):
            raise ValueError("shields > 0 needs the flow model of PHYSICS.md §3, which this version does not "
                             "have yet; use uniform_flow for a uniform stream")
        if turbulence is not None:
            raise ValueError(f"turbulence={turbulence!r} needs the flow model, which this version lacks")
        self.options = PhysicsOptions(**physics_options)
        self.dt = DEFAULT_DT if dt is None else positive("dt", dt)
        self.seed = int(seed)
        self.bed = bed.copy()
        self.time = 0.0
        self._par = self.options.to_array()
        self._setup_arrays()

    def _setup_arrays(self):
        bed = self.bed
        o = self.options
        n = bed.n_grains
        r = bed.radii
        vol = bed.volumes
        mass = o.rho_s * vol
        self._gconst = np.empty((n, kern.N_GCONST))
        self._gconst[:, kern.G_R] = r
        self._gconst[:, kern.G_VOL] = vol
        self._gconst[:, kern.G_MASS] = mass
        self._gconst[:, kern.G_MADD] = o.added_mass_coefficient * o.rho * vol
        self._gconst[:, kern.G_INERT] = 0.4 * mass
        # fluid forces act on exposed and moving grains only; buried grains get none
        moving = ~np.isin(bed.state, (REST, FIXED))
        self._gconst[:, kern.G_EXPOSED] = (exposed_grains(bed) | moving).astype(float)
        z = bed.positions[:, 2]
        self._cells = CellList(bed.diameters, bed.length, bed.width, z_top=z.max() + 10 * bed.diameters.max(),
                               z_bottom=0.0)
        for i in range(n):
            self._cells.insert(bed.positions, i)
        self._moving = np.empty(n, dtype=np.int64)
        self._slot = np.full(n, -1, dtype=np.int64)
        self._nmov = np.zeros(1, dtype=np.int64)
        for i in np.nonzero(np.isin(bed.state, (FREE, ROLL1, ROLL2)))[0]:
            kern.set_moving(i, True, self._moving, self._slot, self._nmov)
        # forcing starts now: every resting grain is tested once
        self._dirty = bed.state == REST
        self._dirty_list = np.zeros(n, dtype=np.int64)
        rest = np.nonzero(self._dirty)[0]
        self._dirty_list[: rest.size] = rest
        self._ndirty = np.array([rest.size], dtype=np.int64)
        self._d_min = float(bed.diameters.min())
        self._r_max = float(r.max())

    def run(self, duration, spinup=0.0, record_every=None, progress=False):
        """Integrate ``spinup`` then ``duration`` seconds; measure over ``duration``.

        Parameters
        ----------
        duration : float
            Length of the measurement window (s).
        spinup : float
            Time run first and left out of the statistics (s).
        record_every : int, optional
            Record positions, velocities and states every this many steps.
        progress : bool
            Show a progress bar.

        Returns
        -------
        PatchResult
        """
        duration = positive("duration", duration)
        spinup = non_negative("spinup", spinup)
        if record_every is not None:
            if int(record_every) != record_every or record_every < 1:
                raise ValueError(f"record_every must be a positive whole number, got {record_every!r}")
            record_every = int(record_every)
        n_spin = int(round(spinup / self.dt))
        n_win = max(1, int(round(duration / self.dt)))
        counts = np.zeros(kern.N_COUNTS_ALL, dtype=np.int64)
        fdiag = np.zeros(kern.N_FDIAG)
        events = np.zeros((_EVENT_LOG, kern.N_ECOLS))
        nev = np.zeros(1, dtype=np.int64)
        flux = np.zeros(n_spin + n_win)
        chunk = record_every or min(n_spin + n_win, 1000)
        records = {"time": [], "position": [], "velocity": [], "state": [], "contacts": []}
        bar = tqdm(total=n_spin + n_win, disable=not progress, desc="patch", unit="step")
        done = 0
        total = n_spin + n_win
        while done < total:
            k = min(chunk, total - done)
            code, steps, grain = kern.run_steps(
                k, self.dt, self.time, self.bed.positions, self.bed.velocities, self.bed.state, self.bed.contacts,
                self.bed.supports, self._gconst, self._par, self.bed.length, self.bed.width, self._cells.levels,
                self._cells.z0, self._cells.head, self._cells.next, self._cells.grain_class, self._moving,
                self._slot, self._nmov, self._dirty, self._dirty_list, self._ndirty, counts, fdiag, events,
                nev, flux[done:done + k], self._d_min, self._r_max)
            self.time += steps * self.dt
            done += steps
            bar.update(steps)
            if code == kern.LOST:
                bar.close()
                raise RuntimeError(
                    f"grain {grain} was lost at t = {fdiag[kern.F_LOST_TIME]:.6g} s near "
                    f"({fdiag[kern.F_LOST_X]:.4g}, {fdiag[kern.F_LOST_Y]:.4g}, {fdiag[kern.F_LOST_Z]:.4g}) m: "
                    "its position or velocity became non-finite")
            if code == kern.TOO_MANY_SUBSTEPS:
                bar.close()
                raise RuntimeError(
                    f"step {done} needs {grain} sub-steps (max_substeps={self.options.max_substeps}): "
                    f"dt={self.dt!r} is too large for the grain speeds; use a smaller dt")
            if record_every is not None and done > n_spin:
                records["time"].append(self.time)
                records["position"].append(self.bed.positions.copy())
                records["velocity"].append(self.bed.velocities.copy())
                records["state"].append(self.bed.state.copy())
                records["contacts"].append(self.bed.contacts.copy())
        bar.close()
        tol = 1e-6 * self._d_min
        if fdiag[kern.F_MAX_OVERLAP] > tol:
            raise RuntimeError(f"grains overlapped by {fdiag[kern.F_MAX_OVERLAP]:.3g} m, more than the "
                               f"tolerance {tol:.3g} m (1e-6 of the smallest diameter)")
        return PatchResult(self, flux[n_spin:], counts, fdiag, events[: nev[0]].copy(), records,
                           window=(self.time - n_win * self.dt, self.time))


class PatchResult:
    """What one :meth:`Patch.run` measured.

    Attributes
    ----------
    flux_series : (steps,) array
        Volumetric flux per unit width ``q(t) = sum V_i v_x,i / (Lx Ly)`` (m**2/s), one
        value per step of the measurement window.
    bed : GrainBed
        Copy of the bed at the end of the run.
    diagnostics : dict
        Counters (collisions by type, REST re-tests, sub-steps, grains that
        reached the floor), transition counts ``transitions[from][to]`` by
        state name, the largest overlap seen (m) and the event log.
    """

    def __init__(self, patch, flux, counts, fdiag, events, records, window):
        self.options = patch.options
        self.dt = patch.dt
        self.seed = patch.seed
        self.window = window
        self.flux_series = flux
        self.bed = patch.bed.copy()
        names = kern.COUNT_NAMES
        trans = counts[kern.N_COUNTS:].reshape(5, 5)
        self.diagnostics = {name: int(counts[k]) for k, name in enumerate(names)}
        self.diagnostics["transitions"] = {_STATE_ORDER[a]: {_STATE_ORDER[b]: int(trans[a, b]) for b in range(5)}
                                           for a in range(5)}
        self.diagnostics["max_overlap"] = float(fdiag[kern.F_MAX_OVERLAP])
        self.events = events
        self.records = records

    @property
    def flux(self):
        """Window-mean flux per unit width (m**2/s)."""
        return float(np.mean(self.flux_series))

    @property
    def flux_stderr(self):
        """Batch-means standard error of :attr:`flux` (10 batches)."""
        q = self.flux_series
        b = min(10, q.size)
        if b < 2:
            return float("nan")
        means = np.array([c.mean() for c in np.array_split(q, b)])
        return float(means.std(ddof=1) / np.sqrt(b))

    @property
    def einstein_number(self):
        """``q* = q / sqrt(R g D50**3)``."""
        o = self.options
        r = o.rho_s / o.rho - 1.0
        return self.flux / np.sqrt(r * o.g * self.bed.d50**3) if o.g > 0 else float("nan")

    def to_dataset(self):
        """The run as a self-describing ``xarray.Dataset``."""
        from . import __version__

        n_steps = self.flux_series.size
        t = self.window[0] + self.dt * np.arange(1, n_steps + 1)
        data = {"q": ("time", self.flux_series, {"units": "m**2/s",
                                                 "long_name": "bedload volume flux per unit width"})}
        coords = {"time": ("time", t, {"units": "s", "long_name": "time at the end of each step"})}
        if self.records["time"]:
            coords["record_time"] = ("record_time", np.array(self.records["time"]),
                                     {"units": "s", "long_name": "time of each record"})
            coords["xyz"] = ("xyz", np.array(["x", "y", "z"]))
            data["position"] = (("record_time", "grain", "xyz"), np.array(self.records["position"]),
                                {"units": "m", "long_name": "grain centre"})
            data["velocity"] = (("record_time", "grain", "xyz"), np.array(self.records["velocity"]),
                                {"units": "m/s", "long_name": "grain velocity"})
            data["state"] = (("record_time", "grain"), np.array(self.records["state"]).astype(np.int8),
                             {"units": "1", "long_name": "grain state",
                              "flag_values": np.arange(5, dtype=np.int8), "flag_meanings": " ".join(_STATE_ORDER)})
        data["diameter"] = ("grain", self.bed.diameters, {"units": "m", "long_name": "grain diameter"})
        attrs = {f"option_{k}": (str(v) if isinstance(v, (bool, str)) else v)
                 for k, v in self.options.as_dict().items()}
        attrs.update({"dt": self.dt, "seed": self.seed, "package_version": __version__,
                      "patch_length": self.bed.length, "patch_width": self.bed.width, "d50": self.bed.d50,
                      "title": "landlab_bedload_dns patch run"})
        for k, v in self.diagnostics.items():
            if isinstance(v, (int, float)):
                attrs[f"diag_{k}"] = v
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def to_netcdf(self, path):
        """Write :meth:`to_dataset` to a netCDF file."""
        self.to_dataset().to_netcdf(path)
