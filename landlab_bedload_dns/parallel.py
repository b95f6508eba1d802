"""Running many patches: in-process, on a ``concurrent.futures`` executor, or on dask.

A :class:`PatchTask` says which patch to run (an existing one, or the recipe
for a new one) at which Shields number and for how long; :func:`run_tasks`
runs a list of them in batches and returns, in order, each task's evolved
patch and its :class:`PatchSample`.  A patch is a plain picklable object and
its run is deterministic, so a batch run in another process returns exactly
what the same batch gives in-process.  Every run works on a copy: the
caller's patches change only when it adopts the returned ones (a failed run
leaves them as they were).

Examples
--------
>>> spec = PatchSpec(d50=0.005, sigma_phi=0.5, length=12, width=8, layers=1, seed=4)
>>> [(patch, sample)] = run_tasks([PatchTask(spec=spec, shields=0.03, duration=0.02)])
>>> sample.duration, patch.time > 0
(0.02, True)
"""

import copy
import dataclasses
import math
import time
import warnings

import numpy as np
from tqdm import tqdm

from .bed import GrainBed
from .diagnostics import PatchSizeWarning
from .patch import SMALL_PATCH, Patch
from .sizes import GrainSizeDistribution


@dataclasses.dataclass(frozen=True)
class PatchSpec:
    """Recipe of a new patch: its bed (sizes in D50) and the Patch keywords.

    Parameters
    ----------
    d50 : float
        Median grain size (m).
    sigma_phi : float
        Spread of ``psi = log2 D``.
    length, width, layers : float
        Patch length, width and mobile-bed thickness in D50.
    seed : int
        Seed of the deposition and of the patch's turbulence.
    patch_options : tuple of (name, value)
        Further :class:`~landlab_bedload_dns.Patch` keywords (turbulence,
        amplitude, dt, physics options).
    """

    d50: float
    sigma_phi: float
    length: float
    width: float
    layers: float
    seed: int
    patch_options: tuple = ()

    @property
    def largest_grain(self):
        """The largest diameter the deposition can draw, in D50 (its size distribution's truncation)."""
        return GrainSizeDistribution.lognormal(1.0, self.sigma_phi).d_max

    @property
    def small(self):
        """Is the patch shorter or narrower than SMALL_PATCH of its largest possible grain?"""
        return min(self.length, self.width) < SMALL_PATCH * self.largest_grain

    def build(self, shields):
        """Deposit the bed and make the patch at ``shields``."""
        bed = GrainBed.deposit(length=self.length * self.d50, width=self.width * self.d50, d50=self.d50,
                               sigma_phi=self.sigma_phi, layers=self.layers, seed=self.seed)
        with warnings.catch_warnings():          # whoever makes the specs warns once for all (BedloadDNS does)
            warnings.simplefilter("ignore", PatchSizeWarning)
            return Patch(bed, shields=shields, seed=self.seed, **dict(self.patch_options))


@dataclasses.dataclass(frozen=True)
class PatchSample:
    """What one patch run measured, reduced to the numbers a grid node needs.

    Fluxes are per unit width (m**2/s); angles in degrees over the exposed
    resting grains at the end of the run (NaN where there are none).
    """

    shields: float
    flux: float
    flux_stderr: float
    einstein_number: float
    einstein_stderr: float
    moving_fraction: float
    pocket_mean: float
    pocket_median: float
    pocket_p16: float
    pocket_p84: float
    duration: float
    wall_time: float

    @classmethod
    def from_result(cls, res, wall_time):
        """Reduce a :class:`~landlab_bedload_dns.PatchResult`."""
        a = res.pocket_angles[np.isfinite(res.pocket_angles)]
        if a.size:
            mean, median, p16, p84 = float(a.mean()), *(float(v) for v in np.percentile(a, [50, 16, 84]))
        else:
            mean = median = p16 = p84 = math.nan
        se = res.flux_stderr
        return cls(shields=float(res.shields_number), flux=float(res.flux),
                   flux_stderr=float(se) if np.isfinite(se) else 0.0,
                   einstein_number=float(res.einstein_number),
                   einstein_stderr=float(res.einstein_stderr) if res.flux != 0 else 0.0,
                   moving_fraction=float(res.moving_fraction), pocket_mean=mean, pocket_median=median,
                   pocket_p16=p16, pocket_p84=p84, duration=float(res.duration), wall_time=float(wall_time))


@dataclasses.dataclass
class PatchTask:
    """One patch run: ``patch`` (continued) or ``spec`` (built first), at ``shields``.

    ``spinup`` is run before the ``duration`` measured (used for new patches).
    """

    shields: float
    duration: float
    spinup: float = 0.0
    patch: Patch = None
    spec: PatchSpec = None
    label: str = "patch"

    def run(self):
        """Run (on the task's own patch) and return ``(patch, PatchSample)``.

        An error in the run is raised again with the task's ``label``.
        """
        t0 = time.perf_counter()
        try:
            if self.patch is None:
                if self.spec is None:
                    raise ValueError("a PatchTask needs a patch or a spec")
                patch = self.spec.build(self.shields)
            else:
                patch = self.patch
                patch.set_flow(shields=self.shields)
            res = patch.run(duration=self.duration, spinup=self.spinup)
        except (ValueError, RuntimeError) as err:
            raise type(err)(f"{self.label} (tau* = {self.shields:.4g}): {err}") from err
        return patch, PatchSample.from_result(res, time.perf_counter() - t0)


def run_batch(tasks):
    """Run tasks one after another (the unit of work sent to a worker)."""
    return [task.run() for task in tasks]


def _bar(total, progress):
    if not progress:
        return None
    desc = progress if isinstance(progress, str) else "patches"
    return tqdm(total=total, desc=desc, unit="patch", leave=False)


def _is_dask_client(executor):
    return type(executor).__module__.startswith("distributed")


def run_tasks(tasks, executor=None, batch_size=None, progress=False):
    """Run ``tasks`` and return ``[(patch, sample), ...]`` in the same order.

    Parameters
    ----------
    tasks : list of PatchTask
    executor : None, concurrent.futures.Executor or dask.distributed.Client
        ``None`` runs in this process.
    batch_size : int, optional
        Tasks per submitted job (dealt round-robin); default: 4 jobs per worker.
    progress : bool or str
        Show a progress bar (a string: its label).
    """
    # every task works on its own copy (a thread pool would otherwise run the caller's patches in place)
    tasks = [dataclasses.replace(t, patch=copy.deepcopy(t.patch)) for t in tasks]
    if not tasks:
        return []
    bar = _bar(len(tasks), progress)
    if executor is None:
        out = []
        for t in tasks:
            out.append(t.run())
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        return out
    if not hasattr(executor, "submit"):
        raise TypeError(f"executor must be None, a concurrent.futures.Executor or a dask.distributed.Client, "
                        f"got {type(executor).__name__}")
    if batch_size is None:
        workers = _worker_count(executor)
        batch_size = max(1, math.ceil(len(tasks) / (4 * workers)))
    if int(batch_size) != batch_size or batch_size < 1:
        raise ValueError(f"batch_size must be a positive whole number, got {batch_size!r}")
    batch_size = int(batch_size)
    # dealt round-robin: neighbouring nodes (similar flow, similar cost) go to different batches
    n_batches = math.ceil(len(tasks) / batch_size)
    order = [list(range(i, len(tasks), n_batches)) for i in range(n_batches)]
    batches = [[tasks[k] for k in idx] for idx in order]
    if _is_dask_client(executor):
        futures = [executor.submit(run_batch, b, pure=False) for b in batches]
    else:
        futures = [executor.submit(run_batch, b) for b in batches]
    out = [None] * len(tasks)
    for f, idx in zip(futures, order):
        for k, result in zip(idx, f.result()):
            out[k] = result
        if bar is not None:
            bar.update(len(idx))
    if bar is not None:
        bar.close()
    return out


def _worker_count(executor):
    if _is_dask_client(executor):
        return max(1, sum(executor.nthreads().values()))
    return max(1, int(getattr(executor, "_max_workers", 1) or 1))
