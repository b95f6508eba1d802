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


# ------------------------------------------------------------------ checkpoints
CHECKPOINT_FORMAT = "landlab_bedload_dns checkpoint"
# 2 (2026-12-15): the kernels' parameter and per-grain tables grew (force cache, impact friction);
# a version-1 file would load arrays of the old layout, so it is refused
# 3 (2026-12-15): the parameter table grew again (substep_rates)
# 4 (2026-12-17): and again (the neighbour-list switch)
# 5 (2026-12-18): and again (the isolated-grain switch, which 4 missed, and the flow's loss to the moving
# grains), and a Patch keeps the moving grains' drag; a loaded Patch's tables are also checked against
# the layout the kernels read
# 6 (2026-12-18): the parameter table (track_spin) and the per-grain table (the spin of a free grain) grew
# 7 (2026-12-18): the parameter table grew (feedback_min_speed)
CHECKPOINT_VERSION = 7


def _checkpoint_classes():
    from .bed import GrainBed
    from .cells import CellList
    from .flow import SyntheticTurbulence, TurbulenceRecord
    from .options import PhysicsOptions
    from .patch import Patch

    return {c.__name__: c for c in (Patch, GrainBed, CellList, SyntheticTurbulence, TurbulenceRecord,
                                    PhysicsOptions)}


def _plain(value):
    """A JSON-ready copy of a scalar, list or dict (numpy scalars made Python ones)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot checkpoint a value of type {type(value).__name__}")


def _write_object(group, obj, digest):
    import dataclasses
    import json

    classes = _checkpoint_classes()
    name = type(obj).__name__
    if name not in classes:
        raise TypeError(f"cannot checkpoint an object of type {name}")
    group.setncattr("class", name)
    if dataclasses.is_dataclass(obj):
        text = json.dumps(_plain(dataclasses.asdict(obj)))
        group.setncattr("fields", text)
        digest.update(text.encode())
        return
    scalars, generators = {}, {}
    for key, value in sorted(vars(obj).items()):
        if isinstance(value, np.ndarray):
            data = value.astype(np.uint8) if value.dtype == bool else value
            dims = []
            for i, n in enumerate(data.shape):
                dim = f"{key}_{i}"
                group.createDimension(dim, n)
                dims.append(dim)
            var = group.createVariable(key, data.dtype, tuple(dims))
            var.setncattr("dtype", str(value.dtype))
            if data.size:
                var[...] = data
            digest.update(key.encode() + np.ascontiguousarray(value).tobytes())
        elif isinstance(value, np.random.Generator):
            generators[key] = value.bit_generator.state
        elif type(value).__name__ in classes:
            _write_object(group.createGroup(key), value, digest)
        else:
            scalars[key] = _plain(value)
    for attr, content in (("scalars", scalars), ("generators", generators)):
        text = json.dumps(content, sort_keys=True)
        group.setncattr(attr, text)
        digest.update(text.encode())


def _check_layout(path, key, obj):
    """Refuse a Patch whose parameter or per-grain table is not of the layout the kernels read."""
    if type(obj).__name__ != "Patch":
        return
    from .layout import N_GCONST
    from .options import N_PARAMS

    if obj._par.shape != (N_PARAMS,) or obj._gconst.ndim != 2 or obj._gconst.shape[1] != N_GCONST:
        raise ValueError(f"checkpoint {path!r}: patch {key!r} has tables of another layout (parameters "
                         f"{obj._par.shape}, per-grain {obj._gconst.shape}; this package reads ({N_PARAMS},) "
                         f"and (grains, {N_GCONST}))")


def _read_object(group, digest):
    import json

    classes = _checkpoint_classes()
    name = group.getncattr("class")
    if name not in classes:
        raise ValueError(f"unknown class {name!r} in the checkpoint")
    cls = classes[name]
    if "fields" in group.ncattrs():
        text = group.getncattr("fields")
        digest.update(text.encode())
        return cls(**json.loads(text))
    obj = cls.__new__(cls)
    state = {}
    for key in sorted(set(group.variables) | set(group.groups)):
        if key in group.variables:
            var = group.variables[key]
            dtype = np.dtype(var.getncattr("dtype"))
            var.set_auto_mask(False)
            data = np.asarray(var[...]).astype(dtype) if var.size else np.zeros(var.shape, dtype=dtype)
            state[key] = np.ascontiguousarray(data)
            digest.update(key.encode() + state[key].tobytes())
        else:
            state[key] = _read_object(group.groups[key], digest)
    for attr in ("scalars", "generators"):
        text = group.getncattr(attr)
        digest.update(text.encode())
        for key, value in json.loads(text).items():
            if attr == "generators":
                rng = np.random.Generator(getattr(np.random, value["bit_generator"])())
                rng.bit_generator.state = value
                value = rng
            state[key] = value
    vars(obj).update(state)
    return obj


def save_checkpoint(path, objects, meta=None):
    """Write named objects (Patches and their parts) and a JSON-able ``meta`` dict to a netCDF checkpoint.

    The file is written beside ``path`` and moved into place when complete,
    so a failed save never leaves a half-written checkpoint.  A SHA-256 of
    the content is stored and checked on load.
    """
    import hashlib
    import json
    import os

    from . import __version__

    path = os.fspath(path)
    tmp = f"{path}.partial"
    digest = hashlib.sha256()
    try:
        with netCDF4.Dataset(tmp, "w") as nc:
            nc.setncattr("format", CHECKPOINT_FORMAT)
            nc.setncattr("format_version", CHECKPOINT_VERSION)
            nc.setncattr("package_version", __version__)
            text = json.dumps(_plain(meta or {}), sort_keys=True)
            nc.setncattr("meta", text)
            digest.update(text.encode())
            for key in sorted(objects):
                _write_object(nc.createGroup(key), objects[key], digest)
            nc.setncattr("sha256", digest.hexdigest())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def load_checkpoint(path):
    """Read a checkpoint written by :func:`save_checkpoint`: ``(objects, meta)``.

    Raises a ``ValueError`` naming the file for anything that is not a
    complete, unaltered checkpoint (truncated, corrupt, another format, a
    checksum that does not match its content).
    """
    import hashlib
    import json
    import os

    path = os.fspath(path)
    try:
        nc = netCDF4.Dataset(path, "r")
    except (OSError, RuntimeError) as err:
        raise ValueError(f"cannot read checkpoint {path!r} (truncated or not netCDF): {err}") from None
    try:
        with nc:
            if "format" not in nc.ncattrs() or nc.getncattr("format") != CHECKPOINT_FORMAT:
                raise ValueError(f"{path!r} is not a landlab_bedload_dns checkpoint")
            if int(nc.getncattr("format_version")) != CHECKPOINT_VERSION:
                raise ValueError(f"checkpoint {path!r} has format version {nc.getncattr('format_version')!r}, "
                                 f"this package reads {CHECKPOINT_VERSION}")
            digest = hashlib.sha256()
            text = nc.getncattr("meta")
            digest.update(text.encode())
            meta = json.loads(text)
            objects = {key: _read_object(nc.groups[key], digest) for key in sorted(nc.groups)}
            if nc.getncattr("sha256") != digest.hexdigest():
                raise ValueError(f"checkpoint {path!r} is corrupt: its checksum does not match its content")
        for key, obj in objects.items():
            _check_layout(path, key, obj)
    except ValueError:
        raise
    except (OSError, RuntimeError, KeyError, AttributeError, IndexError, TypeError) as err:
        raise ValueError(f"checkpoint {path!r} is corrupt or incomplete: {type(err).__name__}: {err}") from None
    return objects, meta
