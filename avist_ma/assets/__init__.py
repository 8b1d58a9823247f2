"""What exists in the world, as data: spacecraft morphologies and target meshes."""

from avist_ma.assets.spacecraft import MORPHOLOGIES, Morphology, get_morphology

__all__ = ["MORPHOLOGIES", "Morphology", "get_morphology"]
