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

import math
import time

import numpy as np
import xarray as xr
from tqdm import tqdm

from . import costs
from . import bookkeeping, forcing, layout, resting, spin
from . import integrator as kern
from ._validation import non_negative, positive
from .bed import GrainBed
from .cells import CellList
from .diagnostics import FloorWarning, PatchSizeWarning, logger, warn
from .flow import (
    FLOW_LOG_LAW,
    FLOW_UNIFORM,
    SyntheticTurbulence,
    TurbulenceRecord,
    _surface_kernel,
    _surface_update,
    changed_grains,
    exposed_grains,
    surface_grains,
)
from .feedback import FB_BINS, FB_PER_D50
from .forces import exposure_factor
from .options import (
    P_AMP,
    P_FB_DZ,
    P_FB_FLOOR,
    P_FB_TIME,
    P_FL_DT,
    P_FL_ORIGIN,
    P_FL_T0,
    P_FLOW_KIND,
    P_INV_UC,
    P_ISOLATED,
    P_NEIGHBOUR_LISTS,
    P_RETEST_ALL,
    P_USTAR,
    P_Z0,
    P_ZD,
    PhysicsOptions,
)
from .pockets import DEFAULT_CLASS_EDGES, bed_pocket_angles, pocket_angle_statistics
from .states import FIXED, FREE, REST, ROLL1, ROLL2, STATE_NAMES  # noqa: F401  (doctest)

#: Default time step (s), pending the run-time against error benchmark.
DEFAULT_DT = 1.0e-3
#: A patch shorter or narrower than this many of its largest grain gets a PatchSizeWarning.
SMALL_PATCH = 6.0
#: The datum is moved only when the crest has moved by more than this many D50.
DATUM_TOLERANCE = 0.01
_EVENT_LOG = 20000
_STATE_ORDER = tuple(STATE_NAMES[k] for k in sorted(STATE_NAMES))
# columns of the per-step series written by the kernel
_S_Q, _S_NMOV, _S_VX, _S_NFAST, _S_VFAST, _S_DRAG = range(6)
# the momentum budget's entries (PatchResult.momentum_budget) and their slots in the kernel's diagnostics
_BUDGET = {"net": layout.F_MB_NET, "isolated": layout.F_MB_ISOLATED, "contact_impulses": layout.F_MB_PRESSED,
           "contacts_dropped": layout.F_MB_START, "advance": layout.F_MB_ADVANCE, "safety_net": layout.F_MB_UNDO,
           "settling": layout.F_MB_SETTLING, "impacts_on_stationary": layout.F_MB_STATIONARY,
           "holding_partners": layout.F_MB_HOLDING, "pairs_through_supports": layout.F_MB_PAIRS,
           "stalls": layout.F_MB_STALLS}
N_SERIES = layout.N_SERIES


class Patch:
    """A doubly periodic bed patch, the flow over it, and the integrator that moves its grains.

    Parameters
    ----------
    bed : GrainBed
        The scene; the patch works on its own copy (``patch.bed``).
    shields : float
        Shields number ``tau* = u*^2 / (R g D50)`` of the flow (log law,
        PHYSICS.md §3).  0 with no ``shear_velocity``: still water, or the
        ``uniform_flow`` option.
    shear_velocity : float, optional
        ``u*`` (m/s) instead of ``shields``; give one of them.
    turbulence : None, "synthetic", TurbulenceRecord or SyntheticTurbulence
        Near-bed velocity fluctuation; ``None``: steady flow.
    amplitude : float
        ``A`` in ``U = U0(z) (1 + A f)`` (1: the record as given).
    dt : float, optional
        Time step (s); default ``DEFAULT_DT``.  Sub-steps keep every grain
        within ``substep_fraction`` of the smallest diameter per sub-step.
    seed : int
        Seed for the random parts of the forcing (the synthetic record).
    **physics_options
        Keywords of :class:`~landlab_bedload_dns.options.PhysicsOptions`.
    """

    def __init__(self, bed, shields=0.0, shear_velocity=None, turbulence=None, amplitude=1.0, dt=None,
                 seed=0, **physics_options):
        if not isinstance(bed, GrainBed):
            raise TypeError(f"bed must be a GrainBed, got {type(bed).__name__}")
        self.options = o = PhysicsOptions(**physics_options)
        shields = non_negative("shields", shields)
        scale = o.shields_scale(bed.d50)
        if shear_velocity is not None:
            u_star = non_negative("shear_velocity", shear_velocity)
            if shields > 0.0:
                raise ValueError(f"give shields or shear_velocity, not both (got shields={shields!r}, "
                                 f"shear_velocity={shear_velocity!r})")
            shields = u_star**2 / scale if o.g > 0 else math.inf
        else:
            if shields > 0.0 and o.g == 0.0:
                raise ValueError("shields needs g > 0 to give a shear velocity; give shear_velocity instead")
            u_star = math.sqrt(shields * scale)
        if u_star > 0.0 and o.uniform_flow != 0.0:
            raise ValueError(f"uniform_flow={o.uniform_flow!r} and a log-law flow (shields={shields:.4g}) exclude "
                             "each other")
        self.shields = shields
        self.shear_velocity = u_star
        self.amplitude = non_negative("amplitude", amplitude)
        self.dt = DEFAULT_DT if dt is None else positive("dt", dt)
        self.seed = int(seed)
        self.turbulence = self._check_turbulence(turbulence)
        self.bed = bed.copy()
        self.time = 0.0
        self._flow_changes = 0
        self._steps = 0                    # steps integrated over the patch's life
        self._skip_buried = True
        self._refresh_positions = self._refresh_state = None     # the bed at the last flow refresh
        d_max = float(bed.diameters.max())
        if min(bed.length, bed.width) < SMALL_PATCH * d_max:
            warn(PatchSizeWarning, f"the patch ({bed.length:.4g} x {bed.width:.4g} m) is shorter than {SMALL_PATCH:g} "
                                   f"of its largest grain ({d_max:.4g} m) in at least one direction: the grain meets "
                                   "its own periodic image's wake and neighbours")
        self._par = o.to_array()
        self._par[P_FLOW_KIND] = FLOW_LOG_LAW if u_star > 0.0 else FLOW_UNIFORM
        self._par[P_USTAR] = u_star
        self._par[P_Z0] = o.ks_over_d50 * bed.d50 / 30.0
        self._par[P_AMP] = self.amplitude if self.turbulence is not None else 0.0
        self._par[P_FB_DZ] = bed.d50 / FB_PER_D50
        self._par[P_FB_FLOOR] = o.datum_offset * bed.d50
        self._set_feedback_time()
        self._drag = np.zeros(FB_BINS)      # the moving grains' drag by height (:mod:`.feedback`)
        self._setup_arrays()
        self._setup_turbulence()

    def set_flow(self, shields=None, shear_velocity=None):
        """Change the log-law flow of a patch that has one, keeping its bed (warm start).

        Every resting grain forgets its tested forcing range and is re-tested
        on the next step; a synthetic turbulence record restarts at the new
        ``u*`` (its integral time scales with ``D50 / u*``) from a seed derived
        from the patch's seed and the number of changes, so a continued run
        stays deterministic.  A change to the same ``u*`` does nothing.

        Parameters
        ----------
        shields : float, optional
            New ``tau*`` (> 0).
        shear_velocity : float, optional
            New ``u*`` (m/s, > 0) instead of ``shields``.

        Examples
        --------
        >>> from landlab_bedload_dns import GrainBed, Patch
        >>> bed = GrainBed.deposit(length=0.04, width=0.04, d50=0.005, sigma_phi=0.5, layers=1, seed=1)
        >>> patch = Patch(bed, shields=0.02)
        >>> patch.set_flow(shields=0.03)
        >>> round(patch.shields, 6)
        0.03
        """
        if (shields is None) == (shear_velocity is None):
            raise ValueError(f"give shields or shear_velocity, exactly one (got shields={shields!r}, "
                             f"shear_velocity={shear_velocity!r})")
        if self._par[P_FLOW_KIND] != FLOW_LOG_LAW:
            raise ValueError("set_flow needs a patch built with a log-law flow (shields > 0 or shear_velocity > 0)")
        scale = self.options.shields_scale(self.bed.d50)
        if shear_velocity is not None:
            u_star = positive("shear_velocity", shear_velocity)
            shields = u_star**2 / scale
        else:
            shields = positive("shields", shields)
            u_star = math.sqrt(shields * scale)
        if u_star == self.shear_velocity:
            return
        self.shields = shields
        self.shear_velocity = u_star
        self._par[P_USTAR] = u_star
        self._set_feedback_time()
        self._flow_changes += 1
        self._update_flow(first=True)
        if isinstance(self.turbulence, SyntheticTurbulence):
            self._setup_turbulence()

    def _set_feedback_time(self):
        """Relaxation time (s) of the fluid's loss to the moving grains: ``feedback_relaxation D50 / u*``."""
        u_star = self._par[P_USTAR]
        self._par[P_FB_TIME] = self.options.feedback_relaxation * self.bed.d50 / u_star if u_star > 0.0 else 0.0

    def set_skips(self, buried=True, unchanged_resting=True, neighbour_lists=True, isolated_free=True):
        """Switch the exact work-saving skips on or off (for the skip-savings benchmark).

        Parameters
        ----------
        buried : bool
            Buried grains (top below ``z_d + z0``, where the log law is zero)
            get no forcing; off: every stationary grain is treated as exposed.
        unchanged_resting : bool
            A resting grain is re-tested only when its forcing or supports
            changed; off: every resting grain is re-tested every step.
        neighbour_lists : bool
            The moving grains' queries for their neighbours within a step
            filter a list made at its start (:mod:`.neighbours`); off: each
            is a cell query.
        isolated_free : bool
            A free grain that no grain and not the floor can reach within a
            step, nor it them, takes the step's sub-steps in one go, without
            event search (:func:`.integrator.advance_isolated`); off: it goes
            through each sub-step with the others.

        The skips are exact: switching them off changes the cost, not the
        result (to the last bit for ``neighbour_lists`` and ``isolated_free``).
        """
        self._skip_buried = bool(buried)
        self._par[P_RETEST_ALL] = 0.0 if unchanged_resting else 1.0
        self._par[P_NEIGHBOUR_LISTS] = 1.0 if neighbour_lists else 0.0
        self._par[P_ISOLATED] = 1.0 if isolated_free else 0.0
        if self._par[P_FLOW_KIND] == FLOW_LOG_LAW:
            self._update_flow(first=True)

    def save(self, path):
        """Checkpoint the patch (bed, integrator state, turbulence and its random state) to netCDF.

        Examples
        --------
        >>> import os, tempfile
        >>> from landlab_bedload_dns import GrainBed, Patch
        >>> bed = GrainBed.deposit(length=0.04, width=0.04, d50=0.005, sigma_phi=0.5, layers=1, seed=1)
        >>> patch = Patch(bed, shields=0.05, turbulence="synthetic", seed=2)
        >>> _ = patch.run(duration=0.01)
        >>> path = os.path.join(tempfile.mkdtemp(), "patch.nc")
        >>> patch.save(path)
        >>> again = Patch.load(path)
        >>> again.time == patch.time, bool((again.bed.positions == patch.bed.positions).all())
        (True, True)
        """
        from .io import save_checkpoint

        save_checkpoint(path, {"patch": self})

    @classmethod
    def load(cls, path):
        """A patch from a checkpoint written by :meth:`save`; it continues exactly as the saved one would."""
        from .io import load_checkpoint

        objects, _ = load_checkpoint(path)
        if not isinstance(objects.get("patch"), cls):
            raise ValueError(f"checkpoint {str(path)!r} holds no Patch")
        return objects["patch"]

    def _check_turbulence(self, turbulence):
        if turbulence is None:
            return None
        if self.shear_velocity == 0.0:
            raise ValueError(f"turbulence={turbulence!r} needs a flow: give shields or shear_velocity")
        if isinstance(turbulence, str):
            if turbulence != "synthetic":
                raise ValueError(f"turbulence must be None, 'synthetic' or a TurbulenceRecord, got {turbulence!r}")
            return SyntheticTurbulence(datum_offset=self.options.datum_offset,
                                       ks_over_d50=self.options.ks_over_d50)
        if isinstance(turbulence, (TurbulenceRecord, SyntheticTurbulence)):
            return turbulence
        raise ValueError(f"turbulence must be None, 'synthetic' or a TurbulenceRecord, got {turbulence!r}")

    @property
    def flow_update_steps(self):
        """Steps between refreshes of the datum and the resting grains' forcing.

        The option ``flow_update_interval`` over ``dt``, rounded, at least one.

        Examples
        --------
        >>> from landlab_bedload_dns import GrainBed, Patch
        >>> bed = GrainBed.deposit(length=0.06, width=0.06, d50=0.005, layers=1, seed=1)
        >>> Patch(bed, shields=0.05, dt=5e-4).flow_update_steps
        20
        >>> Patch(bed, shields=0.05, dt=3e-3).flow_update_steps
        3
        """
        return max(1, int(round(self.options.flow_update_interval / self.dt)))

    @property
    def datum(self):
        """Current log-law datum ``z_d`` (m); NaN without a log-law flow."""
        return float(self._par[P_ZD]) if self._par[P_FLOW_KIND] == FLOW_LOG_LAW else math.nan

    def _setup_arrays(self):
        bed = self.bed
        o = self.options
        n = bed.n_grains
        r = bed.radii
        vol = bed.volumes
        mass = o.rho_s * vol
        g = np.zeros((n, layout.N_GCONST))
        g[:, layout.G_R] = r
        g[:, layout.G_VOL] = vol
        g[:, layout.G_MASS] = mass
        g[:, layout.G_MADD] = o.added_mass_coefficient * o.rho * vol
        g[:, layout.G_INERT] = 0.4 * mass
        g[:, layout.G_FACTOR] = 1.0
        g[:, layout.G_F_LO] = np.inf
        g[:, layout.G_F_HI] = -np.inf
        g[:, [layout.G_SX, layout.G_SY, layout.G_SZ]] = np.nan     # sheltering not computed yet
        g[:, layout.G_VR_KEY] = np.nan                              # nor the flow's loss at the grain's height
        self._gconst = g
        moving = ~np.isin(bed.state, (REST, FIXED))
        z = bed.positions[:, 2]
        self._cells = CellList(bed.diameters, bed.length, bed.width, z_top=z.max() + 10 * bed.diameters.max(),
                               z_bottom=0.0)
        for i in range(n):
            self._cells.insert(bed.positions, i)
        self._moving = np.empty(n, dtype=np.int64)
        self._slot = np.full(n, -1, dtype=np.int64)
        self._nmov = np.zeros(1, dtype=np.int64)
        for i in np.nonzero(moving)[0]:
            bookkeeping.set_moving(i, True, self._moving, self._slot, self._nmov)
        # forcing starts now: every resting grain is tested once
        self._dirty = bed.state == REST
        self._dirty_list = np.zeros(n, dtype=np.int64)
        rest = np.nonzero(self._dirty)[0]
        self._dirty_list[: rest.size] = rest
        self._ndirty = np.array([rest.size], dtype=np.int64)
        self._d_min = float(bed.diameters.min())
        self._r_max = float(r.max())
        edges = DEFAULT_CLASS_EDGES
        self._fraction = np.clip(np.digitize(bed.diameters / bed.d50, edges) - 1, 0, edges.size - 2)
        # fluid forces act on exposed and moving grains only; buried grains get none
        if self._par[P_FLOW_KIND] == FLOW_LOG_LAW:
            g[:, layout.G_EXPOSED] = moving.astype(float)
            self._update_flow(first=True)
        else:
            g[:, layout.G_EXPOSED] = (exposed_grains(bed, o.datum_offset, o.ks_over_d50) | moving).astype(float)

    def _update_flow(self, first=False):
        """Datum from the current crest; exposure and sheltering of stationary grains (PHYSICS.md §3.1, §3.3)."""
        bed = self.bed
        radii = bed.radii
        top = bed.positions[:, 2] + radii
        stationary = (bed.state == REST) | (bed.state == FIXED)
        cut = self._par[P_ZD] - 4.0 * self._r_max
        candidates = stationary if first else stationary & (top > cut)
        c = self._cells
        # what changed since the last refresh: grains that moved or changed state
        changed = None
        if not first and self._refresh_positions is not None:
            changed = changed_grains(bed.positions, bed.state, self._refresh_positions, self._refresh_state)
        old = getattr(self, "_candidates", None)
        covering = None
        if changed is not None and old is not None:
            # only grains under those that changed, or whose candidacy changed (the cut follows the datum),
            # are tested again; of the changed ones only those that were or are candidates cover a top point
            again = old != candidates
            again[changed] = True
            covering = np.flatnonzero(again & (old | candidates))
        if covering is not None and covering.size < bed.n_grains // 4:
            surface = _surface_update(self._surface, covering, self._refresh_positions, bed.positions, radii,
                                      candidates, bed.length, bed.width, c.levels, c.z0, c.head, c.next)
        else:
            surface = _surface_kernel(bed.positions, radii, candidates, bed.length, bed.width, c.levels, c.z0,
                                      c.head, c.next)
        self._surface, self._candidates = surface, candidates
        z_c = float(np.mean(top[surface])) if surface.any() else 0.0
        z_d = z_c - self.options.datum_offset * bed.d50
        moved = first or abs(z_d - self._par[P_ZD]) > DATUM_TOLERANCE * bed.d50
        if moved:
            self._par[P_ZD] = z_d
        self._n_surface = int(surface.sum())
        exposed = top > self._par[P_ZD] + self._par[P_Z0]
        if not self._skip_buried:
            exposed = np.ones_like(exposed)
        # sheltering can only have changed around grains that moved or changed state since the last refresh
        near = np.ones(bed.n_grains, dtype=bool)
        if not moved and changed is not None:
            near[:] = False
            # a grain in flight then and now shelters none (``shelter_terms``)
            flying = (bed.state[changed] == FREE) & (self._refresh_state[changed] == FREE)
            forcing.shelter_neighbourhood(changed[~flying], self._refresh_positions, bed.positions, self._gconst,
                                          self._par, bed.length, bed.width, c.levels, c.z0, c.head, c.next, near)
        self._refresh_positions = bed.positions.copy()
        self._refresh_state = bed.state.copy()
        return forcing.refresh_forcing(exposed, moved, bed.positions, bed.state, self._gconst, self._par,
                                       bed.length, bed.width, c.levels, c.z0, c.head, c.next, self._dirty,
                                       self._dirty_list, self._ndirty, near)

    def _setup_turbulence(self):
        """(Re)start the forcing record at the present time."""
        self._fluct = np.zeros(2)
        self._par[P_FL_T0] = self.time
        self._par[P_FL_DT] = self.dt
        self._par[P_FL_ORIGIN] = 0.0
        if isinstance(self.turbulence, SyntheticTurbulence):
            # the record lives on its own grid (a fraction of its integral time), not on the step grid:
            # runs with different steps feel the same realisation
            h = self.turbulence.grid_step(self.shear_velocity, self.bed.d50)
            seed = self.seed if self._flow_changes == 0 else np.random.SeedSequence([self.seed, self._flow_changes])
            self.turbulence.start(self.shear_velocity, self.bed.d50, h, seed)
            self._par[P_FL_DT] = h
            n_pre = int(math.ceil(self.bed.length * self._par[P_INV_UC] / h)) + 2
            self._par[P_FL_T0] = self.time - n_pre * h
            self._fluct = self.turbulence.next(n_pre + 1)

    def _turbulence_until(self, t_end):
        """Make the turbulence grid reach ``t_end`` (s); a record too short is an error."""
        if self.turbulence is None:
            return
        lag = self.bed.length * self._par[P_INV_UC]
        if isinstance(self.turbulence, TurbulenceRecord):
            need = t_end + lag + self.dt
            if need > self.turbulence.duration:
                raise ValueError(f"turbulence record spans {self.turbulence.duration:.6g} s, too short for a run to "
                                 f"t = {t_end:.6g} s (it must reach {need:.6g} s)")
            # the grid -lag + j dt, kept from the first point a step of this run can read
            origin = max(0, int(math.floor((self.time - 2.0 * self.dt) / self.dt)))
            n = int(math.ceil((t_end + lag + self.dt) / self.dt)) + 2 - origin
            grid = -lag + self.dt * (origin + np.arange(n))
            self._par[P_FL_T0] = -lag
            self._par[P_FL_ORIGIN] = float(origin)
            self._fluct = self.turbulence.fluctuation_at(np.clip(grid + lag, 0.0, self.turbulence.duration))
            return
        h = self._par[P_FL_DT]                  # the synthetic record's own grid step
        origin = int(self._par[P_FL_ORIGIN])
        have = self._par[P_FL_T0] + (origin + self._fluct.size - 1) * h
        if have < t_end + self.dt + h:
            extra = int(math.ceil((t_end + self.dt + h - have) / h)) + 1
            self._fluct = np.concatenate([self._fluct, self.turbulence.next(extra)])
        # drop what no later step can read
        first = int(math.floor((self.time - lag - 2 * max(self.dt, h) - self._par[P_FL_T0]) / h))
        keep_from = max(0, first - origin)
        if keep_from > 0:
            self._fluct = self._fluct[keep_from:].copy()
            self._par[P_FL_ORIGIN] = float(origin + keep_from)

    def run(self, duration, spinup=0.0, record_every=None, progress=False, profile=False):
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
        profile : bool
            Time the phases of the steps (:mod:`.costs`) into
            ``PatchResult.costs``; the same run, under 1 % slower.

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
        total = n_spin + n_win
        self._turbulence_until(self.time + total * self.dt)
        counts = np.zeros(layout.N_COUNTS_ALL, dtype=np.int64)
        window_counts = None
        fdiag = np.zeros(layout.N_FDIAG)
        events = np.zeros((_EVENT_LOG, layout.N_ECOLS))
        nev = np.zeros(1, dtype=np.int64)
        n_frac = DEFAULT_CLASS_EDGES.size - 1
        series = np.zeros((total, N_SERIES + n_frac))
        update = self.flow_update_steps if self._par[P_FLOW_KIND] == FLOW_LOG_LAW else total
        records = {"time": [], "position": [], "velocity": [], "state": [], "contacts": []}
        n_surface = []
        bar = tqdm(total=total, disable=not progress, desc="patch", unit="step")
        clock = np.zeros(costs.CLOCK_SLOTS, dtype=np.int64)
        if profile:
            costs.start(clock)
        wall_start = time.perf_counter()
        work = kern.new_work(self.bed.n_grains, self._par)     # the kernel's work arrays, for every call of the run
        kernel_s = kernel_cycles = flow_s = 0.0
        done = 0
        while done < total:
            if done == n_spin:
                window_counts = counts.copy()
                window_fdiag = fdiag.copy()
            # the flow is refreshed every `update` steps of the patch's whole life, so a run split in
            # pieces refreshes where one long run would
            stops = [total - done, update - self._steps % update]
            if done < n_spin:
                stops.append(n_spin - done)
            if record_every is not None:
                stops.append(record_every - (done - n_spin) % record_every if done >= n_spin else n_spin - done)
            k = min(stops)
            t0, c0 = time.perf_counter(), costs.now()
            code, steps, grain = kern.run_steps(
                k, self.dt, self._steps, self.bed.positions, self.bed.velocities, self.bed.state, self.bed.contacts,
                self.bed.supports, self._gconst, self._par, self._fluct, self.bed.length, self.bed.width,
                self._cells.levels, self._cells.z0, self._cells.head, self._cells.next, self._cells.grain_class,
                self._moving, self._slot, self._nmov, self._dirty, self._dirty_list, self._ndirty, counts, fdiag,
                events, nev, series[done:done + k], self._fraction, self._drag, self._d_min, self._r_max, work,
                clock)
            kernel_cycles += costs.now() - c0
            kernel_s += time.perf_counter() - t0
            self._steps += steps
            self.time = self._steps * self.dt
            done += steps
            bar.update(steps)
            if code == layout.LOST:
                bar.close()
                logger.error("grain %d lost at t = %.6g s", grain, fdiag[layout.F_LOST_TIME])
                raise RuntimeError(
                    f"grain {grain} was lost at t = {fdiag[layout.F_LOST_TIME]:.6g} s near "
                    f"({fdiag[layout.F_LOST_X]:.4g}, {fdiag[layout.F_LOST_Y]:.4g}, {fdiag[layout.F_LOST_Z]:.4g}) m: "
                    "its position or velocity became non-finite")
            if code == layout.TOO_MANY_SUBSTEPS:
                bar.close()
                raise RuntimeError(
                    f"step {done} needs {grain} sub-steps (max_substeps={self.options.max_substeps}): "
                    f"dt={self.dt!r} is too large for the grain speeds; use a smaller dt")
            if self._steps % update == 0 and self._par[P_FLOW_KIND] == FLOW_LOG_LAW:
                t0 = time.perf_counter()
                self._update_flow()
                flow_s += time.perf_counter() - t0
                if done > n_spin:
                    n_surface.append(self._n_surface)
            if record_every is not None and done > n_spin and (done - n_spin) % record_every == 0:
                records["time"].append(self.time)
                records["position"].append(self.bed.positions.copy())
                records["velocity"].append(self.bed.velocities.copy())
                records["state"].append(self.bed.state.copy())
                records["contacts"].append(self.bed.contacts.copy())
        bar.close()
        costs.stop(clock)
        spent = None
        if profile:
            spent = costs.seconds(clock, kernel_cycles / kernel_s if kernel_s > 0.0 else 1.0)
            spent["flow_update"] = flow_s
            spent["other"] = max(0.0, time.perf_counter() - wall_start - kernel_s - flow_s)
        if window_counts is None:
            window_counts = np.zeros_like(counts)
            window_fdiag = np.zeros_like(fdiag)
        floor = events[: min(nev[0], _EVENT_LOG)]
        floor = floor[floor[:, 3] == FIXED]
        if counts[layout.C_FLOOR] > 0:
            where = (f"; first: grain {int(floor[0, 1])} at t = {floor[0, 0]:.6g} s near ({floor[0, 4]:.4g}, "
                     f"{floor[0, 5]:.4g}, {floor[0, 6]:.4g}) m" if floor.size else "")
            warn(FloorWarning, f"{int(counts[layout.C_FLOOR])} grains reached the floor of the patch and were fixed "
                               f"there (the mobile bed was eroded through){where}")
        tol = 1e-6 * self._d_min
        if fdiag[layout.F_MAX_OVERLAP] > tol:
            raise RuntimeError(f"grains overlapped by {fdiag[layout.F_MAX_OVERLAP]:.3g} m, more than the "
                               f"tolerance {tol:.3g} m (1e-6 of the smallest diameter)")
        f_series = None          # the record the whole patch felt (none with frozen advection)
        if self.turbulence is not None and self._par[P_INV_UC] == 0.0:
            t_steps = self.time - (n_win - np.arange(n_win)) * self.dt
            f_series = np.array([forcing.turbulence_at(t, self._fluct, self._par) for t in t_steps])
        return PatchResult(self, series[n_spin:], counts, counts - window_counts, fdiag, fdiag - window_fdiag,
                           events[: nev[0]].copy(), records, window=(self.time - n_win * self.dt, self.time),
                           n_surface=np.mean(n_surface) if n_surface else float(surface_grains(self.bed, self._cells).sum()),
                           fluctuation=f_series, costs=spent)

    def spins(self):
        """Spin (rad/s, x y z) of every grain now, an ``(n, 3)`` array.

        A rolling grain turns without slip on its contacts (``n x v / r`` on
        one, about the groove's contact line in two); a free grain keeps the
        spin it left its supports with when ``track_spin`` is on (otherwise
        none); resting and fixed grains, and every grain in ``mode="slide"``,
        have none.

        Examples
        --------
        >>> import numpy as np
        >>> from landlab_bedload_dns import GrainBed
        >>> base, top = [0.05, 0.05, 0.0025], [0.0505, 0.05, 0.0025 + np.sqrt(0.005**2 - 0.0005**2)]
        >>> patch = Patch(GrainBed.from_arrays([base, top], [0.005, 0.005], [True, False], 0.1, 0.1), drag=False)
        >>> _ = patch.run(duration=0.01)           # it rolls off the sphere towards +x: spin about +y
        >>> w = patch.spins()[1]
        >>> bool(w[1] > 0 and abs(w[0]) < 1e-12 and abs(w[2]) < 1e-12)
        True
        >>> bool(np.isclose(w[1], np.linalg.norm(patch.bed.velocities[1]) / 0.0025))
        True
        """
        out = np.zeros((self.bed.n_grains, 3))
        b = self.bed
        spin.grain_spins(b.positions, b.velocities, b.state, b.contacts, self._gconst, self._par, b.length, b.width,
                         out)
        return out

    def exposure_factors(self):
        """``(U_r / U_0)**2`` of every exposed REST grain (NaN for the others; time-mean flow)."""
        out = np.full(self.bed.n_grains, np.nan)
        if self._par[P_FLOW_KIND] != FLOW_LOG_LAW:
            return out
        g = self._gconst
        for i in np.nonzero((self.bed.state == REST) & (g[:, layout.G_EXPOSED] > 0))[0]:
            out[i] = exposure_factor(self.bed.positions[i, 2], g[i, layout.G_R], self.shear_velocity,
                                     self._par[P_ZD], self._par[P_Z0], g[i], layout.G_SHEL, int(g[i, layout.G_NSHEL]))
        return out

    def critical_shields(self):
        """Static critical Shields number of every exposed REST grain (NaN for the others).

        The steady-flow ``tau*`` at which the grain, with its present supports,
        exposure and sheltering, first fails its REST test (bisection to 1e-6
        in ``u*``); ``inf`` where it still holds at ``tau* = 10``.  The bed is
        not moved.
        """
        if self._par[P_FLOW_KIND] != FLOW_LOG_LAW:
            raise ValueError("critical_shields needs a log-law flow: build the Patch with shields > 0 or "
                             "shear_velocity > 0")
        o = self.options
        scale = o.shields_scale(self.bed.d50)
        grains = np.nonzero(self.exposed_resting() & (self._gconst[:, layout.G_EXPOSED] > 0))[0]
        u = np.empty(grains.size)
        resting.static_thresholds(grains, self.bed.positions, self.bed.state, self.bed.supports, self._gconst,
                                  self._par, self.bed.length, self.bed.width, math.sqrt(1e-4 * scale),
                                  math.sqrt(10.0 * scale), 40, u)
        out = np.full(self.bed.n_grains, np.nan)
        out[grains] = u**2 / scale
        return out

    def exposed_resting(self):
        """Mask of the REST grains the flow reaches (top above ``z_d + z0``)."""
        if self._par[P_FLOW_KIND] == FLOW_LOG_LAW:
            top = self.bed.positions[:, 2] + self.bed.radii
            return (self.bed.state == REST) & (top > self._par[P_ZD] + self._par[P_Z0])
        o = self.options
        return (self.bed.state == REST) & exposed_grains(self.bed, o.datum_offset, o.ks_over_d50)


class PatchResult:
    """What one :meth:`Patch.run` measured over its window.

    Attributes
    ----------
    flux_series : (steps,) array
        Volumetric flux per unit width ``q(t) = sum V_i v_x,i / (Lx Ly)`` (m**2/s), one
        value per step of the measurement window.
    fraction_flux_series : (steps, classes) array
        ``q(t)`` of each D/D50 size class (edges ``class_edges``).
    moving_series : (steps,) array
        Number of moving grains after each step.
    moving_drag_series : (steps,) array
        Streamwise drag the flow exerts on the moving grains per bed area
        (Pa) after each step: the momentum the moving layer takes.
    bed_shear_stress : float
        ``tau = rho u*^2`` (Pa; 0 without a log-law flow).
    shields_number, shear_velocity : float
        The flow (``tau*`` and ``u*`` in m/s; 0 in still water).
    pocket_angles, pocket_angle_diameters : arrays
        Pocket friction angle (degrees, tilt test on the evolved bed) and
        diameter (m) of each exposed resting grain at the end of the run.
    exposure_factors, exposure_diameters : arrays
        ``(U_r / U_0)**2`` (time-mean flow) and diameter (m) of each exposed
        resting grain at the end of the run.
    bed : GrainBed
        Copy of the bed at the end of the run.
    diagnostics : dict
        Counters of the whole run (collisions by type, REST re-tests,
        sub-steps, grains that reached the floor), transition counts
        ``transitions[from][to]`` by state name, the largest overlap seen (m).
    events : (k, 8) array
        The event log (time, grain, from, to, x, y, z, partner).
    costs : dict or None
        With ``run(..., profile=True)``: seconds of the whole run spent in
        each phase of the steps (``costs.PHASES``), in the flow update between
        kernel calls (``"flow_update"``) and elsewhere (``"other"``); else None.
    """

    def __init__(self, patch, series, counts, window_counts, fdiag, window_fdiag, events, records, window,
                 n_surface, fluctuation, costs=None):
        self.options = patch.options
        self.dt = patch.dt
        self.seed = patch.seed
        self.window = window
        self.shields_number = patch.shields
        self.shear_velocity = patch.shear_velocity
        self.amplitude = patch.amplitude if patch.turbulence is not None else 0.0
        self.datum = patch.datum
        self.flux_series = series[:, _S_Q].copy()
        self.moving_series = series[:, _S_NMOV].copy()
        self._vx_sum = float(series[:, _S_VX].sum())
        self._n_fast = float(series[:, _S_NFAST].sum())
        self._vx_fast = float(series[:, _S_VFAST].sum())
        self.moving_drag_series = series[:, _S_DRAG].copy()
        self.bed_shear_stress = patch.options.rho * patch.shear_velocity**2
        self.fraction_flux_series = series[:, N_SERIES:].copy()
        self.class_edges = DEFAULT_CLASS_EDGES.copy()
        self.n_surface = float(n_surface)
        self.fluctuation = fluctuation
        self.costs = costs
        self.bed = patch.bed.copy()
        names = layout.COUNT_NAMES
        trans = counts[layout.N_COUNTS:].reshape(5, 5)
        self.diagnostics = {name: int(counts[k]) for k, name in enumerate(names)}
        self.diagnostics["transitions"] = {_STATE_ORDER[a]: {_STATE_ORDER[b]: int(trans[a, b]) for b in range(5)}
                                           for a in range(5)}
        self.diagnostics["max_overlap"] = float(fdiag[layout.F_MAX_OVERLAP])
        self._budget = {name: float(window_fdiag[k]) for name, k in _BUDGET.items()}
        wt = window_counts[layout.N_COUNTS:].reshape(5, 5)
        self._entrained = int(wt[REST, ROLL1] + wt[REST, ROLL2] + wt[REST, FREE])
        self.events = events
        self.records = records
        mask = patch.exposed_resting()
        angles = bed_pocket_angles(self.bed, grains=mask)
        self.pocket_angles = angles[mask]
        self.pocket_angle_diameters = self.bed.diameters[mask]
        ef = patch.exposure_factors()
        ok = np.isfinite(ef)
        self.exposure_factors = ef[ok]
        self.exposure_diameters = self.bed.diameters[ok]

    @property
    def duration(self):
        """Length of the measurement window (s)."""
        return self.window[1] - self.window[0]

    @property
    def fraction_flux(self):
        """Window-mean flux of each size class (m**2/s)."""
        return self.fraction_flux_series.mean(axis=0)

    @property
    def mean_grain_velocity(self):
        """Mean streamwise velocity of the moving grains over the window (m/s); NaN if none moved."""
        n = self.moving_series.sum()
        return self._vx_sum / n if n > 0 else float("nan")

    @property
    def visible_grain_velocity(self):
        """Mean ``v_x`` (m/s) of the grains moving downstream faster than ``0.1 u*``: the grains an
        observer tracks as moving (Fernandez Luque & van Beek's U_p); NaN if none."""
        return self._vx_fast / self._n_fast if self._n_fast > 0 else float("nan")

    @property
    def momentum_budget(self):
        """Where the streamwise momentum the flow gave the moving grains went over the window.

        ``drag`` is the drag impulse (N s, the drag of each step's end over the
        step) and ``net`` the change of the moving grains' momentum
        ``sum (m + m_a) v_x``; the other entries are what each part of the
        steps changed, as shares of ``drag`` (negative: lost).  ``isolated``,
        ``contact_impulses``, ``contacts_dropped``, ``advance``,
        ``safety_net`` and ``settling`` are the phases of a step and add up to
        ``net`` to round-off; ``advance``
        holds the drag and, besides the events below, the constraint forces of
        grains rolling on the bed; ``impacts_on_stationary``,
        ``holding_partners`` (met as stationary grains, gaining nothing),
        ``pairs_through_supports`` (two moving grains' impulses on the
        motions their supports allow) and ``stalls`` are events within it.

        Examples
        --------
        >>> from landlab_bedload_dns import GrainBed, Patch
        >>> bed = GrainBed.deposit(length=0.06, width=0.04, d50=0.005, sigma_phi=0.5, layers=1, seed=2)
        >>> b = Patch(bed, shields=0.2).run(duration=0.02).momentum_budget
        >>> sorted(b)[:3]
        ['advance', 'contact_impulses', 'contacts_dropped']
        """
        drag = float(self.moving_drag_series.sum()) * self.bed.length * self.bed.width * self.dt
        shares = {name: value / drag if drag else float("nan") for name, value in self._budget.items()}
        return {"drag": drag, **shares}

    @property
    def moving_drag_fraction(self):
        """Window mean of the streamwise drag on the moving grains per bed area, over ``tau = rho u*^2``.

        The share of the bed shear stress the flow spends on the moving
        grains; in steady transport the fluid can spend no more than
        ``tau - tau_c`` on them (NaN without a log-law flow).
        """
        if not self.bed_shear_stress > 0.0:
            return float("nan")
        return float(self.moving_drag_series.mean() / self.bed_shear_stress)

    @property
    def moving_fraction(self):
        """Mean number of moving grains per surface grain of the bed."""
        return float(self.moving_series.mean() / self.n_surface) if self.n_surface > 0 else float("nan")

    @property
    def entrainment_rate(self):
        """Grains leaving REST per unit bed area and time over the window (1/(m**2 s))."""
        return self._entrained / (self.bed.length * self.bed.width * self.duration)

    def pocket_angle_statistics(self):
        """Pocket-angle statistics by D/D50 class (``xarray.Dataset``)."""
        return pocket_angle_statistics(self.pocket_angles, self.pocket_angle_diameters, self.bed.d50,
                                       self.class_edges)

    def exposure_statistics(self):
        """Mean exposure factor and grain count by D/D50 class (``xarray.Dataset``)."""
        rel = self.exposure_diameters / self.bed.d50
        idx = np.digitize(rel, self.class_edges) - 1
        k = self.class_edges.size - 1
        mean = np.full(k, np.nan)
        count = np.zeros(k, dtype=np.int64)
        for c in range(k):
            sel = self.exposure_factors[idx == c]
            count[c] = sel.size
            if sel.size:
                mean[c] = sel.mean()
        centre = np.sqrt(self.class_edges[:-1] * self.class_edges[1:])
        return xr.Dataset({"mean": ("size_class", mean, {"units": "1", "long_name": "mean (U_r/U_0)**2"}),
                           "count": ("size_class", count, {"units": "1", "long_name": "exposed resting grains"})},
                          coords={"size_class": ("size_class", centre, {"units": "1",
                                                                        "long_name": "class centre D/D50"})})

    @property
    def flux(self):
        """Window-mean flux per unit width (m**2/s)."""
        return float(np.mean(self.flux_series))

    @property
    def flux_stderr(self):
        """Standard error of :attr:`flux` by blocking (Flyvbjerg & Petersen 1989).

        The series is averaged in blocks of 1, 2, 4, ... steps; the standard
        error of the block means grows until blocks outlast the correlation
        time of ``q``.  The largest value over the block lengths that leave at
        least 8 blocks is returned (conservative; NaN for fewer than 8 steps).
        """
        x = np.asarray(self.flux_series, dtype=float)
        best = float("nan")
        while x.size >= 8:
            se = float(x.std(ddof=1) / np.sqrt(x.size))
            best = se if not best >= se else best
            n = x.size // 2
            x = 0.5 * (x[: 2 * n: 2] + x[1: 2 * n: 2])
        return best

    @property
    def einstein_number(self):
        """``q* = q / sqrt(R g D50**3)``."""
        o = self.options
        return self.flux / np.sqrt(o.shields_scale(self.bed.d50) * self.bed.d50**2) if o.g > 0 else float("nan")

    @property
    def einstein_stderr(self):
        """Batch-means standard error of :attr:`einstein_number`."""
        return self.einstein_number * self.flux_stderr / self.flux if self.flux != 0 else float("nan")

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
        data["moving_grains"] = ("time", self.moving_series, {"units": "1", "long_name": "number of moving grains"})
        data["moving_drag"] = ("time", self.moving_drag_series,
                               {"units": "Pa", "long_name": "streamwise drag on the moving grains per bed area"})
        if self.fluctuation is not None:
            data["fluctuation"] = ("time", self.fluctuation,
                                   {"units": "1", "long_name": "normalised near-bed velocity fluctuation f at "
                                                               "the start of each step"})
        pockets = self.pocket_angle_statistics()
        coords["size_class"] = pockets["size_class"]
        data["class_lower"] = pockets["class_lower"]
        data["class_upper"] = pockets["class_upper"]
        data["fraction_q"] = ("size_class", self.fraction_flux,
                              {"units": "m**2/s", "long_name": "window-mean bedload flux of each size class"})
        for k in ("mean", "median", "p16", "p84", "count"):
            v = pockets[k]
            data[f"pocket_angle_{k}"] = v.assign_attrs(long_name=v.attrs["long_name"] + " (exposed resting grains)")
        expo = self.exposure_statistics()
        data["exposure_factor_mean"] = expo["mean"]
        data["exposure_factor_count"] = expo["count"]
        scalars = {
            "q_mean": (self.flux, "m**2/s", "window-mean bedload flux per unit width"),
            "q_stderr": (self.flux_stderr, "m**2/s", "batch-means standard error of q_mean"),
            "einstein_number": (self.einstein_number, "1", "q* = q / sqrt(R g D50**3)"),
            "einstein_stderr": (self.einstein_stderr, "1", "standard error of q*"),
            "shields_number": (self.shields_number, "1", "tau* = u***2 / (R g D50)"),
            "shear_velocity": (self.shear_velocity, "m/s", "u*"),
            "amplitude": (self.amplitude, "1", "turbulence amplitude A"),
            "datum": (self.datum, "m", "log-law datum z_d at the end of the run"),
            "mean_grain_velocity": (self.mean_grain_velocity, "m/s", "mean streamwise velocity of moving grains"),
            "visible_grain_velocity": (self.visible_grain_velocity, "m/s",
                                       "mean streamwise velocity of grains faster than 0.1 u*"),
            "moving_fraction": (self.moving_fraction, "1", "moving grains per surface grain"),
            "moving_drag_fraction": (self.moving_drag_fraction, "1",
                                     "streamwise drag on the moving grains per bed area over the bed shear stress"),
            "entrainment_rate": (self.entrainment_rate, "1/(m**2 s)", "grains leaving rest per bed area and time"),
        }
        for k, (v, units, long_name) in scalars.items():
            data[k] = ((), float(v), {"units": units, "long_name": long_name})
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
