"""Exception types of the planning library.

One family, so that callers (the CLI and the REST API) map failures to exit codes and HTTP statuses in
one place: :class:`InputError` is the caller's fault (exit 1, HTTP 422), :class:`NoPathError` and a
non-solved :class:`~planner.result.PlanResult` are honest "cannot" answers, :class:`BudgetError` is a table a
planner would need beyond its memory budget (``planner/limits.py``; :func:`planner.solve` makes it an
``unsolved`` result), :class:`PlanViolation` is what the validator raises for an unsafe or incomplete plan.
"""

from __future__ import annotations

__all__ = [
    "BudgetError",
    "FleetplanError",
    "InputError",
    "MapFormatError",
    "NoPathError",
    "PlanViolation",
    "ScenarioError",
]


class FleetplanError(Exception):
    """Base class of every error this library raises on purpose."""


class InputError(FleetplanError, ValueError):
    """Bad input: a file, a field or a value the caller gave is wrong.

    ``field`` is a dotted path into the scenario (``"robots[1].start"``) when one applies.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class MapFormatError(InputError):
    """A map, heightmap or benchmark file that cannot be read; names the file and, where known, the line."""

    def __init__(self, path: str, message: str, *, line: int | None = None) -> None:
        where = f"{path}:{line}" if line is not None else str(path)
        super().__init__(f"{where}: {message}")
        self.path = str(path)
        self.line = line
        self.detail = message


class ScenarioError(InputError):
    """A scenario that is malformed or inconsistent (names the robot and the field)."""

    def __init__(self, message: str, *, field: str | None = None, robot: str | None = None) -> None:
        super().__init__(message, field=field)
        self.robot = robot


class NoPathError(FleetplanError):
    """No collision-free path exists (every path costs at least ρ, i.e. crosses an inflated obstacle)."""

    def __init__(self, message: str, *, robot: str | None = None) -> None:
        super().__init__(message)
        self.robot = robot


class BudgetError(FleetplanError):
    """A table the planner would need is larger than its memory budget (``planner/limits.py``): the method
    cannot take this problem (not a proof that it has no plan). Raised before the table is allocated."""

    def __init__(self, what: str, needed: int, budget: int, *, hint: str = "") -> None:
        self.what, self.needed, self.budget = what, int(needed), int(budget)
        super().__init__(
            f"{what} would need {self.needed:,} entries, more than this planner's budget of {self.budget:,} "
            f"(planner/limits.py){'; ' + hint if hint else ''}"
        )


class PlanViolation(FleetplanError):
    """The validator's verdict on a plan: who, when, and what is wrong.

    ``robots`` holds the id(s) involved, ``time`` the instant (s) of the violation or ``None`` for a format
    problem that has no time.
    """

    def __init__(self, what: str, *, robots: tuple[str, ...] = (), time: float | None = None) -> None:
        self.what = what
        self.robots = tuple(robots)
        self.time = time
        super().__init__(str(self))

    def __str__(self) -> str:
        who = " and ".join(self.robots) if self.robots else "plan"
        when = f" at t={self.time:.6g} s" if self.time is not None else ""
        return f"{who}{when}: {self.what}"
