"""BedloadDNS: grain-scale bedload patches at the nodes of a Landlab grid.

Each core node owns a small doubly periodic bed patch (PHYSICS.md) built from
its D50 and the bed's sigma_phi.  At every step the node's bed shear stress
``tau = rho g h S`` (depth ``h``, water-surface or topographic slope ``S``)
sets the patch's Shields number; the patch runs ``sample_duration`` seconds of
grain motion (continuing from where its last run ended) and its window-mean
flux, pointed down the slope, goes onto the grid.  Nodes that are dry or far
below the bed's threshold are not run; with ``strategy="response-curve"``
nodes read a cached q*(tau*) of their bed instead of running their own patch.
On links the flux is the mean of the two end nodes' vectors; a link from an
open boundary node takes its core node's vector (an inlet feeds sediment at
the rate its first core node carries, an outlet passes what arrives), and
closed boundaries pass nothing, so the Exner update conserves volume.

Examples
--------
>>> import numpy as np
>>> from landlab import RasterModelGrid
>>> grid = RasterModelGrid((3, 4), xy_spacing=10.0)
>>> z = grid.add_field("topographic__elevation", -0.01 * grid.x_of_node, at="node")
>>> h = grid.add_zeros("surface_water__depth", at="node")
>>> bedload = BedloadDNS(grid, patch_length=12, patch_width=8, layers=1, sample_duration=0.01)
>>> bedload.run_one_step(3600.0)
>>> bedload.report["dry"], float(grid.at_node["bedload_sediment__unit_volume_flux_magnitude"].max())
(2, 0.0)
"""

import dataclasses
import math

import numpy as np
from landlab import Component, FieldError
from landlab.grid.base import ModelGrid

from ._validation import non_negative, one_of, positive, positive_int
from .diagnostics import PatchSizeWarning, warn
from .flow import SyntheticTurbulence, TurbulenceRecord
from .grid_vectors import link_flux_from_node_vectors, node_gradient_vectors
from .options import PhysicsOptions
from .parallel import PatchSample, PatchSpec, PatchTask, run_tasks
from .patch import SMALL_PATCH
from .pockets import bed_pocket_angles
from .response import ResponseCurve

STRATEGIES = ("direct", "response-curve")
#: Percentile of the static critical Shields numbers of a fresh bed's exposed
#: grains that stands for "the bed's threshold" in the skip rule.
THRESHOLD_PERCENTILE = 10.0

_POCKET_FIELDS = {
    "mean": "pocket_mean", "median": "pocket_median", "p16": "pocket_p16", "p84": "pocket_p84",
}


class BedloadFieldError(FieldError, TypeError):
    """An input field missing, at the wrong grid element, or of the wrong dtype.

    A Landlab ``FieldError`` (so code catching Landlab's errors catches it) and
    a ``TypeError``.
    """


def _field(intent, doc, units, at="node", optional=False):
    return {"dtype": float, "intent": intent, "optional": optional, "units": units, "mapping": at, "doc": doc}


def _out(doc, units, at="node"):
    return _field("out", doc, units, at)


def _seed(*words):
    """A non-negative int seed from whole numbers (via numpy's SeedSequence)."""
    return int(np.random.SeedSequence([int(w) % 2**63 for w in words]).generate_state(1, np.uint64)[0] >> 1)


class BedloadDNS(Component):
    """Bedload flux and pocket friction angles from grain-scale patches at grid nodes.

    Parameters
    ----------
    grid : RasterModelGrid or HexModelGrid
        Holds ``topographic__elevation`` and ``surface_water__depth`` at
        nodes; optionally ``water_surface__gradient`` at links (else the
        topographic gradient gives the slope) and
        ``channel_bottom_sediment_grain__d50_diameter`` at nodes (else ``d50``).
    d50 : float
        Median grain size by mass (m) where the grid has no D50 field.
    sigma_phi : float
        Spread of ``psi = log2 D`` of every bed.
    patch_length, patch_width, layers : float
        Patch size and mobile-bed thickness, in D50.
    sample_duration : float
        Simulated seconds of grain motion per step and node (the window mean
        is the node's flux for the whole step ``dt``).
    spinup : float
        Seconds a new patch runs before its first window (1.5: the reference
        bed takes about 1.25 s from its deposition to steady transport at
        tau* = 0.1, docs/validation.md; 0.2 until 2026-12-18).
    turbulence : None, "synthetic" or TurbulenceRecord
        Near-bed velocity fluctuations (PHYSICS.md §3.2).
    amplitude : float
        Fluctuation amplitude ``A``.
    strategy : {"direct", "response-curve"}
        ``"direct"``: every node runs its own persistent patch.
        ``"response-curve"``: nodes read q*(tau*) interpolated from runs on a
        ladder of Shields numbers (``curve_spacing`` in ``log2 tau*``), one
        curve per bed (D50 within ``d50_tolerance``), built when first needed.
    curve_spacing, curve_duration, d50_tolerance : float
        The response curve's rung spacing, run length (s; default
        ``sample_duration``) and the relative D50 difference within which
        nodes share a bed.
    curve_beds : int
        Independent beds run per rung; their mean is the rung's q* and their
        scatter its standard error (bed-to-bed variation included).
    min_depth : float, optional
        Nodes with less water (m) are dry; default one D50.
    skip_below : "auto" or float
        Nodes with ``tau*`` below this are not run (zero flux).  ``"auto"``:
        half the 10th percentile of a fresh bed's static critical Shields
        numbers, divided by ``(1 + 3 A sigma_f)**2`` for fluctuations of
        standard deviation ``sigma_f``; 0 runs every wet node.
    executor : None, concurrent.futures.Executor or dask.distributed.Client
        Where patches run; results are identical to in-process ones.
    batch_size : int, optional
        Patches per submitted task.
    seed : int
        Seeds every bed and turbulence record (per node, per rung).
    dt_patch : float, optional
        Grain-integrator time step (s); the Patch default otherwise.
    progress : bool
        Show a progress bar over each step's patch runs.
    reuse_steady : bool
        Reuse a node's last result without a run when the flow is steady, its
        tau* unchanged and nothing moved at the end of its last run (exact);
        False runs it anyway (for the skip-savings benchmark).
    **physics_options
        Keywords of :class:`~landlab_bedload_dns.options.PhysicsOptions`
        (``rho``, ``rho_s`` and ``g`` also set ``tau = rho g h S``).

    References
    ----------
    **Required Software Citation(s) Specific to this Component**

    Schmeeckle, M. W., Nelson, J. M. (2003). Direct numerical simulation of
    bedload transport using a local, dynamic boundary condition.
    Sedimentology 50(2), 279-301. https://doi.org/10.1046/j.1365-3091.2003.00555.x
    """

    _name = "BedloadDNS"

    _unit_agnostic = False

    _cite_as = """@article{schmeeckle2003direct,
    author = {Schmeeckle, Mark W. and Nelson, Jonathan M.},
    title = {Direct numerical simulation of bedload transport using a local, dynamic boundary condition},
    journal = {Sedimentology},
    volume = {50},
    number = {2},
    pages = {279--301},
    year = {2003},
    doi = {10.1046/j.1365-3091.2003.00555.x}
    }"""

    _info = {
        # docs of fields Landlab's components already have, word for word
        "topographic__elevation": _field("in", "Land surface topographic elevation", "m"),
        "surface_water__depth": _field("in", "Depth of water on the surface", "m"),
        "water_surface__gradient": _field("in", "Downstream gradient of the water surface.", "-", at="link",
                                          optional=True),
        "channel_bottom_sediment_grain__d50_diameter": _field("in", "soil grain size average in stream segment",
                                                              "m", optional=True),
        "bedload_sediment__unit_volume_flux": _out(
            "Bedload volume flux per unit width along each link, positive from tail to head node "
            "(grid.calc_flux_div_at_node of it is the bed's volume loss rate)", "m**2/s", at="link"),
        "bedload_sediment__unit_volume_flux_magnitude": _out(
            "Magnitude of the bedload volume flux per unit width, window mean of the node's patch", "m**2/s"),
        "bedload_sediment__einstein_number": _out(
            "Einstein number of the bedload flux along the slope (positive downslope), q / sqrt(R g D50**3)", "-"),
        "bed_surface__shear_stress": _out("Bed shear stress rho g h S", "Pa"),
        "bed_surface__shields_number": _out("Shields number of the bed shear stress, tau / ((rho_s - rho) g D50)", "-"),
        "bed_surface_grain__pocket_friction_angle_mean": _out(
            "Mean pocket friction angle of the exposed resting grains (tilt test downstream)", "deg"),
        "bed_surface_grain__pocket_friction_angle_median": _out(
            "Median pocket friction angle of the exposed resting grains (tilt test downstream)", "deg"),
        "bed_surface_grain__pocket_friction_angle_p16": _out(
            "16th percentile of the pocket friction angles of the exposed resting grains", "deg"),
        "bed_surface_grain__pocket_friction_angle_p84": _out(
            "84th percentile of the pocket friction angles of the exposed resting grains", "deg"),
        "bedload_sediment__moving_grain_fraction": _out(
            "Moving grains per bed-surface grain of the node's patch, window mean", "-"),
    }

    def __init__(self, grid, *, d50=0.005, sigma_phi=0.5, patch_length=40.0, patch_width=20.0, layers=4.0,
                 sample_duration=0.5, spinup=1.5, turbulence="synthetic", amplitude=1.0, strategy="direct",
                 curve_spacing=0.25, curve_duration=None, curve_beds=4, d50_tolerance=0.05, min_depth=None,
                 skip_below="auto",
                 executor=None, batch_size=None, seed=0, dt_patch=None, progress=False, reuse_steady=True,
                 **physics_options):
        if not isinstance(grid, ModelGrid):
            raise TypeError(f"BedloadDNS needs a two-dimensional Landlab grid with cells (RasterModelGrid, "
                            f"HexModelGrid), got {type(grid).__name__}")
        try:
            super().__init__(grid)
        except FieldError as err:
            raise BedloadFieldError(str(err)) from None
        self._check_input_fields()
        self._d50 = positive("d50", d50)
        self._sigma_phi = non_negative("sigma_phi", sigma_phi)
        self._length = positive("patch_length", patch_length)
        self._width = positive("patch_width", patch_width)
        self._layers = positive("layers", layers)
        self._sample_duration = positive("sample_duration", sample_duration)
        self._spinup = non_negative("spinup", spinup)
        if turbulence is not None and turbulence != "synthetic" and not isinstance(turbulence, TurbulenceRecord):
            raise ValueError(f"turbulence must be None, 'synthetic' or a TurbulenceRecord, got {turbulence!r}")
        self._amplitude = non_negative("amplitude", amplitude)
        self._strategy = one_of("strategy", strategy, STRATEGIES)
        self._curve_spacing = positive("curve_spacing", curve_spacing)
        self._curve_duration = (self._sample_duration if curve_duration is None
                                else positive("curve_duration", curve_duration))
        self._curve_beds = positive_int("curve_beds", curve_beds)
        self._d50_tolerance = positive("d50_tolerance", d50_tolerance)
        self._min_depth = None if min_depth is None else non_negative("min_depth", min_depth)
        if not (isinstance(skip_below, str) and skip_below == "auto"):
            skip_below = non_negative("skip_below", skip_below)
        self._skip_below = skip_below
        if executor is not None and not hasattr(executor, "submit"):
            raise TypeError(f"executor must be None, a concurrent.futures.Executor or a dask.distributed.Client, "
                            f"got {type(executor).__name__}")
        self._executor = executor
        self._batch_size = None if batch_size is None else positive_int("batch_size", batch_size)
        if isinstance(seed, bool) or not float(seed).is_integer():
            raise ValueError(f"seed must be a whole number, got {seed!r}")
        self._seed = int(seed)
        self._progress = bool(progress)
        self._reuse_steady = bool(reuse_steady)
        self._options = PhysicsOptions(**physics_options)
        if dt_patch is not None:
            positive("dt_patch", dt_patch)
        opts = {"turbulence": turbulence, "amplitude": self._amplitude, "dt": dt_patch, **physics_options}
        self._patch_options = tuple(sorted(opts.items()))
        self._sigma_f = self._fluctuation_std(turbulence)
        spec = self._spec(self._d50, 0)
        if spec.small:
            warn(PatchSizeWarning, f"patches of {self._length:g} x {self._width:g} D50 are shorter than "
                                   f"{SMALL_PATCH:g} of their largest grains ({spec.largest_grain:.3g} D50): node "
                                   "fluxes will be noisy and grains meet their own periodic images "
                                   "(docs/component.md)")
        self._patches = {}              # core node -> its Patch
        self._last = {}                 # core node -> PatchSample of its last run
        self._beds = {}                 # bed key -> {"critical_shields", "skip_below", "pockets"}
        self._curves = {}               # bed key -> ResponseCurve
        self._report = {}
        self.initialize_output_fields()
        for name in self._info:
            if name.startswith("bed_surface_grain__pocket"):
                self.grid.at_node[name].fill(np.nan)

    # ------------------------------------------------------------------ inputs
    def _fluctuation_std(self, turbulence):
        if turbulence is None:
            return 0.0
        if isinstance(turbulence, TurbulenceRecord):
            return float(np.std(turbulence.fluctuation))
        synth = SyntheticTurbulence(datum_offset=self._options.datum_offset, ks_over_d50=self._options.ks_over_d50)
        synth.start(u_star=1.0, d50=self._d50, dt=1.0e-3, seed=0)
        return synth.sigma

    def _check_input_fields(self):
        """Each input field, where present, at its grid element and of a float dtype."""
        grid = self.grid
        for name, meta in self._info.items():
            if meta["intent"] != "in":
                continue
            at = meta["mapping"]
            if name not in grid[at]:
                elsewhere = [loc for loc in ("node", "link", "patch", "corner", "face", "cell") if name in grid[loc]]
                if elsewhere:
                    raise BedloadFieldError(f"field {name!r} must be at {at}s, found at {', '.join(elsewhere)}")
                continue
            dtype = grid[at][name].dtype
            if dtype.kind != "f":
                raise BedloadFieldError(f"field {name!r} at {at} must be float, got dtype {dtype}")

    def _read_inputs(self):
        """Validated copies of the inputs: depth, slope vectors and D50 at nodes."""
        self._check_input_fields()
        grid = self.grid
        core = grid.core_nodes
        h = np.array(grid.at_node["surface_water__depth"], dtype=float)
        z = np.array(grid.at_node["topographic__elevation"], dtype=float)
        _check_field("surface_water__depth", h, core, allow_zero=True)
        _check_field("topographic__elevation", z, core, signed=True)
        if "water_surface__gradient" in grid.at_link:
            grad = np.array(grid.at_link["water_surface__gradient"], dtype=float)
            _check_field("water_surface__gradient", grad, grid.active_links, signed=True, at="active link")
        else:
            grad = grid.calc_grad_at_link(z)
        gx, gy = node_gradient_vectors(grid, grad)
        if "channel_bottom_sediment_grain__d50_diameter" in grid.at_node:
            d50 = np.array(grid.at_node["channel_bottom_sediment_grain__d50_diameter"], dtype=float)
            _check_field("channel_bottom_sediment_grain__d50_diameter", d50, core)
        else:
            d50 = np.full(grid.number_of_nodes, self._d50)
        return h, gx, gy, d50

    # ---------------------------------------------------------------- the beds
    def _bed_key(self, d50):
        return int(np.round(np.log(d50) / np.log1p(self._d50_tolerance)))

    def _bed_d50(self, key):
        return float(np.exp(key * np.log1p(self._d50_tolerance)))

    def _spec(self, d50, seed):
        return PatchSpec(d50=float(d50), sigma_phi=self._sigma_phi, length=self._length, width=self._width,
                         layers=self._layers, seed=seed, patch_options=self._patch_options)

    def _bed_info(self, key):
        """Threshold and static pocket-angle statistics of a fresh bed of this key (cached)."""
        if key not in self._beds:
            patch = self._spec(self._bed_d50(key), _seed(self._seed, 1, key)).build(shields=0.05)
            crit = patch.critical_shields()
            crit = crit[np.isfinite(crit)]
            tau_c = float(np.percentile(crit, THRESHOLD_PERCENTILE)) if crit.size else math.inf
            mask = patch.exposed_resting()
            angles = bed_pocket_angles(patch.bed, grains=mask)[mask]
            angles = angles[np.isfinite(angles)]
            if angles.size:
                pockets = (float(angles.mean()), *(float(v) for v in np.percentile(angles, [50, 16, 84])))
            else:
                pockets = (math.nan,) * 4
            if self._skip_below == "auto":
                skip = 0.5 * tau_c / (1.0 + 3.0 * self._amplitude * self._sigma_f) ** 2
            else:
                skip = float(self._skip_below)
            self._beds[key] = {"critical_shields": tau_c, "skip_below": skip,
                               "pockets": dict(zip(("mean", "median", "p16", "p84"), pockets))}
        return self._beds[key]

    @property
    def report(self):
        """What the last step did (a dict).

        ``core``, ``run`` (patches run), ``dry``, ``below_threshold``,
        ``steady`` (steady flow, nothing moving: last result reused),
        ``from_curve`` (nodes served by a response curve), ``curve_runs`` (new
        rungs run) and ``curve_patch_runs`` (patches run for them),
        ``curve_rel_error`` (largest relative standard error of the q* served
        from a curve, from the scatter between a rung's beds), ``skip_below`` (tau* threshold by bed
        D50), ``wall_time`` of the patch runs (s, summed over workers).
        """
        return dict(self._report)

    @property
    def settings(self):
        """The component's parameters and physics options (recorded in netCDF output)."""
        out = {"d50": self._d50, "sigma_phi": self._sigma_phi, "patch_length": self._length,
               "patch_width": self._width, "layers": self._layers, "sample_duration": self._sample_duration,
               "spinup": self._spinup, "amplitude": self._amplitude, "strategy": self._strategy,
               "curve_spacing": self._curve_spacing, "curve_duration": self._curve_duration,
               "curve_beds": self._curve_beds,
               "d50_tolerance": self._d50_tolerance, "min_depth": self._min_depth,
               "skip_below": self._skip_below, "reuse_steady": self._reuse_steady, "seed": self._seed}
        for k, v in self._patch_options:
            out.setdefault(k, v)
        for k, v in self._options.as_dict().items():
            out.setdefault(f"option_{k}", v)
        return out

    def _plain_settings(self):
        plain = (bool, int, float, str, type(None))
        return {k: (v if isinstance(v, plain) else f"<{type(v).__name__}>") for k, v in self.settings.items()}

    def save_checkpoint(self, path):
        """Checkpoint every node's patch, the cached beds and curves, the last results and the output fields.

        A new component built on the same grid with the same settings and
        given :meth:`load_checkpoint` then continues exactly as this one would.
        """
        from .io import save_checkpoint

        grid = self.grid
        meta = {
            "kind": self._name, "settings": self._plain_settings(),
            "grid": [type(grid).__name__, grid.number_of_nodes, grid.number_of_links],
            "last": {str(n): dataclasses.asdict(s) for n, s in self._last.items()},
            "beds": {str(k): v for k, v in self._beds.items()},
            "curves": {str(k): {"spacing": c.spacing, "points": {str(r): dataclasses.asdict(p)
                                                                  for r, p in c.points.items()}}
                       for k, c in self._curves.items()},
            "report": {**self._report, "skip_below": [[k, v] for k, v in self._report.get("skip_below", {}).items()]},
            "fields": {f"{m['mapping']}:{name}": grid[m["mapping"]][name].tolist()
                       for name, m in self._info.items() if m["intent"] == "out"},
        }
        save_checkpoint(path, {f"node_{n}": p for n, p in self._patches.items()}, meta)

    def load_checkpoint(self, path):
        """Restore the state written by :meth:`save_checkpoint` (same grid and settings, else ValueError)."""
        from .io import load_checkpoint

        objects, meta = load_checkpoint(path)
        grid = self.grid
        if meta.get("kind") != self._name:
            raise ValueError(f"checkpoint {str(path)!r} is not a {self._name} checkpoint")
        shape = [type(grid).__name__, grid.number_of_nodes, grid.number_of_links]
        if meta["grid"] != shape:
            raise ValueError(f"checkpoint {str(path)!r} is of a grid {meta['grid']}, this one is {shape}")
        ours = self._plain_settings()
        changed = sorted(k for k in set(ours) | set(meta["settings"]) if ours.get(k) != meta["settings"].get(k))
        if changed:
            raise ValueError(f"checkpoint {str(path)!r} was written with other settings: "
                             + ", ".join(f"{k}={meta['settings'].get(k)!r} (here {ours.get(k)!r})" for k in changed))
        patches = {int(k[len("node_"):]): p for k, p in objects.items()}
        last = {int(n): PatchSample(**v) for n, v in meta["last"].items()}
        curves = {}
        for k, c in meta["curves"].items():
            curve = ResponseCurve(c["spacing"])
            curve.points = {int(r): PatchSample(**p) for r, p in c["points"].items()}
            curves[int(k)] = curve
        report = dict(meta["report"])
        report["skip_below"] = {k: v for k, v in report.get("skip_below", [])}
        for key, values in meta["fields"].items():
            at, name = key.split(":", 1)
            grid[at][name][:] = np.asarray(values, dtype=float)
        self._patches, self._last, self._curves, self._report = patches, last, curves, report
        self._beds = {int(k): v for k, v in meta["beds"].items()}

    @property
    def patches(self):
        """The persistent patch of each core node that has run (node -> Patch)."""
        return dict(self._patches)

    # ---------------------------------------------------------------- the step
    def run_one_step(self, dt):
        """Compute bedload flux and pocket-angle fields for a step of ``dt`` seconds.

        The fields describe the flow now; ``dt`` is the length of the step
        the caller will integrate them over (an Exner update).  On any error
        every field and every patch stays as it was.
        """
        positive("dt", dt)
        grid = self.grid
        opt = self._options
        core = grid.core_nodes
        h, gx, gy, d50 = self._read_inputs()
        slope = np.hypot(gx, gy)
        tau = opt.rho * opt.g * h * slope
        with np.errstate(divide="ignore", invalid="ignore"):      # D50 is checked at core nodes only
            shields = np.where(d50 > 0, tau / (opt.rho * opt.shields_scale(d50)), np.nan)
        min_depth = d50 if self._min_depth is None else np.full_like(d50, self._min_depth)

        keys = {int(n): self._bed_key(d50[n]) for n in core}
        beds = {k: self._bed_info(k) for k in sorted(set(keys.values()))}
        dry, below, active = [], [], []
        for n in keys:
            if h[n] < min_depth[n]:
                dry.append(n)
            elif shields[n] == 0.0 or shields[n] < beds[keys[n]]["skip_below"]:
                below.append(n)
            else:
                active.append(n)

        samples = {}
        new_patches = {}
        steady = []
        curve_runs = 0
        curve_error = 0.0
        wall = 0.0
        if self._strategy == "direct":
            tasks, nodes = [], []
            for n in active:
                last = self._last.get(n)
                patch = self._patches.get(n)
                if (self._reuse_steady and patch is not None and last is not None
                        and self._sigma_f * self._amplitude == 0.0
                        and last.shields == shields[n] and patch._nmov[0] == 0):
                    steady.append(n)
                    samples[n] = last
                    continue
                if patch is None:
                    task = PatchTask(shields=shields[n], duration=self._sample_duration, spinup=self._spinup,
                                     spec=self._spec(d50[n], _seed(self._seed, 0, n)), label=f"node {n}")
                else:
                    task = PatchTask(shields=shields[n], duration=self._sample_duration, patch=patch,
                                     label=f"node {n}")
                tasks.append(task)
                nodes.append(n)
            for n, (patch, sample) in zip(nodes, run_tasks(tasks, self._executor, self._batch_size,
                                                                     progress=self._progress and "patches")):
                new_patches[n] = patch
                samples[n] = sample
                wall += sample.wall_time
            served = {}
        else:
            curves = {k: self._curves.get(k, ResponseCurve(self._curve_spacing)) for k in beds}
            tasks, rungs = [], []
            for k, curve in curves.items():
                wanted = [shields[n] for n in active if keys[n] == k]
                for r in (curve.missing(wanted) if wanted else []):
                    for j in range(self._curve_beds):
                        spec = self._spec(self._bed_d50(k), _seed(self._seed, 2, k, r, j))
                        tasks.append(PatchTask(shields=curve.rung_shields(r), duration=self._curve_duration,
                                               spinup=self._spinup, spec=spec,
                                               label=f"curve D50 key {k} rung {r} bed {j}"))
                        rungs.append((k, r))
            results = run_tasks(tasks, self._executor, self._batch_size, progress=self._progress and "curve rungs")
            curves = {k: c.copy() for k, c in curves.items()}
            by_rung = {}
            for key, (_, sample) in zip(rungs, results):
                by_rung.setdefault(key, []).append(sample)
                wall += sample.wall_time
            for (k, r), rung_samples in by_rung.items():
                curves[k].add(r, rung_samples)
            curve_runs = len(by_rung)
            served = {}
            for k, curve in curves.items():
                nodes = [n for n in active if keys[n] == k]
                if nodes:
                    values = curve.evaluate(shields[nodes])
                    for i, n in enumerate(nodes):
                        served[n] = {name: float(v[i]) for name, v in values.items()}
                        q, se = served[n]["einstein_number"], served[n]["einstein_stderr"]
                        if q > 0:
                            curve_error = max(curve_error, se / q)

        # everything ran: build the outputs, then commit them together
        out = {name: np.zeros(grid.number_of_nodes) for name in self._info
               if self._info[name]["mapping"] == "node" and self._info[name]["intent"] == "out"}
        for name in _POCKET_FIELDS:
            out[f"bed_surface_grain__pocket_friction_angle_{name}"][:] = np.nan
        out["bed_surface__shear_stress"][:] = tau
        out["bed_surface__shields_number"][:] = shields
        scale = np.sqrt(opt.shields_scale(d50) * d50**2)
        for n in core:
            n = int(n)
            if n in samples:
                s = samples[n]
                values = {"q*": s.einstein_number, "moving_fraction": s.moving_fraction,
                          **{k: getattr(s, v) for k, v in _POCKET_FIELDS.items()}}
            elif n in served:
                v = served[n]
                values = {"q*": v["einstein_number"], "moving_fraction": v["moving_fraction"],
                          **{k: v[f] for k, f in _POCKET_FIELDS.items()}}
            else:
                last = self._last.get(n)
                pockets = ({k: getattr(last, f) for k, f in _POCKET_FIELDS.items()} if last is not None
                           else beds[keys[n]]["pockets"])
                values = {"q*": 0.0, "moving_fraction": 0.0, **pockets}
            out["bedload_sediment__einstein_number"][n] = values["q*"]
            out["bedload_sediment__unit_volume_flux_magnitude"][n] = abs(values["q*"]) * scale[n]
            out["bedload_sediment__moving_grain_fraction"][n] = values["moving_fraction"]
            for k in _POCKET_FIELDS:
                out[f"bed_surface_grain__pocket_friction_angle_{k}"][n] = values[k]
        # the window-mean flux along the slope keeps its sign (a net upstream window at low stage)
        q = out["bedload_sediment__einstein_number"] * scale
        with np.errstate(invalid="ignore", divide="ignore"):
            ux = np.where(slope > 0, -gx / slope, 0.0)
            uy = np.where(slope > 0, -gy / slope, 0.0)
        flux_link = link_flux_from_node_vectors(grid, q * ux, q * uy)

        for name, values in out.items():
            grid.at_node[name][:] = values
        grid.at_link["bedload_sediment__unit_volume_flux"][:] = flux_link
        self._patches.update(new_patches)
        self._last.update(samples)
        if self._strategy == "response-curve":
            self._curves.update(curves)
        self._report = {
            "core": int(core.size), "run": len(new_patches), "dry": len(dry), "below_threshold": len(below),
            "steady": len(steady), "from_curve": len(served), "curve_runs": curve_runs,
            "curve_patch_runs": curve_runs * self._curve_beds,
            "curve_rel_error": curve_error if served else math.nan,
            "skip_below": {self._bed_d50(k): b["skip_below"] for k, b in beds.items()}, "wall_time": wall,
        }


def _check_field(name, values, where, allow_zero=False, signed=False, at="node"):
    """Raise a ValueError naming the field, element and value of the first bad entry.

    ``at`` is "node" (checked at core nodes) or a phrase such as "active link".
    """
    v = values[where]
    bad = ~np.isfinite(v)
    if not signed:
        bad |= (v < 0.0) if allow_zero else (v <= 0.0)
    if bad.any():
        i = int(np.asarray(where)[np.argmax(bad)])
        need = "finite" if signed else ("finite and non-negative" if allow_zero else "finite and positive")
        scope = at if " " in at else f"core {at}"
        raise ValueError(f"field {name!r} must be {need} at every {scope}, got {values[i]!r} at {at} {i}")


__all__ = ["BedloadDNS", "BedloadFieldError", "PatchSample", "STRATEGIES"]
