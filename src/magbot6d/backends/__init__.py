"""Backends: the one interface through which motions and experiments reach a plant (simulated or real)."""

from magbot6d.backends.base import Backend, BackendState, SetpointBlock

__all__ = ["Backend", "BackendState", "SetpointBlock"]
