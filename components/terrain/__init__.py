"""Terrain around the basin (the paper's Fig. 3): the wall behind the fall, the basin floor and pool,
and the block of rock in front of the basin whose width, height and front slope the paper varies.

Implementation ``basin-rock`` (:class:`BasinRockTerrain`) publishes one static output, ``solid``: a
:class:`BasinRockSolid` satisfying :class:`kegon.framework.core.SolidGeometry`.
"""

from __future__ import annotations

from .geometry import BasinRockSolid, build_pieces
from .model import BasinRockTerrain, RockParameters

__all__ = ["BasinRockSolid", "BasinRockTerrain", "RockParameters", "build_pieces"]
