"""The atmosphere around the fall: moist-air density (eq 30) and buoyancy (eq 31) on the cloud grid.

Implementation ``vapor-density`` (:class:`VaporDensityAtmosphere`).
"""

from __future__ import annotations

from .formulas import ambient_column, moist_air_density, saturation_vapor_pressure
from .model import VaporDensityAtmosphere

__all__ = ["VaporDensityAtmosphere", "ambient_column", "moist_air_density", "saturation_vapor_pressure"]
