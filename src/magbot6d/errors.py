"""The exception hierarchy of magbot6d.

Every error a user can provoke derives from :class:`Magbot6dError`, and every message says what was wrong and
how to fix it. ``OutOfWorkspace`` and ``ConfigError`` also derive from ``ValueError`` so that generic callers
that catch bad values keep working.
"""

from __future__ import annotations


class Magbot6dError(Exception):
    """Root of all magbot6d errors."""


class ConfigError(Magbot6dError, ValueError):
    """A plant description or a parameter is malformed (wrong type, unit, missing field)."""


class OutOfWorkspace(Magbot6dError, ValueError):
    """A pose or mover configuration lies outside what the mechanism or the plant allows.

    Attributes:
        limit: name of the violated limit, e.g. ``"platform z"`` or ``"mover1 tile bounds"``.
        value: the offending value in SI units (m, rad), or ``None`` where no scalar applies.
        bound: the bound that was crossed, in SI units, or ``None``.
        hint: how to get back inside the workspace.
    """

    def __init__(
        self,
        limit: str,
        message: str,
        *,
        value: float | None = None,
        bound: float | None = None,
        hint: str = "",
    ) -> None:
        self.limit = limit
        self.value = value
        self.bound = bound
        self.hint = hint
        full = message if not hint else f"{message}; {hint}"
        super().__init__(full)


class GuardViolation(OutOfWorkspace):
    """A sampled trajectory or plan leaves the workspace; ``time`` is the first offending instant in seconds and
    ``movers`` the (0-based) movers involved, where the guard knows them."""

    def __init__(self, time: float, cause: OutOfWorkspace, *, movers: tuple[int, ...] = ()) -> None:
        self.time = time
        self.cause = cause
        self.movers = tuple(int(k) for k in movers)
        super().__init__(
            cause.limit,
            f"the plan is refused at t = {time:.4f} s (nothing moved): {cause}",
            value=cause.value,
            bound=cause.bound,
        )


class SimulationError(Magbot6dError, RuntimeError):
    """The simulation became unstable or MuJoCo raised a warning (NaN, bad contact, solver failure)."""


class BackendError(Magbot6dError, RuntimeError):
    """A backend (simulation or real machine) failed to accept setpoints or deliver state."""
