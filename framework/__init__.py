"""kegon.framework: the coupling machinery. It knows no physics and never imports kegon.components."""

from .core import (GRAVITY, Component, Context, DataKind, Grid, KegonError, Parameters, Port,
                   ScenarioError, SimulationError, SolidGeometry, geometry, grid_field, param, particles,
                   readonly, scalar)

__all__ = ["GRAVITY", "Component", "Context", "DataKind", "Grid", "KegonError", "Parameters", "Port",
           "ScenarioError", "SimulationError", "SolidGeometry", "geometry", "grid_field", "param",
           "particles", "readonly", "scalar"]
