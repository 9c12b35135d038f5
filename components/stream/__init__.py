"""The water stream (paper section 4.1, algorithm A): ``stream.sph`` and ``stream.ballistic``; see
:mod:`.model` for the physics and the design."""

from .base import StreamBase
from .model import BallisticStream, SPHStream
from .params import ISOLATED, MAIN, SURFACE, SPHParameters, StreamParameters

__all__ = [
    "ISOLATED",
    "MAIN",
    "SURFACE",
    "BallisticStream",
    "SPHParameters",
    "SPHStream",
    "StreamBase",
    "StreamParameters",
]
