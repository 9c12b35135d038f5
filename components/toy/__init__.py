"""Toy components with exact answers, for testing the coupling machinery; see :mod:`.model`."""

from .model import LinearODE, Sink, Source

__all__ = ["LinearODE", "Sink", "Source"]
