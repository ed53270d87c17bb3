"""The method registry: names → planners (:class:`MethodInfo`), in the order the CLI lists them.

A registry is built explicitly (nothing registers itself at import): :func:`planner.methods.default_registry`
holds the shipped planners, :func:`planner.solver.solve` runs one. The CLI's ``fleetplan methods`` and the
API's ``GET /api/methods`` list its names.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from .base import Planner
from .errors import InputError
from .scenario import Scenario

__all__ = ["MethodInfo", "Registry"]


@dataclass(frozen=True)
class MethodInfo:
    """A registered planner: name, entry point, one-line description, and its robot limit (None: none)."""

    name: str
    planner: Planner
    description: str
    max_robots: int | None = None


class Registry:
    """An ordered name → :class:`MethodInfo` map."""

    def __init__(self) -> None:
        self._methods: dict[str, MethodInfo] = {}

    def add(self, info: MethodInfo) -> None:
        if info.name in self._methods:
            raise ValueError(f"method {info.name!r} is already registered")
        self._methods[info.name] = info

    def names(self) -> list[str]:
        return list(self._methods)

    def get(self, name: str) -> MethodInfo:
        try:
            return self._methods[name]
        except KeyError:
            raise InputError(
                f"unknown method {name!r}; available: {', '.join(self._methods)}", field="method"
            ) from None

    def check(self, scenario: Scenario, method: str | None = None) -> MethodInfo:
        """The method that would plan ``scenario`` (default: the scenario's own), after checking that it can
        take it; raises :class:`~planner.errors.InputError` otherwise. Callers that queue work (the service)
        use this to answer bad requests at once."""
        info = self.get(method or scenario.method)
        if info.max_robots is not None and scenario.n_robots > info.max_robots:
            raise InputError(
                f"method {info.name!r} takes at most {info.max_robots} robots, the scenario has {scenario.n_robots}",
                field="robots",
            )
        return info

    def __iter__(self) -> Iterator[MethodInfo]:
        return iter(self._methods.values())

    def __contains__(self, name: object) -> bool:
        return name in self._methods
