"""Request and response models of the REST API: the shapes of ../shared/interfaces.md, for OpenAPI.

These models describe and type-check the JSON at the edge (strict types: a number is a JSON number, NaN and
infinities are refused); they do not decide what a valid scenario is. ``app/api/convert.py`` hands the checked
JSON to :func:`planner.scenario_from_dict`, which owns the defaults and the semantic checks (inside the map, not
in an obstacle, unique ids, ...), so the scenario contract lives in one place. Defaults shown here document
that function's defaults (a test keeps them equal). The numeric bounds here are the physical bounds of
``planner/limits.py`` (which the scenario checks again), so that the OpenAPI schema documents them; the bounds
that relate two fields (a radius of at least 1 % of the resolution, speeds at most 100 times apart) are in the
descriptions and checked when the scenario is built.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, StringConstraints, model_validator

from planner import limits
from planner.scenario import MAX_WEIGHT

__all__ = [
    "CatalogEntryOut",
    "CatalogItemOut",
    "HealthOut",
    "JobCreatedOut",
    "JobOut",
    "JobSummaryOut",
    "MapIn",
    "MessageOut",
    "MethodOut",
    "PlanOut",
    "RobotIn",
    "SavedScenarioOut",
    "SavedScenarioSummaryOut",
    "ScenarioIn",
    "WeightsIn",
]

#: Longest texts a request may hold (characters); longer ones are a 422 before any other work.
MAX_NAME = 200
MAX_ID = 64
MAX_METHOD = 64
MAX_PATH = 255
MAX_ROW = 1 << 20  # the real bound on a map is the service's max_cells


def free_form_texts(value: Any, *, max_length: int = MAX_NAME, depth: int = 0) -> Any:
    """For a free-form JSON field (a list of dicts): every string in it must be encodable as UTF-8 and at most
    ``max_length`` characters long, like the typed text fields; ValueError (a 422) otherwise."""
    if isinstance(value, str):
        if len(value) > max_length:
            raise ValueError(f"a text of {len(value)} characters; at most {max_length}")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise ValueError("a text that is not valid UTF-8 (a lone surrogate)") from None
    elif depth > 16:
        raise ValueError("nested too deep")
    elif isinstance(value, dict):
        for k, v in value.items():
            free_form_texts(k, max_length=max_length, depth=depth + 1)
            free_form_texts(v, max_length=max_length, depth=depth + 1)
    elif isinstance(value, list):
        for v in value:
            free_form_texts(v, max_length=max_length, depth=depth + 1)
    return value


# Every text field of a request is a constrained string: pydantic checks that a constrained string is encodable
# as UTF-8, so a lone surrogate (from a ``\ud800`` escape, which no database, log or response can hold) is a 422
# ``string_unicode`` (a test sends a surrogate to each field).
Name = Annotated[str, StringConstraints(max_length=MAX_NAME)]
RobotId = Annotated[str, StringConstraints(min_length=1, max_length=MAX_ID)]
MethodName = Annotated[str, StringConstraints(max_length=MAX_METHOD)]
FileName = Annotated[str, StringConstraints(max_length=MAX_PATH)]
Row = Annotated[str, StringConstraints(min_length=1, max_length=MAX_ROW)]  # an empty row is never a map's
Num = Annotated[float, Strict()]  # a JSON number (an integer is fine); not a string, not a boolean
Coordinate = Annotated[float, Strict(), Field(ge=-limits.MAX_COORDINATE, le=limits.MAX_COORDINATE)]
Point = Annotated[list[Coordinate], Field(min_length=2, max_length=2, description="world [x, y] in m")]
Height = Annotated[float, Strict(), Field(ge=-limits.MAX_HEIGHT, le=limits.MAX_HEIGHT)]
Weight = Annotated[float, Strict(), Field(ge=0, le=MAX_WEIGHT)]
_STRICT = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)
# pydantic reports every bad item of a list and every unknown key: a 4 MiB body of 1.3 million wrongly typed rows
# made 1.3 million errors (520 MB for one request). Lists stop at their first bad item (`fail_fast`), and
# `_Request` makes an object with more keys than fields one error; the 422 still names the first bad field.
_FIRST = Field(fail_fast=True)


class _Request(BaseModel):
    """A request model: strict types, no unknown keys, and a bounded number of errors (see ``_FIRST``)."""

    model_config = _STRICT

    @model_validator(mode="before")
    @classmethod
    def _few_keys(cls, data: Any) -> Any:
        if isinstance(data, dict) and len(data) > len(cls.model_fields):
            unknown = [k for k in data if k not in cls.model_fields]
            shown = ", ".join(repr(str(k)[:40]) for k in unknown[:3])
            raise ValueError(
                f"{len(unknown)} unknown keys ({shown}, ...); the fields are {', '.join(cls.model_fields)}"
            )
        return data


TINY_SCENARIO: dict[str, Any] = {
    "name": "swap",
    "map": {"rows": ["......", "..@@..", "......"], "resolution": 1.0},
    "robots": [
        {"id": "r1", "start": [0.5, 0.5], "goal": [5.5, 2.5], "radius": 0.35, "speed": 1.0},
        {"id": "r2", "start": [5.5, 0.5], "goal": [0.5, 2.5]},
    ],
    "method": "auto",
    "time_limit_s": 5.0,
    "seed": 0,
}
FILE_SCENARIO: dict[str, Any] = {
    "name": "crossing",
    "map": {"path": "indoor.map", "resolution": 0.5},
    "robots": [
        {"id": "r1", "start": [1.25, 4.75], "goal": [13.75, 5.25], "radius": 0.3},
        {"id": "r2", "start": [7.25, 1.25], "goal": [7.75, 8.75], "radius": 0.3, "speed": 0.8},
    ],
    "method": "auto",
}


# ---------------------------------------------------------------------------------------------- requests
class MapIn(_Request):
    """Exactly one of ``path`` (a shipped map file, see ``GET /api/maps``) or ``rows`` (inline ASCII, MovingAI
    characters: ``.`` free, ``@`` obstacle; ``rows[r]`` is grid row r)."""

    model_config = ConfigDict(**_STRICT, json_schema_extra={"examples": [TINY_SCENARIO["map"], FILE_SCENARIO["map"]]})

    path: FileName | None = Field(None, description="map file name: .map, ROS .yaml, or a .npy terrain")
    rows: Annotated[list[Row], _FIRST] | None = Field(None, description="inline rows of MovingAI characters")
    resolution: Num = Field(
        1.0,
        ge=limits.MIN_RESOLUTION,
        le=limits.MAX_RESOLUTION,
        description="m per cell (ROS maps: from the .yaml)",
    )
    origin: Point | None = Field(None, description="world [x, y] of the corner of cell (0, 0); default [0, 0]")
    heightmap: (
        FileName | Annotated[list[Annotated[list[Height], Field(min_length=1, fail_fast=True)]], _FIRST] | None
    ) = Field(None, description="a .npy file, or inline rows of heights (m)")
    height_scale: Num = Field(1.0, gt=0, le=limits.MAX_HEIGHT, description="m per unit of a PNG heightmap")
    max_slope: Num | None = Field(None, gt=0, lt=1.5707963267948966, description="rad: steeper cells become obstacles")


class RobotIn(_Request):
    """A disc robot. ``radius`` defaults to 0.35 · the map resolution."""

    model_config = _STRICT

    id: RobotId = Field(examples=["r1"])
    start: Point
    goal: Point
    radius: Num | None = Field(
        None,
        gt=0,
        le=limits.MAX_RADIUS,
        description=f"m (default 0.35 · resolution; at least {limits.MIN_RADIUS_FRACTION:g} · resolution)",
    )
    speed: Num = Field(
        1.0,
        ge=limits.MIN_SPEED,
        le=limits.MAX_SPEED,
        description=f"cruise speed, m/s; the fastest robot of a scenario at most {limits.MAX_SPEED_RATIO:g} times "
        "the slowest",
    )


class WeightsIn(_Request):
    """Cost weights: f_pp = ρ + α·(d, s, t), f_vp = ρ + β·(d, t_idle, p), Γ = γ1·max T + γ2·Σ I."""

    model_config = _STRICT

    rho: Num = Field(1e6, gt=0, le=1e6 * MAX_WEIGHT)
    alpha: Annotated[list[Weight], Field(min_length=3, max_length=3)] = [1.0, 0.0, 0.0]
    beta: Annotated[list[Weight], Field(min_length=3, max_length=3)] = [1.0, 1.0, 1.0]
    gamma: Annotated[list[Weight], Field(min_length=2, max_length=2)] = [1.0, 1.0]


class OptionsIn(_Request):
    """Method parameters (docs/conventions.md, "Method options"); absent: the method's default."""

    model_config = _STRICT

    objective: Literal["gamma", "soc"] | None = Field(None, description="what hill climbing and auto compare by")
    max_cycles: Annotated[int, Strict()] | None = Field(None, ge=1, description="hill climbing: cycles")
    max_jumps: Annotated[int, Strict()] | None = Field(None, ge=1, description="hill climbing: neighbours a cycle")


class ScenarioIn(_Request):
    """Scenario JSON (../shared/interfaces.md): the body of planning requests and saved scenarios."""

    model_config = ConfigDict(**_STRICT, json_schema_extra={"examples": [TINY_SCENARIO, FILE_SCENARIO]})

    name: Name = "scenario"
    map: MapIn
    robots: list[RobotIn] = Field(min_length=1, fail_fast=True)
    method: MethodName = Field("auto", description="a name from GET /api/methods")
    time_limit_s: Num = Field(
        10.0, gt=0, le=limits.MAX_TIME_LIMIT_S, description="s; the server caps it further (max_time_limit_s)"
    )
    seed: Annotated[int, Strict()] = Field(0, ge=0, le=2**63 - 1)
    weights: WeightsIn | None = None
    safety_margin: Num = Field(0.05, ge=0, le=limits.MAX_SAFETY_MARGIN, description="m kept on top of every radius")
    connectivity: Literal[4, 8] = Field(8, description="8: the disc model; 4: MAPF mode")
    hidden_obstacles: Annotated[list[Point], _FIRST] | None = Field(
        None, description="occupied in reality, not in the robots' map"
    )
    sensor_range: Num = Field(2.0, gt=0, le=limits.MAX_SENSOR_RANGE, description="m at which a hidden obstacle is seen")
    options: OptionsIn | None = Field(None, description="method parameters: objective, max_cycles, max_jumps")


# ---------------------------------------------------------------------------------------------- responses
class MessageOut(BaseModel):
    detail: str


class HealthOut(BaseModel):
    status: Literal["ok"] = "ok"
    workers: int = Field(description="job slots of the worker pool")
    ready: int = Field(description="workers that have loaded the planners and take jobs")
    running: int
    queued: int


class MethodOut(BaseModel):
    name: str
    description: str
    max_robots: int | None = Field(description="most robots the method takes (null: no limit)")


class CatalogEntryOut(BaseModel):
    name: str = Field(examples=["crossing"])
    kind: Literal["scenario", "map", "terrain"]
    file: str
    size: list[int] = Field(description="[rows, cols] of the grid")
    resolution: float
    robots: int | None = None
    description: str = ""


class CatalogItemOut(CatalogEntryOut):
    scenario: dict[str, Any] | None = Field(None, description="a scenario's JSON (kind scenario)")
    map: dict[str, Any] | None = Field(None, description="the map object to use in a scenario")
    rows: list[Row] | None = Field(None, description="the occupancy as MovingAI rows (kind map)")
    origin: list[float] | None = None
    obstacle_cells: int | None = None
    height_range: list[float] | None = Field(None, description="[min, max] height in m (kind terrain)")


class MetricsOut(BaseModel):
    performance_index: float
    makespan: float
    sum_of_costs: float
    total_idle_time: float
    planning_time_s: float


class RobotPlanOut(BaseModel):
    id: str
    radius: float
    speed: float
    arrival_time: float
    idle_time: float
    trajectory: list[list[float]] = Field(description="[[t, x, y], ...], t strictly increasing from 0")


class PlanOut(BaseModel):
    """Plan JSON (../shared/interfaces.md)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "status": "solved",
                    "method": "coordination",
                    "reason": None,
                    "note": "auto chose coordination: 1 robots (coordination takes up to 10) and their fixed "
                    "paths admit a schedule",
                    "metrics": {
                        "performance_index": 5.0,
                        "makespan": 5.0,
                        "sum_of_costs": 9.5,
                        "total_idle_time": 0.0,
                        "planning_time_s": 0.004,
                    },
                    "robots": [
                        {
                            "id": "r1",
                            "radius": 0.35,
                            "speed": 1.0,
                            "arrival_time": 5.0,
                            "idle_time": 0.0,
                            "trajectory": [[0.0, 0.5, 0.5], [5.0, 5.5, 0.5]],
                        }
                    ],
                },
                {
                    "status": "unsolved",
                    "method": "coordination",
                    "reason": "deadlock: robots 'r1' and 'r2' cannot pass each other on their fixed paths near "
                    "(3.00, 1.50) (on the fixed paths; other paths may have a plan)",
                },
            ]
        }
    )

    status: Literal["solved", "infeasible", "timeout", "unsolved"] = Field(
        description="infeasible: proved that no plan exists; unsolved: the method found none without a proof; "
        "timeout: the time limit ended the search"
    )
    method: str = Field(description="the method that ran (for auto: the one it chose)")
    reason: str | None = None
    note: str | None = Field(None, description="a remark for the user, e.g. why auto chose the method that ran")
    metrics: MetricsOut | None = None
    robots: list[RobotPlanOut] | None = None
    diagnostics: dict[str, Any] | None = Field(None, description="the planner's diagnostics (?diagnostics=true)")


JobStatus = Literal["queued", "running", "done", "failed", "cancelled"]


class JobCreatedOut(BaseModel):
    id: str
    status: JobStatus


class JobSummaryOut(BaseModel):
    id: str
    status: JobStatus
    progress: float = Field(ge=0, le=1)
    method: str
    scenario: str = Field(description="the scenario's name")
    time_limit_s: float = Field(description="the time limit the job runs under (capped by the server)")
    created: float = Field(description="Unix time (s)")
    started: float | None = None
    finished: float | None = None
    retries: int = Field(
        0, description="times the job was started again on another worker because its worker died while running it"
    )


class JobOut(JobSummaryOut):
    version: int | None = Field(None, description="the plan version shown (0: as first planned; k: k-th repair)")
    job: str | None = Field(None, description="the job that planned this version (versions > 0)")
    best: float | None = Field(None, description="best objective so far (planners that report one)")
    plan: PlanOut | None = Field(None, description="the plan JSON once done")
    error: str | None = Field(None, description="what went wrong once failed or cancelled")


class SavedScenarioSummaryOut(BaseModel):
    id: str
    name: str
    robots: int
    created: float = Field(description="Unix time (s)")
    updated: float


class SavedScenarioOut(SavedScenarioSummaryOut):
    scenario: dict[str, Any] = Field(description="the scenario JSON, in canonical form (defaults filled in)")
