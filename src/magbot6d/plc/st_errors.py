"""The ST interpreter's exceptions: the errors it raises to its callers (:class:`StError` and its kinds) and the
signals that carry RETURN and EXIT (and a struct waiting on another) through the Python stack."""

from __future__ import annotations


class StError(Exception):
    """An error while loading or running Structured Text."""


class StUnsupported(StError):
    """A construct outside the interpreter's subset."""


class StUndefined(StError):
    """Behaviour TwinCAT leaves undefined or traps (NaN to integer, NULL dereference, bounds, division by 0)."""


# ---------------------------------------------------------------------------------------------- control flow
class _Return(Exception):
    pass


class _Exit(Exception):
    pass


class _Pending(Exception):
    pass
