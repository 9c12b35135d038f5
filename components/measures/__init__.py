"""Measures of the spray cloud per window (``analysis.cloud-measures``); see :mod:`.model`."""

from .model import CloudMeasures

__all__ = ["CloudMeasures"]
