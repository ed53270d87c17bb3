"""The method registry: names → planners (:class:`MethodInfo`), in the order the CLI lists them.

A registry is built explicitly (nothing registers itself at import): :func:`planner.methods.default_registry`
holds the shipped planners, :func:`planner.solver.solve` runs one. The CLI's ``fleetplan methods`` and the
API's ``GET /api/methods`` list its names.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import InputError

if TYPE_CHECKING:
    from .base import Planner
    from .result import PlanResult
    from .scenario import Scenario

__all__ = ["LazyPlanner", "MethodInfo", "Registry"]


class LazyPlanner:
    """A planner imported on its first call: ``"module:attribute"``, and with ``args`` the attribute is a factory
    called with them once (e.g. ``auto``'s portfolio over the registry). Listing the methods thus imports no
    planner (and no numba); picklable (worker processes import it themselves)."""

    def __init__(self, target: str, *args: Any) -> None:
        self.target = target
        self.args = args
        self._planner: Planner | None = None

    def resolve(self) -> Planner:
        planner = self._planner
        if planner is None:
            module, attr = self.target.split(":")
            obj = getattr(importlib.import_module(module), attr)
            planner = self._planner = obj(*self.args) if self.args else obj
        return planner

    def __call__(self, scenario: Scenario, **kwargs: Any) -> PlanResult:
        return self.resolve()(scenario, **kwargs)

    def __getstate__(self) -> dict[str, Any]:
        return {"target": self.target, "args": self.args, "_planner": None}

    def __repr__(self) -> str:
        return f"LazyPlanner({self.target!r})"


@dataclass(frozen=True)
class MethodInfo:
    """A registered planner: name, entry point, one-line description, and its robot limit (None: none)."""

    name: str
    planner: Planner
    description: str
    max_robots: int | None = None

    def too_many(self, scenario: Scenario) -> str | None:
        """Why this method cannot take the scenario's robot count (its limit), or None when it can."""
        if self.max_robots is not None and scenario.n_robots > self.max_robots:
            return f"method {self.name!r} takes at most {self.max_robots} robots, the scenario has {scenario.n_robots}"
        return None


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
        take it; raises :class:`~planner.errors.InputError` otherwise (the limit in the message). Callers
        that queue work (the service) use this to answer requests at once; :func:`planner.solve` instead
        returns an ``unsolved`` result (:meth:`MethodInfo.too_many`): the scenario itself is valid."""
        info = self.get(method or scenario.method)
        why = info.too_many(scenario)
        if why is not None:
            raise InputError(why, field="robots")
        return info

    def __iter__(self) -> Iterator[MethodInfo]:
        return iter(self._methods.values())

    def __contains__(self, name: object) -> bool:
        return name in self._methods
