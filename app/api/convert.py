"""The one conversion between the API's JSON and the planner's types.

In: a checked :class:`~app.api.models.ScenarioIn` → :func:`planner.scenario_from_dict` (which owns defaults and
semantic checks) → :class:`planner.Scenario`, after the checks only a server needs: map files may be named
only inside the catalog's folders (no absolute paths, no ``..``), and a map or robot count over the service's
limits is refused before any work is spent on it. Out: :meth:`planner.PlanResult.to_dict` (the plan JSON),
job views, and saved scenarios in canonical form (:func:`planner.scenario_to_dict`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from planner import InputError, PlanResult, Scenario, scenario_from_dict, scenario_to_dict
from planner.result import to_jsonable

from ..service import JobState, JobView
from ..settings import Settings
from ..store import SavedScenario
from .models import ScenarioIn

__all__ = ["job_to_dict", "plan_to_dict", "saved_to_dict", "scenario_document", "scenario_from_request"]


def scenario_from_request(body: ScenarioIn, limits: Settings, map_dirs: Sequence[Path]) -> Scenario:
    """The planner's Scenario for a request body; InputError/ScenarioError (with ``field``) when it is wrong.

    ``limits``: the planning service's settings (``max_cells``, ``max_robots``); ``map_dirs``: where map files
    named in the request may be.
    """
    _check_size(body, limits)  # on the model: a body's copy (below) of a map over the limits costs memory too
    data = body.model_dump(exclude_unset=True, exclude_none=True)  # null and absent both mean "the default"
    spec = data["map"]
    if "path" in spec:
        _check_file(spec["path"], map_dirs, "map.path")
    if isinstance(spec.get("heightmap"), str):
        _check_file(spec["heightmap"], map_dirs, "map.heightmap")
    return scenario_from_dict(data, base_dir=None, map_dirs=tuple(map_dirs))


def scenario_document(scenario: Scenario) -> dict[str, Any]:
    """The canonical scenario JSON (what a saved scenario stores and returns)."""
    return to_jsonable(scenario_to_dict(scenario))


def plan_to_dict(result: PlanResult, *, diagnostics: bool = False) -> dict[str, Any]:
    """The plan JSON. Trajectories (a plan may hold millions of samples) are checked finite on their arrays
    instead of number by number, which cost the API process seconds a request."""
    doc = result.to_dict(diagnostics=diagnostics)
    robots = doc.pop("robots", None)
    out = to_jsonable(doc)
    if robots is not None:
        out["robots"] = [
            {**to_jsonable({k: v for k, v in r.items() if k != "trajectory"}), "trajectory": _finite(r, t.samples)}
            for r, t in zip(robots, result.trajectories, strict=True)
        ]
    return out


def _finite(robot: dict[str, Any], samples: Any) -> Any:
    return robot["trajectory"] if np.isfinite(samples).all() else to_jsonable(robot["trajectory"])


def job_to_dict(view: JobView, *, plan: bool = True, diagnostics: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {
        "id": view.id,
        "status": view.state.value,
        "progress": view.progress,
        "method": view.method,
        "scenario": view.scenario_name,
        "time_limit_s": view.time_limit_s,
        "created": view.created,
        "started": view.started,
        "finished": view.finished,
        "retries": view.retries,
    }
    if plan:
        out["best"] = to_jsonable(view.best)
        out["error"] = view.error
        done = view.state is JobState.DONE and view.result is not None
        out["plan"] = plan_to_dict(view.result, diagnostics=diagnostics) if done else None
    return out


def saved_to_dict(saved: SavedScenario) -> dict[str, Any]:
    out = {"id": saved.id, "name": saved.name, "robots": saved.robots, "created": saved.created}
    out["updated"] = saved.updated
    if saved.doc is not None:
        out["scenario"] = saved.doc
    return out


# ---------------------------------------------------------------------------------------------- checks
def _check_size(body: ScenarioIn, settings: Settings) -> None:
    """Refuse oversized requests before building the scenario (the service checks the built Scenario again).
    The body itself is at most ``max_body_bytes`` (``app/api/limits.py``) and its texts are bounded by the
    models; building the scenario is then cheap (its placement checks cost at most one distance transform of
    the map), and the expensive preprocessing happens in the worker, inside the job's time limit."""
    for field, rows in (("map", body.map.rows), ("map.heightmap", body.map.heightmap)):
        if isinstance(rows, list) and rows:
            cells = len(rows) * max(len(r) for r in rows)
            if cells > settings.max_cells:
                raise InputError(
                    f"the map has {cells} cells, this service plans on at most {settings.max_cells}", field=field
                )
    hidden = body.hidden_obstacles or ()
    if len(hidden) > settings.max_hidden_obstacles:
        raise InputError(
            f"{len(hidden)} hidden obstacles, this service takes at most {settings.max_hidden_obstacles}",
            field="hidden_obstacles",
        )
    if len(body.robots) > settings.max_robots:
        raise InputError(
            f"{len(body.robots)} robots, this service plans for at most {settings.max_robots}", field="robots"
        )


def _check_file(name: str, dirs: Sequence[Path], field: str) -> None:
    """A map file named in a request must be a relative path that stays inside the catalog's folders (the
    first folder holding it is the one :func:`planner.map_from_spec` will read)."""
    rel = PurePosixPath(name)
    if not name or rel.is_absolute() or ".." in rel.parts or "\\" in name or "\x00" in name:
        raise InputError(f"{_short(name)} must be a file name relative to the map folders (GET /api/maps)", field=field)
    for d in dirs:
        candidate = Path(d) / rel
        try:
            if candidate.is_file():
                if candidate.resolve().is_relative_to(Path(d).resolve()):
                    return
                break
        except OSError:  # e.g. a name too long for the file system
            break
    raise InputError(f"unknown map file {_short(name)} (GET /api/maps lists the shipped maps)", field=field)


def _short(name: str) -> str:
    return repr(name) if len(name) <= 80 else repr(name[:77] + "...")
