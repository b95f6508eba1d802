"""The ``bedload-dns`` command: the demo (the README's main job), the bed table, errors."""

import xarray as xr

from landlab_bedload_dns import BedloadDNS
from landlab_bedload_dns.cli import main


def test_demo_writes_netcdf_png_and_summary(tmp_path, capsys):
    nc, png = tmp_path / "demo.nc", tmp_path / "demo.png"
    assert main(["demo", "--steps", "2", "--workers", "1", "--quiet", "--sample-duration", "0.03", "--output", str(nc),
                 "--figure", str(png)]) == 0
    out = capsys.readouterr().out
    assert "cross-section" in out and "wrote" in out
    assert png.stat().st_size > 10_000
    with xr.open_dataset(nc) as ds:
        assert ds.sizes["time"] == 2
        q = ds["at_node:bedload_sediment__unit_volume_flux_magnitude"]
        assert q.attrs["units"] == BedloadDNS._info["bedload_sediment__unit_volume_flux_magnitude"]["units"]
        assert float(q.max()) > 0.0
        # dry banks: the outer wet-less rows carry no flux
        depth = ds["at_node:surface_water__depth"].isel(time=-1)
        assert float(q.isel(time=-1).where(depth == 0.0).max()) == 0.0


def test_bed_table_and_bad_input(capsys):
    assert main(["bed", "--length", "12", "--width", "8", "--layers", "1"]) == 0
    assert "D/D50 class" in capsys.readouterr().out
    assert main(["bed", "--width", "2"]) == 2
    assert "width" in capsys.readouterr().err
