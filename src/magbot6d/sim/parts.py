"""The MagBot's parts (shapes, mass shares): defined MuJoCo-free in :mod:`magbot6d.mechanism.parts`."""

from magbot6d.mechanism.parts import MASS_SHARES, PART_COUNTS, SHAPES, PartShapes, part_masses

__all__ = ["MASS_SHARES", "PART_COUNTS", "SHAPES", "PartShapes", "part_masses"]
