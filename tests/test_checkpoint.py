"""Checkpoint and restart: a patch or a component saved, loaded in a new process, continues identically."""

import os
import pathlib
import subprocess
import sys
import textwrap

import netCDF4
import numpy as np
import pytest

from landlab_bedload_dns import BedloadDNS, GrainBed, Patch
from landlab_bedload_dns.flow import TurbulenceRecord
from landlab_bedload_dns.io import CHECKPOINT_VERSION, load_checkpoint

from .test_component import SMALL, channel, outputs

ROOT = pathlib.Path(__file__).parents[1]


def small_bed(seed=1):
    return GrainBed.deposit(length=0.06, width=0.04, d50=0.005, sigma_phi=0.5, layers=1, seed=seed)


def run_in_new_process(code, tmp_path):
    script = tmp_path / "continue.py"
    script.write_text(textwrap.dedent(code))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, str(script)], check=True, cwd=ROOT, timeout=600, env=env)


def state_of(patch):
    return {"positions": patch.bed.positions, "velocities": patch.bed.velocities, "state": patch.bed.state,
            "contacts": patch.bed.contacts, "supports": patch.bed.supports, "gconst": patch._gconst,
            "par": patch._par, "fluct": patch._fluct, "time": np.array(patch.time)}


@pytest.mark.parametrize("turbulence, track_spin", [("synthetic", False), ("record", False), (None, False),
                                                    ("synthetic", True)])
def test_patch_run_equals_run_save_load_in_a_new_process_and_run(turbulence, track_spin, tmp_path):
    if turbulence == "record":
        t = np.linspace(0.0, 1.0, 2001)
        turbulence = TurbulenceRecord(t, 1.0 + 0.3 * np.sin(40 * t) + 0.1 * np.sin(173 * t))
    make = lambda: Patch(small_bed(), shields=0.1, turbulence=turbulence, seed=5,  # noqa: E731
                         track_spin=track_spin)
    whole = make()
    whole.run(duration=0.1, spinup=0.05)
    second = whole.run(duration=0.1)
    first = make()
    first.run(duration=0.1, spinup=0.05)
    first.save(tmp_path / "patch.nc")
    run_in_new_process(f"""
        import numpy as np
        from landlab_bedload_dns import Patch
        patch = Patch.load({str(tmp_path / "patch.nc")!r})
        res = patch.run(duration=0.1)
        np.savez({str(tmp_path / "out.npz")!r}, q=res.flux_series, positions=patch.bed.positions,
                 velocities=patch.bed.velocities, state=patch.bed.state, contacts=patch.bed.contacts,
                 supports=patch.bed.supports, gconst=patch._gconst, par=patch._par, fluct=patch._fluct,
                 time=np.array(patch.time))
        """, tmp_path)
    out = np.load(tmp_path / "out.npz")
    np.testing.assert_array_equal(out["q"], second.flux_series)
    for key, value in state_of(whole).items():
        np.testing.assert_array_equal(out[key], value, err_msg=key)
    assert second.flux_series.std() > 0          # grains moved: the comparison is not of a still bed
    if track_spin:                               # and free grains kept spins, which the checkpoint carries
        from landlab_bedload_dns.layout import G_SPIN
        assert np.abs(whole._gconst[:, G_SPIN:G_SPIN + 3]).max() > 0


def test_loaded_patch_keeps_every_attribute(tmp_path):
    patch = Patch(small_bed(), shields=0.08, turbulence="synthetic", seed=3, drag_law="schiller_naumann")
    patch.run(duration=0.02)
    patch.save(tmp_path / "p.nc")
    again = Patch.load(tmp_path / "p.nc")
    assert again.options == patch.options
    assert vars(again).keys() == vars(patch).keys()
    assert again.turbulence._rng.bit_generator.state == patch.turbulence._rng.bit_generator.state
    assert again.bed.metadata == patch.bed.metadata


def test_bad_checkpoints_give_clear_errors(tmp_path):
    patch = Patch(small_bed(), shields=0.08, seed=3)
    path = tmp_path / "p.nc"
    patch.save(path)
    data = path.read_bytes()
    (tmp_path / "truncated.nc").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated.nc"):
        Patch.load(tmp_path / "truncated.nc")
    # a changed number inside a variable: the checksum catches it
    positions = patch.bed.positions.tobytes()
    at = data.find(positions[:64])
    assert at > 0
    corrupt = bytearray(data)
    corrupt[at + 7] ^= 0x10
    (tmp_path / "corrupt.nc").write_bytes(bytes(corrupt))
    with pytest.raises(ValueError, match="corrupt"):
        Patch.load(tmp_path / "corrupt.nc")
    (tmp_path / "text.nc").write_text("not a checkpoint")
    with pytest.raises(ValueError, match="text.nc"):
        Patch.load(tmp_path / "text.nc")
    grid = channel(shape=(3, 4))
    BedloadDNS(grid, **SMALL).save_checkpoint(tmp_path / "component.nc")
    with pytest.raises(ValueError, match="no Patch"):
        Patch.load(tmp_path / "component.nc")
    # a checkpoint of an older layout of the kernels' tables is refused, not loaded into them
    with netCDF4.Dataset(path, "a") as nc:
        nc.setncattr("format_version", CHECKPOINT_VERSION - 1)
    with pytest.raises(ValueError, match="format version"):
        Patch.load(path)
    assert not any(p.name.endswith(".partial") for p in tmp_path.iterdir())


def test_a_patch_with_tables_of_another_layout_is_refused(tmp_path):
    patch = Patch(GrainBed.deposit(length=0.05, width=0.05, d50=0.005, sigma_phi=0.5, layers=1, seed=1), shields=0.05)
    patch._par = patch._par[:-1]            # as a file of an older layout, with the version unchanged, would be
    patch.save(tmp_path / "short.nc")
    with pytest.raises(ValueError, match="another layout"):
        Patch.load(tmp_path / "short.nc")


def test_component_checkpoint_restart_in_a_new_process(tmp_path):
    def make(grid):
        return BedloadDNS(grid, seed=4, **SMALL)

    grid = channel(shape=(3, 5), shields=0.1)
    comp = make(grid)
    comp.run_one_step(60.0)
    comp.save_checkpoint(tmp_path / "comp.nc")
    grid.at_node["surface_water__depth"] *= 1.2
    comp.run_one_step(60.0)
    expected = outputs(grid)
    run_in_new_process(f"""
        import numpy as np
        from tests.test_component import SMALL, channel, outputs
        from landlab_bedload_dns import BedloadDNS
        grid = channel(shape=(3, 5), shields=0.1)
        grid.at_node["surface_water__depth"] *= 1.2
        comp = BedloadDNS(grid, seed=4, **SMALL)
        comp.load_checkpoint({str(tmp_path / "comp.nc")!r})
        comp.run_one_step(60.0)
        np.savez({str(tmp_path / "fields.npz")!r}, **outputs(grid))
        """, tmp_path)
    got = np.load(tmp_path / "fields.npz")
    for key, value in expected.items():
        np.testing.assert_array_equal(got[key], value, err_msg=key)
    other = make(channel(shape=(3, 5)))
    with pytest.raises(ValueError, match="seed"):
        BedloadDNS(channel(shape=(3, 5)), seed=5, **SMALL).load_checkpoint(tmp_path / "comp.nc")
    other.load_checkpoint(tmp_path / "comp.nc")
    objects, meta = load_checkpoint(tmp_path / "comp.nc")
    assert set(objects) == {f"node_{n}" for n in grid.core_nodes} and meta["settings"]["seed"] == 4
