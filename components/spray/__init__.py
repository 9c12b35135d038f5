"""Splashing spray (paper section 4.2, algorithm B2–B3): ``spray.drag-particles``; see :mod:`.model`."""

from .model import DragParticleSpray
from .params import SprayParameters

__all__ = ["DragParticleSpray", "SprayParameters"]
