"""Stability stress suite (issue 7): extreme scenes, each checked for the run invariants.

The quick subset runs in the default test run; the full scenes are marked ``slow``
(``pytest -m slow tests/stress``).  ``python -m tests.stress.test_stress [--quick]`` runs
them all and prints the Markdown table of ``docs/stability.md``.

Invariants checked after every run: every position and velocity finite; no overlap beyond
1e-6 of the smallest diameter (``Patch.run`` raises otherwise, and the largest overlap seen is
reported); no grain lost (``Patch.run`` raises) and none below the top of the fixed layer's
centres; the grain count and the fixed grains unchanged; every grain inside the periodic box.
"""

import dataclasses
import math
import sys
import time

import numpy as np
import pytest

from landlab_bedload_dns import GrainBed, Patch

from ..conftest import periodic_gaps


@dataclasses.dataclass(frozen=True)
class Scene:
    name: str
    shields: float = 0.1
    sigma_phi: float = 0.5
    size: tuple = (12, 8)           # patch length, width in D50
    layers: float = 2.0
    duration: float = 0.05
    dt_factor: float = 1.0          # time step in units of the default (1 ms)
    slope_deg: float = 0.0
    amplitude: float = 1.0
    turbulence: str = "synthetic"
    moving_contacts: str = "paths"
    substep_rates: str = "shared"
    fluid_feedback: bool = False
    track_spin: bool = False
    slow: bool = False


SCENES = [
    Scene("tau* = 0.01 (far below threshold)", shields=0.01),
    Scene("tau* = 0.3", shields=0.3),
    Scene("tau* = 1.0 (sheet flow)", shields=1.0, duration=0.03),
    Scene("sigma_phi = 1.0: D/D50 0.25-4 in one bed", sigma_phi=1.0, size=(16, 16), duration=0.03),
    Scene("step 10x the default (10 ms)", dt_factor=10.0),
    Scene("bed slope 20 deg, tau* = 0.05", shields=0.05, slope_deg=20.0),
    Scene("turbulence amplitude A = 2", amplitude=2.0),
    Scene("tau* = 0.3, moving grains wait for each other", shields=0.3, moving_contacts="wait"),
    Scene("tau* = 1.0, moving grains wait for each other", shields=1.0, duration=0.03, moving_contacts="wait"),
    Scene("tau* = 0.3, two sub-step rates", shields=0.3, substep_rates="two_rate"),
    Scene("tau* = 1.0, two sub-step rates", shields=1.0, duration=0.03, substep_rates="two_rate"),
    Scene("sigma_phi = 1.0, two sub-step rates", sigma_phi=1.0, size=(16, 16), duration=0.03,
          substep_rates="two_rate"),
    Scene("step 10x the default, two sub-step rates", dt_factor=10.0, substep_rates="two_rate"),
    Scene("tau* = 0.3, rounds per group of grains", shields=0.3, substep_rates="multi_rate"),
    Scene("tau* = 1.0, rounds per group of grains", shields=1.0, duration=0.03, substep_rates="multi_rate"),
    Scene("sigma_phi = 1.0, rounds per group of grains", sigma_phi=1.0, size=(16, 16), duration=0.03,
          substep_rates="multi_rate"),
    Scene("step 10x the default, rounds per group of grains", dt_factor=10.0, substep_rates="multi_rate"),
    Scene("tau* = 1.0, the flow losing what the moving grains take", shields=1.0, duration=0.03,
          substep_rates="two_rate", fluid_feedback=True),
    Scene("A = 2, the flow losing what the moving grains take", amplitude=2.0, substep_rates="two_rate",
          fluid_feedback=True),
    Scene("tau* = 1.0, free grains keep their spin", shields=1.0, duration=0.03, substep_rates="two_rate",
          track_spin=True),
    Scene("step 10x the default, free grains keep their spin", dt_factor=10.0, substep_rates="two_rate",
          track_spin=True),
    Scene("tau* = 1.0, sigma_phi = 1.0, larger bed", shields=1.0, sigma_phi=1.0, size=(32, 16), duration=0.1,
          slow=True),
    Scene("step 10x the default at tau* = 0.5", shields=0.5, dt_factor=10.0, duration=0.3, slow=True),
    Scene("bed slope 30 deg (near repose), tau* = 0.03", shields=0.03, slope_deg=30.0, duration=0.5, slow=True),
    Scene("reference bed 40 x 20 D50, tau* = 0.3", shields=0.3, size=(40, 20), layers=4.0, duration=0.2,
          slow=True),
    Scene("reference bed 40 x 20 D50, tau* = 0.3, two sub-step rates", shields=0.3, size=(40, 20), layers=4.0,
          duration=0.2, substep_rates="two_rate", slow=True),
    Scene("reference bed 40 x 20 D50, tau* = 0.3, rounds per group of grains", shields=0.3, size=(40, 20),
          layers=4.0, duration=0.2, substep_rates="multi_rate", slow=True),
    Scene("reference bed 40 x 20 D50, tau* = 0.3, the flow losing what the moving grains take", shields=0.3,
          size=(40, 20), layers=4.0, duration=0.2, substep_rates="two_rate", fluid_feedback=True, slow=True),
    Scene("reference bed 40 x 20 D50, tau* = 0.3, free grains keep their spin", shields=0.3, size=(40, 20),
          layers=4.0, duration=0.2, substep_rates="two_rate", track_spin=True, slow=True),
    Scene("long run: 1e5 steps at tau* = 0.03, steady", shields=0.03, turbulence=None, duration=100.0,
          slow=True),
]


def run_scene(scene, seed=1):
    """Run a scene and check the invariants; return a dict for the table (raises on a violation)."""
    d50 = 0.005
    bed = GrainBed.deposit(length=scene.size[0] * d50, width=scene.size[1] * d50, d50=d50,
                           sigma_phi=scene.sigma_phi, layers=scene.layers, seed=seed)
    patch = Patch(bed, shields=scene.shields, turbulence=scene.turbulence, amplitude=scene.amplitude,
                  dt=1e-3 * scene.dt_factor, seed=seed, bed_slope_angle=math.radians(scene.slope_deg),
                  moving_contacts=scene.moving_contacts, substep_rates=scene.substep_rates,
                  fluid_feedback=scene.fluid_feedback, track_spin=scene.track_spin)
    fixed_top = bed.positions[bed.fixed, 2].max()
    t0 = time.perf_counter()
    try:
        res = patch.run(duration=scene.duration)
    except RuntimeError as err:
        # the only acceptable failure: a clear refusal of a step too large for the grain speeds
        assert "too large" in str(err) and "dt" in str(err), err
        return {"scene": scene.name, "grains": bed.n_grains, "result": f"refused: {err}",
                "wall": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    b = patch.bed
    assert np.isfinite(b.positions).all() and np.isfinite(b.velocities).all()
    assert b.n_grains == bed.n_grains
    np.testing.assert_array_equal(b.fixed, bed.fixed)
    np.testing.assert_array_equal(b.positions[b.fixed], bed.positions[bed.fixed])
    assert (b.positions[:, 0] >= 0).all() and (b.positions[:, 0] < b.length).all()
    assert (b.positions[:, 1] >= 0).all() and (b.positions[:, 1] < b.width).all()
    mobile = ~b.fixed
    assert (b.positions[mobile, 2] > fixed_top - 0.5 * b.diameters.max()).all(), "a grain went below the fixed layer"
    overlap = res.diagnostics["max_overlap"] / b.diameters.min()
    assert overlap <= 1e-6
    # and every pair at the end, independently of the integrator's own bookkeeping
    i, j, gap = periodic_gaps(b.positions, b.radii, b.length, b.width, b.diameters.max())
    overlap = max(overlap, -gap.min() / b.diameters.min())
    assert overlap <= 1e-6
    steps = res.flux_series.size
    return {"scene": scene.name, "grains": bed.n_grains, "steps": steps,
            "substeps_per_step": res.diagnostics["substeps"] / steps, "moving": float(res.moving_series.mean()),
            "q_star": res.einstein_number, "overlap": overlap, "floor": res.diagnostics["reached_floor"],
            "result": "ok", "wall": wall}


@pytest.mark.parametrize("scene", [pytest.param(s, id=s.name, marks=[pytest.mark.slow] if s.slow else [])
                                   for s in SCENES])
def test_scene_keeps_the_invariants(scene):
    row = run_scene(scene)
    assert row["result"] == "ok" or row["result"].startswith("refused")


def main(argv=None):
    quick = "--quick" in (argv if argv is not None else sys.argv[1:])
    print("| scene | grains | steps | sub-steps / step | mean moving | q* | largest overlap / D_min | "
          "reached floor | result | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for scene in SCENES:
        if quick and scene.slow:
            continue
        r = run_scene(scene)
        if r["result"] != "ok":
            print(f"| {r['scene']} | {r['grains']} | | | | | | | {r['result']} | {r['wall']:.1f} |", flush=True)
            continue
        print(f"| {r['scene']} | {r['grains']} | {r['steps']} | {r['substeps_per_step']:.2f} | {r['moving']:.0f} | "
              f"{r['q_star']:.3g} | {r['overlap']:.1e} | {r['floor']} | ok | {r['wall']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
