"""netCDF export of a Landlab grid with units, long names and the run's provenance.

Landlab's :func:`landlab.io.netcdf.to_netcdf` writes the fields (and appends
time slices with ``mode="a"``) but no units.  :func:`write_netcdf` calls it
and then gives every field variable the ``units`` and ``long_name`` of the
component that declares it (or the grid's own units), and records the
package version and the component's settings (seed included) as global
attributes.

Examples
--------
>>> import os, tempfile
>>> import xarray as xr
>>> from landlab import RasterModelGrid
>>> grid = RasterModelGrid((3, 4))
>>> _ = grid.add_ones("surface_water__depth", at="node", units="m")
>>> path = os.path.join(tempfile.mkdtemp(), "run.nc")
>>> write_netcdf(grid, path, time=0.0)
>>> write_netcdf(grid, path, time=60.0, append=True)
>>> with xr.open_dataset(path) as ds:
...     ds["at_node:surface_water__depth"].attrs["units"], ds.sizes["time"]
('m', 2)
"""

import netCDF4
import numpy as np
from landlab.io.netcdf import to_netcdf


def field_attributes(grid, components=()):
    """``{"at_<loc>:<name>": {"units": ..., "long_name": ...}}`` for the grid's fields.

    A field a component declares takes that component's units and doc; any
    other field keeps the units the grid holds for it.
    """
    attrs = {}
    for at in ("node", "link", "patch", "corner", "face", "cell"):
        fields = grid[at]
        for name in fields.keys():
            units = fields.units[name]
            attrs[f"at_{at}:{name}"] = {"units": "?" if units is None else str(units), "long_name": name}
    for comp in components:
        for name, meta in comp._info.items():
            key = f"at_{meta['mapping']}:{name}"
            if key in attrs:
                attrs[key] = {"units": meta["units"], "long_name": meta["doc"]}
    return attrs


def write_netcdf(grid, path, *, component=None, time=None, append=False, include="*", exclude=None):
    """Write (or append a time slice of) the grid's fields to ``path`` with units.

    Parameters
    ----------
    grid : landlab ModelGrid
    path : str or path-like
    component : Component or list of Components, optional
        Components whose ``_info`` gives units and long names, and whose
        settings (``settings`` attribute, if any) go into global attributes.
    time : float, optional
        Time of this slice (s); needed to build a time series.
    append : bool
        Add a time slice to an existing file instead of overwriting it.
    include, exclude : str or list of str
        Landlab's field patterns (``"at_node:*"``).
    """
    from . import __version__

    components = [] if component is None else (list(component) if isinstance(component, (list, tuple))
                                                else [component])
    to_netcdf(grid, path, include=include, exclude=exclude, time=time, mode="a" if append else "w")
    attrs = field_attributes(grid, components)
    with netCDF4.Dataset(path, "a") as nc:
        for name, var in nc.variables.items():
            if name in attrs:
                var.setncatts(attrs[name])
        if "time" in nc.variables:
            nc.variables["time"].setncatts({"units": "s", "long_name": "model time"})
        nc.setncattr("package_version", __version__)
        for comp in components:
            for key, value in getattr(comp, "settings", {}).items():
                nc.setncattr(f"{comp._name}_{key}", _attr_value(value))


def _attr_value(value):
    if isinstance(value, (bool, np.bool_)) or value is None:
        return str(value)
    if isinstance(value, (int, float, str, np.integer, np.floating)):
        return value
    return repr(value)
