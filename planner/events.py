"""What happens to a fleet while it executes a plan: the typed events plan repair (:mod:`planner.replan`) takes.

Each event is a frozen dataclass with a JSON form (``to_dict`` / :func:`event_from_dict`); the ``kind`` field
names it in JSON (../shared/interfaces.md, "Plan repair on a job"). Cells are grid ``(row, col)``, positions
world ``(x, y)`` in metres, durations in seconds (docs/conventions.md).

* ``block_cells`` / ``free_cells``: obstacles added to or removed from the map the robots know.
* ``sensed``: hidden obstacle cells a robot sensed within ``sensor_range`` (Guo & Parker's map discrepancy);
  for planning the same as ``block_cells``, kept apart for the event log.
* ``set_goal``: a robot's new goal (moved to the centre of the cell holding it).
* ``delay``: a robot stands still at its position for ``duration`` seconds from t, then goes on.
* ``stop``: a robot stops at its position at t and stays there (its goal becomes that position) until a later
  ``set_goal``.
* ``add_robot`` / ``remove_robot``: a robot joins the fleet at its ``start`` at t, or leaves it at t.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from .errors import InputError
from .limits import MAX_RADIUS, MAX_SPEED, MAX_TIME_S, MIN_SPEED
from .scenario import Robot

__all__ = [
    "AddRobot",
    "BlockCells",
    "Delay",
    "Event",
    "EventError",
    "FreeCells",
    "RemoveRobot",
    "Sensed",
    "SetGoal",
    "Stop",
    "event_from_dict",
    "events_from_list",
]


class EventError(InputError):
    """An event that is malformed or does not fit the fleet (unknown robot, cell outside the map, ...).

    ``field`` is the event's path in the request (``events[2].cells``), ``robot`` the robot concerned.
    """

    def __init__(self, message: str, *, field: str | None = None, robot: str | None = None) -> None:
        super().__init__(message, field=field)
        self.robot = robot


Cells = tuple[tuple[int, int], ...]
MAX_CELL_INDEX = 1 << 31  # a row or column index past any map (the fleet's check says which map); < 2**63


@dataclass(frozen=True)
class BlockCells:
    """Cells ``(K, 2)`` (row, col) that became occupied."""

    cells: Cells
    kind: ClassVar[str] = "block_cells"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "cells": [list(c) for c in self.cells]}


@dataclass(frozen=True)
class FreeCells:
    """Cells ``(K, 2)`` (row, col) that became free."""

    cells: Cells
    kind: ClassVar[str] = "free_cells"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "cells": [list(c) for c in self.cells]}


@dataclass(frozen=True)
class Sensed:
    """Hidden obstacle cells ``robot`` sensed (within the scenario's ``sensor_range``)."""

    cells: Cells
    robot: str
    kind: ClassVar[str] = "sensed"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "robot": self.robot, "cells": [list(c) for c in self.cells]}


@dataclass(frozen=True)
class SetGoal:
    robot: str
    goal: tuple[float, float]
    kind: ClassVar[str] = "set_goal"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "robot": self.robot, "goal": list(self.goal)}


@dataclass(frozen=True)
class Delay:
    robot: str
    duration: float
    kind: ClassVar[str] = "delay"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "robot": self.robot, "duration": self.duration}


@dataclass(frozen=True)
class Stop:
    robot: str
    kind: ClassVar[str] = "stop"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "robot": self.robot}


@dataclass(frozen=True)
class AddRobot:
    """A robot joining at its start; a radius of 0 means the default (0.35 · map resolution)."""

    robot: Robot
    kind: ClassVar[str] = "add_robot"

    def to_dict(self) -> dict[str, Any]:
        r = self.robot
        out: dict[str, Any] = {"id": r.id, "start": list(r.start), "goal": list(r.goal), "speed": r.speed}
        if r.radius > 0:
            out["radius"] = r.radius
        return {"kind": self.kind, "robot": out}


@dataclass(frozen=True)
class RemoveRobot:
    robot: str
    kind: ClassVar[str] = "remove_robot"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "robot": self.robot}


Event = BlockCells | FreeCells | Sensed | SetGoal | Delay | Stop | AddRobot | RemoveRobot
_KINDS: dict[str, type] = {
    c.kind: c for c in (BlockCells, FreeCells, Sensed, SetGoal, Delay, Stop, AddRobot, RemoveRobot)
}


def events_from_list(items: Any, *, where: str = "events") -> tuple[Event, ...]:
    """A JSON list of events → typed events; EventError names the first bad one."""
    if not isinstance(items, list):
        raise EventError("must be a list of events", field=where)
    return tuple(event_from_dict(d, where=f"{where}[{k}]") for k, d in enumerate(items))


def event_from_dict(d: Any, *, where: str = "event") -> Event:
    """One event's JSON object → its dataclass (EventError naming the field otherwise)."""
    if not isinstance(d, Mapping):
        raise EventError("must be an object with a 'kind'", field=where)
    kind = d.get("kind")
    cls = _KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise EventError(f"unknown event kind {kind!r} (one of {', '.join(_KINDS)})", field=f"{where}.kind")
    if cls in (BlockCells, FreeCells):
        return cls(_cells(d, where))
    if cls is AddRobot:
        return AddRobot(_robot(d.get("robot"), f"{where}.robot"))
    robot = d.get("robot")
    if not isinstance(robot, str) or not robot:
        raise EventError("must be a robot id", field=f"{where}.robot")
    if cls is Sensed:
        return Sensed(_cells(d, where), robot)
    if cls is SetGoal:
        return SetGoal(robot, _point(d.get("goal"), f"{where}.goal", robot))
    if cls is Delay:
        v = d.get("duration")
        if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and 0 <= v <= MAX_TIME_S):
            raise EventError(
                f"must be a number of seconds in [0, {MAX_TIME_S:g}], got {v!r}", field=f"{where}.duration", robot=robot
            )
        return Delay(robot, float(v))
    return cls(robot)


def _cells(d: Mapping[str, Any], where: str) -> Cells:
    items = d.get("cells")
    if not isinstance(items, list) or not items:
        raise EventError("must be a non-empty list of [row, col] cells", field=f"{where}.cells")
    out = []
    for k, c in enumerate(items):
        ok = isinstance(c, list | tuple) and len(c) == 2
        ok = ok and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < MAX_CELL_INDEX for v in c)
        if not ok:
            raise EventError(
                f"must be a [row, col] pair of integers in [0, {MAX_CELL_INDEX}), got {_short(c)}",
                field=f"{where}.cells[{k}]",
            )
        out.append((int(c[0]), int(c[1])))
    return tuple(out)


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def _point(v: Any, where: str, robot: str | None = None) -> tuple[float, float]:
    ok = isinstance(v, list | tuple) and len(v) == 2
    ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    if not ok:
        raise EventError(f"must be a finite [x, y] point, got {v!r}", field=where, robot=robot)
    return (float(v[0]), float(v[1]))


def _robot(v: Any, where: str) -> Robot:
    if not isinstance(v, Mapping) or not isinstance(v.get("id"), str) or not v["id"]:
        raise EventError("must be a robot object with an 'id', 'start' and 'goal'", field=where)
    rid = v["id"]
    start, goal = _point(v.get("start"), f"{where}.start", rid), _point(v.get("goal"), f"{where}.goal", rid)
    nums = {}
    for key in ("radius", "speed"):
        x = v.get(key)
        if x is None:
            continue
        lo, hi = (0.0, MAX_RADIUS) if key == "radius" else (MIN_SPEED, MAX_SPEED)
        if (
            isinstance(x, bool)
            or not isinstance(x, int | float)
            or not ((math.isfinite(x) and lo < x <= hi) or x == lo > 0)
        ):
            what = f"({lo:g}, {hi:g}]" if lo == 0 else f"[{lo:g}, {hi:g}]"
            raise EventError(f"must be a number in {what}, got {x!r}", field=f"{where}.{key}", robot=rid)
        nums[key] = float(x)
    return Robot(rid, start, goal, nums.get("radius", 0.0), nums.get("speed", 1.0))
