"""kegon.framework: the coupling machinery. It knows no physics and never imports kegon.components."""

import os as _os

# numba's OpenMP threads busy-wait between parallel regions by default; on a shared 2-core machine that
# waiting took 3x the cloud's step time under load (measured). Passive waiting costs nothing when idle.
# Set before numba starts its thread pool; an explicit setting in the environment wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from .core import (GRAVITY, Component, Context, DataKind, EndOfSimulation, Grid, Interrupted, KegonError,
                   Parameters, Port, ScenarioError, SimulationError, SolidGeometry, geometry, grid_field, param,
                   particles, readonly, scalar)

__all__ = ["GRAVITY", "Component", "Context", "DataKind", "EndOfSimulation", "Grid", "Interrupted", "KegonError",
           "Parameters", "Port", "ScenarioError", "SimulationError", "SolidGeometry", "geometry", "grid_field",
           "param", "particles", "readonly", "scalar"]
