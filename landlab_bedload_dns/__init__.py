"""Grain-scale bedload transport after Schmeeckle & Nelson (2003), as a Landlab component."""

from .bed import GrainBed
from .component import BedloadDNS
from .patch import Patch, PatchResult
from .pockets import pocket_friction_angle

__all__ = ["BedloadDNS", "GrainBed", "Patch", "PatchResult", "pocket_friction_angle"]

try:
    from importlib.metadata import version as _version

    __version__ = _version("landlab_bedload_dns")
except Exception:  # pragma: no cover - not installed
    __version__ = "0+unknown"
