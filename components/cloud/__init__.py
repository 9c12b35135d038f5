"""cloud.stable-fluids: the spray cloud on a Stable Fluids voxel grid (paper §4.3, algorithm B4–B6);
see :mod:`.model`."""

from .model import StableFluidsCloud

__all__ = ["StableFluidsCloud"]
