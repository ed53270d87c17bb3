"""The coordination planner's diagnostics: one typed, frozen record with a JSON form.

What the scene draws (the diagram's regions, the schedule, the conflict stretches of each path) and what the
API returns (``?diagnostics=true``) is this record, ``PlanResult.diagnostics["coordination"]``;
:meth:`CoordinationDiagnostics.to_json` is its JSON form and :meth:`CoordinationDiagnostics.from_json`
reads it back, checking it::

    {"robots": [ids], "dt": Δt, "step_length": {id: m}, "steps": {id: K_i}, "paths": {id: [[x, y], ...]},
     "regions": [{"robots": [id_i, id_j], "lo": [k_i0, k_j0], "mask": ["0110...", ...]}],
     "conflict_intervals": {id: [[s0, s1], ...]}, "candidates": [{...}], "executor": "...",
     "schedule": [[k_1..k_N], ...], "selected": id, "optimal_on_lattice": bool, "independent": bool}

(mask rows over k_i from k_i0, one character per k_j from k_j0, "1" = collision).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..result import Status

__all__ = ["CandidateReport", "CoordinationDiagnostics", "DiagnosticsFormatError", "RegionReport"]


class DiagnosticsFormatError(InputError):
    """JSON that does not follow the coordination-diagnostics format; the message says which part."""


def _readonly(a: npt.ArrayLike, dtype: type) -> npt.NDArray[Any]:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class RegionReport:
    """One pairwise collision region: ``robots`` (i, j), the lattice offset ``lo`` = (k_i0, k_j0) and ``mask``
    ``(A, B)`` bool over (k_i0 + a, k_j0 + b), True where the pair collides."""

    robots: tuple[str, str]
    lo: tuple[int, int]
    mask: npt.NDArray[np.bool_]

    def __post_init__(self) -> None:
        object.__setattr__(self, "mask", _readonly(self.mask, bool))

    def to_json(self) -> dict[str, Any]:
        rows = np.where(self.mask, ord("1"), ord("0")).astype(np.uint8).reshape(self.mask.shape)
        return {
            "robots": list(self.robots),
            "lo": [int(self.lo[0]), int(self.lo[1])],
            "mask": [row.tobytes().decode("ascii") for row in rows],
        }

    @classmethod
    def from_json(cls, data: Any, k: int) -> RegionReport:
        try:
            a, b = (str(x) for x in data["robots"])
            lo = (int(data["lo"][0]), int(data["lo"][1]))
            rows = list(data["mask"])
            width = len(rows[0]) if rows else 0
            if any(len(row) != width or set(row) - {"0", "1"} for row in rows):
                raise ValueError("mask rows must be equally long strings of 0 and 1")
            mask = np.array([[ch == "1" for ch in row] for row in rows], dtype=bool).reshape(len(rows), width)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise DiagnosticsFormatError(f"regions[{k}] is malformed ({exc})") from None
        if min(lo) < 0:
            raise DiagnosticsFormatError(f"regions[{k}].lo must be >= 0, got {list(lo)}")
        return cls((a, b), lo, mask)


@dataclass(frozen=True)
class CandidateReport:
    """One robot's broadcast candidate (distributed selection); ``owner`` None: the search had no owner.
    ``optimal_on_lattice``: its schedule is proven optimal on coordination's own diagram (the fixed paths,
    the time step and the inflated collision regions), not among all plans."""

    owner: str | None
    status: Status
    performance_index: float | None
    expanded: int
    generated: int
    memory_bytes: int
    time_s: float
    cost: float | None
    lower_bound: float
    optimal_on_lattice: bool
    reason: str | None

    def to_json(self) -> dict[str, Any]:
        return {
            "owner": self.owner,
            "status": self.status.value,
            "performance_index": self.performance_index,
            "expanded": self.expanded,
            "generated": self.generated,
            "memory_bytes": self.memory_bytes,
            "time_s": self.time_s,
            "cost": self.cost,
            "lower_bound": self.lower_bound,
            "optimal_on_lattice": self.optimal_on_lattice,
            "reason": self.reason,
        }

    @classmethod
    def from_json(cls, data: Any, k: int) -> CandidateReport:
        def number(v: Any) -> float | None:
            return None if v is None else float(v)

        try:
            return cls(
                owner=None if data.get("owner") is None else str(data["owner"]),
                status=Status(data["status"]),
                performance_index=number(data.get("performance_index")),
                expanded=int(data.get("expanded", 0)),
                generated=int(data.get("generated", 0)),
                memory_bytes=int(data.get("memory_bytes", 0)),
                time_s=float(data.get("time_s", 0.0)),
                cost=number(data.get("cost")),
                lower_bound=float("inf") if data.get("lower_bound") is None else float(data["lower_bound"]),
                optimal_on_lattice=bool(data.get("optimal_on_lattice", data.get("optimal", False))),
                reason=None if data.get("reason") is None else str(data["reason"]),
            )
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise DiagnosticsFormatError(f"candidates[{k}] is malformed ({exc!r})") from None


@dataclass(frozen=True, eq=False)
class CoordinationDiagnostics:
    """What the coordination planner knows about its answer.

    Attributes:
        robots: the robots, in diagram axis order (N of them).
        dt: Δt, seconds per schedule row.
        step_length: robot id → metres of path per lattice step (ℓ_i).
        steps: robot id → K_i, the last lattice index of its axis.
        paths: robot id → ``(M, 2)`` world polyline the steps are measured along.
        regions: the non-empty pairwise collision regions.
        conflict_intervals: robot id → arc-length intervals (m) of its path inside some region.
        schedule: ``(T + 1, N)`` int64 lattice points, row t at t·Δt; ``(0, N)`` without a schedule.
        candidates: every robot's candidate (empty when the deadlock test ruled the search out).
        selected: the robot whose candidate was chosen (None if none).
        executor: where the candidates ran (None when no search ran).
        optimal_on_lattice: the returned schedule is proven optimal on this diagram (fixed paths, Δt,
            inflated regions); not a claim about all plans.
        independent: the robots' own paths at full speed were already collision-free (validated), so that
            plan was returned without a search (its schedule: every robot moves at every step).
    """

    robots: tuple[str, ...]
    dt: float
    step_length: Mapping[str, float]
    steps: Mapping[str, int]
    paths: Mapping[str, npt.NDArray[np.float64]]
    regions: tuple[RegionReport, ...] = ()
    conflict_intervals: Mapping[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    schedule: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))
    candidates: tuple[CandidateReport, ...] = ()
    selected: str | None = None
    executor: str | None = None
    optimal_on_lattice: bool = False
    independent: bool = False

    def __post_init__(self) -> None:
        n = len(self.robots)
        sched = np.asarray(self.schedule, dtype=np.int64)
        if sched.size == 0:
            sched = np.zeros((0, n), dtype=np.int64)
        object.__setattr__(self, "robots", tuple(self.robots))
        object.__setattr__(self, "schedule", _readonly(sched, np.int64))
        object.__setattr__(self, "paths", {k: _readonly(v, np.float64).reshape(-1, 2) for k, v in self.paths.items()})

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "robots": list(self.robots),
            "dt": self.dt,
            "step_length": dict(self.step_length),
            "steps": dict(self.steps),
            "paths": {rid: p.tolist() for rid, p in self.paths.items()},
            "regions": [r.to_json() for r in self.regions],
            "conflict_intervals": {rid: [list(iv) for iv in ivs] for rid, ivs in self.conflict_intervals.items()},
            "candidates": [c.to_json() for c in self.candidates],
        }
        if self.executor is not None:
            out["executor"] = self.executor
        out["schedule"] = self.schedule.tolist()
        out["selected"] = self.selected
        out["optimal_on_lattice"] = self.optimal_on_lattice
        out["independent"] = self.independent
        return out

    @classmethod
    def from_json(cls, data: Any) -> CoordinationDiagnostics:
        """Read the JSON form back; raises :class:`DiagnosticsFormatError` naming the bad part."""
        if not isinstance(data, Mapping):
            raise DiagnosticsFormatError("the coordination diagnostics are not an object")
        try:
            ids = tuple(str(r) for r in data["robots"])
            steps = {rid: int(data["steps"][rid]) for rid in ids}
            step_length = {rid: float(data["step_length"][rid]) for rid in ids}
            dt = float(data["dt"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DiagnosticsFormatError(f"robots, steps, step_length or dt missing or malformed ({exc!r})") from None
        if not dt > 0:
            raise DiagnosticsFormatError(f"dt must be positive, got {dt}")
        regions = tuple(RegionReport.from_json(r, k) for k, r in enumerate(data.get("regions") or []))
        sched = np.asarray(data.get("schedule") or np.zeros((0, len(ids))), dtype=np.int64)
        if sched.ndim != 2 or sched.shape[1] != len(ids):
            raise DiagnosticsFormatError(f"schedule must have shape (T + 1, {len(ids)}), got {sched.shape}")
        intervals = {
            str(rid): tuple((float(a), float(b)) for a, b in ivs)
            for rid, ivs in (data.get("conflict_intervals") or {}).items()
        }
        raw_paths = data.get("paths") or {}
        paths = {str(rid): np.asarray(p, dtype=np.float64).reshape(-1, 2) for rid, p in raw_paths.items()}
        candidates = tuple(CandidateReport.from_json(c, k) for k, c in enumerate(data.get("candidates") or []))
        sel, ex = data.get("selected"), data.get("executor")
        return cls(
            ids, dt, step_length, steps, paths, regions, intervals, sched, candidates,
            None if sel is None else str(sel), None if ex is None else str(ex),
            bool(data.get("optimal_on_lattice", False)), bool(data.get("independent", False)),
        )  # fmt: skip
