"""The Backend protocol (kept here for existing imports): it lives with the cell, :mod:`magbot6d.cell.backend`,
below both the motion planning and the backends, so neither imports the other for it."""

from magbot6d.cell.backend import Backend, BackendState, FloatArray, SetpointBlock

__all__ = ["Backend", "BackendState", "FloatArray", "SetpointBlock"]
