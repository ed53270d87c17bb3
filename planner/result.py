"""The planner output: :class:`PlanResult` (status, trajectories, metrics, diagnostics) and its JSON form.

JSON per ../shared/interfaces.md ("Plan JSON"). A trajectory is a list of ``[t, x, y]`` samples, t strictly
increasing from 0; between samples the robot moves on the straight segment at constant speed; after its last
sample it stays there (at its goal).

Metrics: arrival time T_i is the time from which the robot stays at its goal for good (the MAPF "last
reaches its goal"); idle time I_i is the time before arrival not spent moving at cruise speed,
Σ (Δt − length/speed) over the segments, which is exactly the halted time for move-or-halt profiles;
makespan = max T_i, sum of costs = Σ T_i, Γ = γ1·max T_i + γ2·Σ I_i.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from .errors import InputError
from .geometry import polyline_length, segment_lengths
from .scenario import Scenario, Weights

__all__ = ["JsonForm", "Metrics", "PlanResult", "Status", "Trajectory", "compute_metrics", "to_jsonable"]


class Status(enum.StrEnum):
    """``infeasible`` is a proof that no plan exists; ``unsolved``: the method found none without such a proof
    (an incomplete method out of options, or a proof only for its own restricted problem); ``timeout``: the
    time limit ended the search."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    TIMEOUT = "timeout"
    UNSOLVED = "unsolved"


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One robot's timed path.

    Attributes:
        robot_id: the scenario's robot id.
        radius: disc radius (m).
        speed: the robot's top speed (m/s).
        samples: ``(K, 3)`` float64 rows ``[t, x, y]``, K >= 1.
    """

    robot_id: str
    radius: float
    speed: float
    samples: npt.NDArray[np.float64]

    def __post_init__(self) -> None:
        s = np.asarray(self.samples, dtype=np.float64)
        if s.ndim != 2 or s.shape[1] != 3 or s.shape[0] < 1:
            raise ValueError(f"trajectory of {self.robot_id!r}: samples must have shape (K, 3), got {s.shape}")
        s = np.array(s, copy=True)
        s.setflags(write=False)
        object.__setattr__(self, "samples", s)

    @classmethod
    def adopt(cls, robot_id: str, radius: float, speed: float, samples: npt.NDArray[np.float64]) -> Trajectory:
        """A trajectory on ``samples`` without a copy or checks: for code that builds many at once from one
        array it made (a ``(K, 3)`` float64 block, times increasing) and never writes again."""
        out = object.__new__(cls)
        view = samples.view()
        view.setflags(write=False)
        for name, value in (("robot_id", robot_id), ("radius", radius), ("speed", speed), ("samples", view)):
            object.__setattr__(out, name, value)
        return out

    @property
    def times(self) -> npt.NDArray[np.float64]:
        return self.samples[:, 0]

    @property
    def xy(self) -> npt.NDArray[np.float64]:
        return self.samples[:, 1:]

    def position_at(self, t: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``(..., 2)`` positions at times ``t`` (held at the ends)."""
        tt = np.asarray(t, dtype=np.float64)
        return np.stack([np.interp(tt, self.times, self.xy[:, 0]), np.interp(tt, self.times, self.xy[:, 1])], -1)

    @property
    def arrival_time(self) -> float:
        """Time from which the robot rests at its last sample for good."""
        xy = self.xy
        moving = np.flatnonzero(np.any(np.abs(np.diff(xy, axis=0)) > 1e-12, axis=1))
        return float(self.times[moving[-1] + 1]) if moving.size else 0.0

    @property
    def idle_time(self) -> float:
        """Time before arrival not spent moving at cruise speed (halted time, for move-or-halt profiles)."""
        t_arr = self.arrival_time
        dt = np.diff(self.times)
        length = segment_lengths(self.xy)
        before = self.times[1:] <= t_arr + 1e-12
        lost = dt - length / self.speed
        lost = np.where(lost > 1e-9 * np.maximum(dt, 1.0), lost, 0.0)  # rounding, not halting
        return float(lost[before].sum())

    @property
    def length(self) -> float:
        return polyline_length(self.xy)


@dataclass(frozen=True)
class Metrics:
    """Plan quality; times in seconds."""

    performance_index: float
    makespan: float
    sum_of_costs: float
    total_idle_time: float
    planning_time_s: float = 0.0


def compute_metrics(trajectories: Sequence[Trajectory], weights: Weights, planning_time_s: float = 0.0) -> Metrics:
    arrivals = [t.arrival_time for t in trajectories]
    makespan = max(arrivals, default=0.0)
    idle = float(sum(t.idle_time for t in trajectories))
    return Metrics(
        performance_index=weights.performance_index(makespan, idle),
        makespan=makespan,
        sum_of_costs=float(sum(arrivals)),
        total_idle_time=idle,
        planning_time_s=planning_time_s,
    )


@dataclass(frozen=True, eq=False)
class PlanResult:
    """What every planner returns. Anything but ``SOLVED`` has a human-readable ``reason``; ``note`` is an
    optional remark for the user (e.g. why ``auto`` chose the method that ran)."""

    status: Status
    method: str
    reason: str | None = None
    trajectories: tuple[Trajectory, ...] = ()
    metrics: Metrics | None = None
    diagnostics: Mapping[str, Any] = field(default_factory=dict)
    note: str | None = None

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    @classmethod
    def success(
        cls,
        scenario: Scenario,
        method: str,
        trajectories: Sequence[Trajectory],
        *,
        planning_time_s: float = 0.0,
        diagnostics: Mapping[str, Any] | None = None,
    ) -> PlanResult:
        trajs = tuple(trajectories)
        return cls(
            Status.SOLVED,
            method,
            None,
            trajs,
            compute_metrics(trajs, scenario.weights, planning_time_s),
            dict(diagnostics or {}),
        )

    @classmethod
    def failure(
        cls, status: Status, method: str, reason: str, *, diagnostics: Mapping[str, Any] | None = None
    ) -> PlanResult:
        if status is Status.SOLVED:
            raise ValueError("a failure needs a non-solved status")
        return cls(status, method, reason, (), None, dict(diagnostics or {}))

    def with_planning_time(self, seconds: float) -> PlanResult:
        m = self.metrics
        return replace(self, metrics=replace(m, planning_time_s=seconds) if m else None)

    def with_diagnostics(self, **extra: Any) -> PlanResult:
        return replace(self, diagnostics={**self.diagnostics, **extra})

    # ------------------------------------------------------------------ JSON
    def to_dict(self, *, diagnostics: bool = False) -> dict[str, Any]:
        """The plan JSON object; ``diagnostics=True`` adds the planner's diagnostics (an extension)."""
        out: dict[str, Any] = {"status": self.status.value, "method": self.method, "reason": self.reason}
        if self.note:
            out["note"] = self.note
        if self.metrics is not None:
            m = self.metrics
            out["metrics"] = {
                "performance_index": m.performance_index,
                "makespan": m.makespan,
                "sum_of_costs": m.sum_of_costs,
                "total_idle_time": m.total_idle_time,
                "planning_time_s": m.planning_time_s,
            }
        if self.trajectories:
            out["robots"] = [
                {
                    "id": t.robot_id,
                    "radius": t.radius,
                    "speed": t.speed,
                    "arrival_time": t.arrival_time,
                    "idle_time": t.idle_time,
                    "trajectory": t.samples.tolist(),
                }
                for t in self.trajectories
            ]
        if diagnostics and self.diagnostics:
            out["diagnostics"] = to_jsonable(self.diagnostics)
        return out

    @classmethod
    def from_dict(cls, data: Any) -> PlanResult:
        """Plan JSON → PlanResult (for ``fleetplan validate``); raises InputError on malformed input."""
        if not isinstance(data, Mapping):
            raise InputError("a plan must be a JSON object")
        try:
            status = Status(data.get("status"))
        except ValueError:
            raise InputError(
                f"unknown status {data.get('status')!r} (one of {[s.value for s in Status]})", field="status"
            ) from None
        trajs = []
        robots = data.get("robots", [])
        if not isinstance(robots, list):
            raise InputError("must be a list", field="robots")
        for i, r in enumerate(robots):
            where = f"robots[{i}]"
            if not isinstance(r, Mapping) or "id" not in r or "trajectory" not in r:
                raise InputError("needs 'id' and 'trajectory'", field=where)
            try:
                samples = np.asarray(r["trajectory"], dtype=np.float64)
                trajs.append(
                    Trajectory(str(r["id"]), float(r.get("radius", 0.0)), float(r.get("speed", math.inf)), samples)
                )
            except (TypeError, ValueError) as exc:
                raise InputError(f"bad trajectory: {exc}", field=f"{where}.trajectory") from None
        metrics = None
        if isinstance(data.get("metrics"), Mapping):
            m = data["metrics"]
            try:
                metrics = Metrics(**{k: float(m[k]) for k in Metrics.__dataclass_fields__ if k in m})
            except TypeError:
                metrics = None
        note = data.get("note") if isinstance(data.get("note"), str) else None
        return cls(status, str(data.get("method", "")), data.get("reason"), tuple(trajs), metrics, {}, note)


@runtime_checkable
class JsonForm(Protocol):
    """A typed value that crosses a layer (e.g. a planner's diagnostics) and has a JSON form."""

    def to_json(self) -> Any: ...


def to_jsonable(obj: Any) -> Any:
    """Numpy arrays and scalars → lists and Python numbers, recursively; non-finite floats → None; a
    :class:`JsonForm` → its JSON form."""
    # Plain values first, by exact type: a plan's trajectories are millions of them, and the runtime Protocol
    # check below costs tens of microseconds a call.
    kind = type(obj)
    if kind is float:
        return obj if math.isfinite(obj) else None
    if kind is str or kind is int or kind is bool or obj is None:
        return obj
    if kind is list or kind is tuple:
        return [to_jsonable(v) for v in obj]
    if kind is np.ndarray and obj.dtype.kind in "biuf":
        if obj.dtype.kind != "f" or np.isfinite(obj).all():
            return obj.tolist()
        return to_jsonable(obj.tolist())
    if isinstance(obj, JsonForm):
        return to_jsonable(obj.to_json())
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, enum.Enum):
        return obj.value
    return obj
