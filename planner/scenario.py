"""The planning problem: a frozen :class:`Scenario` (map, robots, weights) and its JSON form.

The JSON format is the contract of ../shared/interfaces.md ("Scenario JSON"). Every Scenario is checked
when it is built, so a planner never sees a start outside the map, inside an inflated obstacle, or shared
by two robots; :class:`~planner.errors.ScenarioError` names the robot and the field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import limits
from .errors import InputError, ScenarioError
from .geometry import segment_box_distance
from .mapio import (
    default_map_dirs,
    load_movingai_map,
    load_movingai_scen,
    map_from_spec,
    resolve_map_path,
    rows_from_grid,
)
from .maps import GridMap
from .objective import Objective

__all__ = [
    "MethodOptions",
    "Robot",
    "Scenario",
    "Weights",
    "load_movingai_scenario",
    "load_scenario",
    "save_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
]

DEFAULT_RADIUS_FRACTION = 0.35  # of the map resolution, per interfaces.md
DEFAULT_SPEED = 1.0  # m/s


@dataclass(frozen=True)
class Robot:
    """A disc robot: id, start and goal (world x, y in m), radius (m), fixed cruise speed (m/s)."""

    id: str
    start: tuple[float, float]
    goal: tuple[float, float]
    radius: float
    speed: float = DEFAULT_SPEED

    def __post_init__(self) -> None:
        # Plain floats (not ints or numpy scalars): the compiled planners are typed by their arguments.
        try:
            for key in ("start", "goal"):
                object.__setattr__(self, key, tuple(float(v) for v in getattr(self, key)))
            for key in ("radius", "speed"):
                if not isinstance(getattr(self, key), bool):
                    object.__setattr__(self, key, float(getattr(self, key)))
        except (TypeError, ValueError):
            raise ScenarioError(f"{key} must be numbers", field=key, robot=str(self.id)) from None


#: Largest weight accepted: beyond it Γ and the path costs lose their meaning (and overflow to infinity).
MAX_WEIGHT = 1e9


@dataclass(frozen=True)
class Weights:
    """Cost weights (../shared/interfaces.md).

    f_pp = ρ + α1·d + α2·s + α3·t (path planning), f_vp = ρ + β1·d + β2·t_idle + β3·p (velocity planning),
    Γ = γ1·max T_i + γ2·Σ I_i (the global performance index).
    """

    rho: float = 1e6
    alpha: tuple[float, float, float] = (1.0, 0.0, 0.0)
    beta: tuple[float, float, float] = (1.0, 1.0, 1.0)
    gamma: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        for name, n in (("alpha", 3), ("beta", 3), ("gamma", 2)):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != n:
                raise ScenarioError(f"needs {n} numbers, got {len(v)}", field=f"weights.{name}")
            if not all(math.isfinite(x) and 0 <= x <= MAX_WEIGHT for x in v):
                raise ScenarioError(f"must be in [0, {MAX_WEIGHT:g}], got {list(v)}", field=f"weights.{name}")
            object.__setattr__(self, name, v)
        if not (math.isfinite(self.rho) and 0 < self.rho <= 1e6 * MAX_WEIGHT):
            raise ScenarioError(f"must be in (0, {1e6 * MAX_WEIGHT:g}], got {self.rho}", field="weights.rho")
        object.__setattr__(self, "rho", float(self.rho))

    def performance_index(self, makespan: float, total_idle: float) -> float:
        """Γ = γ1·max T_i + γ2·Σ I_i."""
        return self.gamma[0] * makespan + self.gamma[1] * total_idle


@dataclass(frozen=True)
class MethodOptions:
    """Method parameters a scenario may set (scenario JSON ``"options"``; None: the method's default).

    Attributes:
        objective: what hill climbing judges orders by and ``auto`` compares candidates by (Γ by default).
        max_cycles: hill climbing's cycles (the first order, then random restarts).
        max_jumps: hill climbing's evaluated neighbours per cycle.
    """

    objective: Objective | None = None
    max_cycles: int | None = None
    max_jumps: int | None = None

    def __post_init__(self) -> None:
        if self.objective is not None:
            try:
                object.__setattr__(self, "objective", Objective(self.objective))
            except ValueError:
                raise ScenarioError(
                    f"must be one of {[o.value for o in Objective]}, got {self.objective!r}", field="options.objective"
                ) from None
        for key in ("max_cycles", "max_jumps"):
            v = getattr(self, key)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1):
                raise ScenarioError(f"must be a positive integer, got {v!r}", field=f"options.{key}")
            if v is not None:
                object.__setattr__(self, key, int(v))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (only the options that are set)."""
        out: dict[str, Any] = {}
        if self.objective is not None:
            out["objective"] = self.objective.value
        for key in ("max_cycles", "max_jumps"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out

    def merged(self, **changes: Any) -> MethodOptions:
        """These options with the given ones (not None) overriding them."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    @classmethod
    def from_dict(cls, d: Any) -> MethodOptions:
        if not isinstance(d, Mapping):
            raise ScenarioError("must be an object", field="options")
        unknown = sorted(set(d) - set(cls.__dataclass_fields__))
        if unknown:
            raise ScenarioError(
                f"unknown key(s) {unknown}; expected some of {sorted(cls.__dataclass_fields__)}", field="options"
            )
        return cls(**dict(d))


@dataclass(frozen=True, eq=False)
class Scenario:
    """A multi-robot planning problem. Built checked: see :meth:`check`.

    ``connectivity`` 8 is the continuous disc model on the 8-connected grid; 4 is MAPF mode (4-connected
    unit moves, unit time per step). ``map_spec`` is how the map was given, kept for saving.

    ``hidden_obstacles`` are (row, col) cells that are occupied in reality but not in the robots' map (Guo &
    Parker's map-discrepancy assumption): planners ignore them; a simulation (the visualiser) reveals one when a
    robot comes within ``sensor_range`` metres of it, and the robots replan.

    ``options`` are method parameters (:class:`MethodOptions`).
    """

    name: str
    grid: GridMap
    robots: tuple[Robot, ...]
    weights: Weights = field(default_factory=Weights)
    safety_margin: float = 0.05
    method: str = "auto"
    time_limit_s: float = 10.0
    seed: int = 0
    connectivity: int = 8
    map_spec: Mapping[str, Any] | None = None
    hidden_obstacles: tuple[tuple[int, int], ...] = ()
    sensor_range: float = 2.0
    options: MethodOptions = field(default_factory=MethodOptions)

    def __post_init__(self) -> None:
        object.__setattr__(self, "robots", tuple(self.robots))
        for key in ("safety_margin", "time_limit_s", "sensor_range"):
            v = getattr(self, key)
            if isinstance(v, int | np.integer) and not isinstance(v, bool):
                object.__setattr__(self, key, float(v))  # the compiled planners are typed by their arguments
        object.__setattr__(
            self, "hidden_obstacles", tuple(sorted({(int(r), int(c)) for r, c in self.hidden_obstacles}))
        )
        if self.map_spec is None:
            object.__setattr__(self, "map_spec", _inline_spec(self.grid))
        self.check()

    # ------------------------------------------------------------------ queries
    @property
    def n_robots(self) -> int:
        return len(self.robots)

    def robot_index(self, robot_id: str) -> int:
        for i, r in enumerate(self.robots):
            if r.id == robot_id:
                return i
        raise KeyError(robot_id)

    def clearance(self, robot: Robot) -> float:
        """Planning clearance of a robot: radius + safety margin (m)."""
        return robot.radius + self.safety_margin

    def replace(self, **changes: Any) -> Scenario:
        """A checked copy with some fields changed (``map_spec`` must change with ``grid``)."""
        if "grid" in changes and "map_spec" not in changes:
            changes["map_spec"] = None
        return replace(self, **changes)

    # ------------------------------------------------------------------ checks
    def check(self) -> None:
        """Raise :class:`ScenarioError` naming the field (and robot) of the first problem found."""
        if not isinstance(self.name, str):
            raise ScenarioError("must be a string", field="name")
        if not self.robots:
            raise ScenarioError("a scenario needs at least one robot", field="robots")
        _finite_positive(self.time_limit_s, "time_limit_s")
        _at_most(self.time_limit_s, limits.MAX_TIME_LIMIT_S, "time_limit_s")
        self._check_map_frame()
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ScenarioError(f"must be an integer >= 0, got {self.seed!r}", field="seed")
        if self.connectivity not in (4, 8):
            raise ScenarioError(f"must be 4 or 8, got {self.connectivity!r}", field="connectivity")
        if not (math.isfinite(self.safety_margin) and self.safety_margin >= 0):
            raise ScenarioError(f"must be finite and >= 0, got {self.safety_margin}", field="safety_margin")
        _at_most(self.safety_margin, limits.MAX_SAFETY_MARGIN, "safety_margin")
        if not isinstance(self.method, str) or not self.method:
            raise ScenarioError("must be a method name", field="method")
        seen: dict[str, int] = {}
        for i, r in enumerate(self.robots):
            where = f"robots[{i}]"
            if not isinstance(r.id, str) or not r.id:
                raise ScenarioError("id must be a non-empty string", field=f"{where}.id")
            if r.id in seen:
                raise ScenarioError(
                    f"duplicate robot id {r.id!r} (also robots[{seen[r.id]}])",
                    field=f"{where}.id",
                    robot=r.id,
                )
            seen[r.id] = i
            _finite_positive(r.radius, f"{where}.radius", robot=r.id)
            _finite_positive(r.speed, f"{where}.speed", robot=r.id)
            self._check_robot_bounds(r, where)
            for key in ("start", "goal"):
                p = getattr(r, key)
                if len(p) != 2 or not all(math.isfinite(v) for v in p):
                    raise ScenarioError(f"must be a finite (x, y) pair, got {p!r}", field=f"{where}.{key}", robot=r.id)
        if not (math.isfinite(self.sensor_range) and self.sensor_range > 0):
            raise ScenarioError(f"must be a positive finite distance, got {self.sensor_range}", field="sensor_range")
        _at_most(self.sensor_range, limits.MAX_SENSOR_RANGE, "sensor_range")
        self._check_speed_ratio()
        self._check_placements()
        self._check_hidden()

    def _check_map_frame(self) -> None:
        """The resolution and origin within the physical bounds of ``planner/limits.py``."""
        g = self.grid
        res = g.resolution
        if not (math.isfinite(res) and limits.MIN_RESOLUTION <= res <= limits.MAX_RESOLUTION):
            raise ScenarioError(
                f"must be in [{limits.MIN_RESOLUTION:g}, {limits.MAX_RESOLUTION:g}] m per cell, got {res:g}",
                field="map.resolution",
            )
        origin = [float(v) for v in g.origin]
        if not all(math.isfinite(v) and abs(v) <= limits.MAX_COORDINATE for v in origin):
            raise ScenarioError(
                f"must be finite, within ±{limits.MAX_COORDINATE:g} m, got {origin}", field="map.origin"
            )

    def _check_robot_bounds(self, r: Robot, where: str) -> None:
        """A robot's radius and speed within the physical bounds of ``planner/limits.py``."""
        least = limits.MIN_RADIUS_FRACTION * self.grid.resolution
        if not least <= r.radius <= limits.MAX_RADIUS:
            raise ScenarioError(
                f"must be in [{least:g}, {limits.MAX_RADIUS:g}] m ({limits.MIN_RADIUS_FRACTION:g} of the map's "
                f"resolution at least), got {r.radius:g}",
                field=f"{where}.radius",
                robot=r.id,
            )
        if not limits.MIN_SPEED <= r.speed <= limits.MAX_SPEED:
            raise ScenarioError(
                f"must be in [{limits.MIN_SPEED:g}, {limits.MAX_SPEED:g}] m/s, got {r.speed:g}",
                field=f"{where}.speed",
                robot=r.id,
            )

    def _check_speed_ratio(self) -> None:
        """The fastest robot at most ``MAX_SPEED_RATIO`` times the slowest (the time lattice is the fastest's)."""
        speeds = [r.speed for r in self.robots]
        slow, fast = int(np.argmin(speeds)), int(np.argmax(speeds))
        if speeds[fast] > limits.MAX_SPEED_RATIO * speeds[slow]:
            a, b = self.robots[slow], self.robots[fast]
            raise ScenarioError(
                f"robot {a.id!r} at {a.speed:g} m/s is {b.speed / a.speed:.3g} times slower than robot {b.id!r} at "
                f"{b.speed:g} m/s; the robots of one scenario may differ in speed {limits.MAX_SPEED_RATIO:g} times "
                "at most",
                field=f"robots[{slow}].speed",
                robot=a.id,
            )

    def _check_hidden(self) -> None:
        if not self.hidden_obstacles:
            return
        cells = np.array(self.hidden_obstacles, dtype=np.int64)
        inside = self.grid.in_bounds(cells)
        if not inside.all():
            k = int(np.flatnonzero(~inside)[0])
            raise ScenarioError(f"cell {self.hidden_obstacles[k]} is outside the map", field=f"hidden_obstacles[{k}]")
        starts = {tuple(self.grid.world_to_cell(r.start).tolist()): r.id for r in self.robots}
        for k, cell in enumerate(self.hidden_obstacles):
            if cell in starts:
                raise ScenarioError(
                    f"cell {cell} holds the start of robot {starts[cell]!r}",
                    field=f"hidden_obstacles[{k}]",
                    robot=starts[cell],
                )

    def _check_placements(self) -> None:
        g = self.grid
        points, clear, inside, cells, free = self._placements()
        for j, p in enumerate(points):
            i, key = divmod(j, 2)
            r, where = self.robots[i], f"robots[{i}].{('start', 'goal')[key]}"
            if not inside[j]:
                (x0, y0), (x1, y1) = g.extent
                raise ScenarioError(
                    f"{tuple(p.tolist())} is outside the map (x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g}))",
                    field=where,
                    robot=r.id,
                )
            if not free[j]:
                what = "an obstacle" if g.occupancy[cells[j, 0], cells[j, 1]] else "an inflated obstacle"
                raise ScenarioError(
                    f"{tuple(p.tolist())} (cell {tuple(cells[j].tolist())}) is inside {what}: robot "
                    f"{r.id!r} needs {clear[j]:g} m clearance (radius + safety margin)",
                    field=where,
                    robot=r.id,
                )
        for key in ("start", "goal"):
            pts = np.array([getattr(r, key) for r in self.robots], dtype=np.float64)
            rad = np.array([r.radius for r in self.robots])
            cells = g.world_to_cell(pts)
            for i in range(len(pts)):
                d = np.hypot(*(pts[i + 1 :] - pts[i]).T)
                same_cell = np.all(cells[i + 1 :] == cells[i], axis=1)
                bad = np.flatnonzero((d < rad[i + 1 :] + rad[i]) | same_cell)
                if bad.size:
                    j = i + 1 + int(bad[0])
                    a, b = self.robots[i].id, self.robots[j].id
                    raise ScenarioError(
                        f"robots {a!r} and {b!r} share a {key} (their discs overlap or they are in one cell)",
                        field=f"robots[{j}].{key}",
                        robot=b,
                    )

    def _placements(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every start and goal (``(2N, 2)``, robot by robot), its robot's clearance, whether it lies in the map,
        its cell, and whether it is free: its cell centre clear of obstacles and the border by the clearance,
        and the point itself able to reach that centre so. All points at once, with the obstacle distances of
        :meth:`GridMap.obstacle_distance_at` (never more work than one whole-map transform, whatever the radii
        and margin a client sends); the exact segment check only where the distance leaves it open."""
        g = self.grid
        points = np.array([[r.start, r.goal] for r in self.robots], dtype=np.float64).reshape(-1, 2)
        clear = np.repeat([self.clearance(r) for r in self.robots], 2)
        inside = g.contains(points)
        cells = np.where(inside[:, None], g.world_to_cell(points), 0)
        centres = g.cell_center(cells)
        offset = np.hypot(*(points - centres).T)  # at most half a cell's diagonal
        dist = np.full(len(points), np.inf)
        dist[inside] = g.obstacle_distance_at(cells[inside], clear[inside] + offset[inside])
        free = inside & ~g.occupancy[cells[:, 0], cells[:, 1]] & (dist >= clear)
        # every point of the segment point -> centre is within `offset` of the centre: farther than clearance +
        # offset from everything, the centre proves the segment clear; nearer, the segment itself is measured
        for j in np.flatnonzero(free & (dist < clear + offset)):
            free[j] = _segment_reach(g, points[j], centres[j], cells[j], float(clear[j]), float(offset[j])) >= clear[j]
        return points, clear, inside, cells, free


def _segment_reach(
    grid: GridMap, p: np.ndarray, centre: np.ndarray, cell: np.ndarray, clear: float, offset: float
) -> float:
    """Distance from the segment ``p`` → ``centre`` (its cell's, ``offset`` apart) to the nearest occupied square
    or the map's border, exact below ``clear``, given that the centre is at least ``clear`` from all of them.

    A square nearer than ``clear`` to the segment is then nearer than ``clear + offset`` to the centre, and its
    centre lies within half a diagonal more: only the ring of cells between those radii is measured, not the
    disc of the clearance's radius (a client's safety margin can make that as large as the map)."""
    res = grid.resolution
    inner, outer = clear / res, (clear + offset) / res + math.sqrt(0.5)  # cell centre to cell centre, in cells
    k = math.ceil(outer)
    dr = np.arange(-k, k + 1)
    lo = np.ceil(np.sqrt(np.maximum(inner**2 - dr**2, 0.0)) - 1e-9).astype(np.int64)
    hi = np.floor(np.sqrt(np.maximum(outer**2 - dr**2, 0.0)) + 1e-9).astype(np.int64)
    n = np.maximum(hi - lo + 1, 0)
    rows = np.repeat(dr, n)
    cols = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + np.repeat(lo, n)
    rr = int(cell[0]) + np.concatenate([rows, rows])
    cc = int(cell[1]) + np.concatenate([cols, -cols])
    h, w = grid.shape
    keep = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    rr, cc = rr[keep], cc[keep]
    occupied = grid.occupancy[rr, cc]
    rr, cc = rr[occupied], cc[occupied]
    (xmin, ymin), (xmax, ymax) = grid.extent
    reach = float(min(min(q[0] - xmin, xmax - q[0], q[1] - ymin, ymax - q[1]) for q in (p, centre)))
    if rr.size:
        corner = np.stack([grid.origin[0] + cc * res, grid.origin[1] + rr * res], axis=1)
        d = segment_box_distance(
            np.broadcast_to(p, corner.shape), np.broadcast_to(centre, corner.shape), corner, corner + res
        )
        reach = min(reach, float(d.min()))
    return max(reach, 0.0)


def _finite_positive(v: Any, where: str, robot: str | None = None) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise ScenarioError(f"must be a positive finite number, got {v!r}", field=where, robot=robot)


def _at_most(v: float, bound: float, where: str) -> None:
    if v > bound:
        raise ScenarioError(f"must be at most {bound:g}, got {v:g}", field=where)


def _inline_spec(grid: GridMap) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "rows": rows_from_grid(grid),
        "resolution": grid.resolution,
        "origin": [float(grid.origin[0]), float(grid.origin[1])],
    }
    if grid.heightmap is not None:
        spec["heightmap"] = grid.heightmap.tolist()
    return spec


# ---------------------------------------------------------------------------------------------- JSON
_TOP_KEYS = {
    "name",
    "map",
    "robots",
    "method",
    "time_limit_s",
    "seed",
    "weights",
    "safety_margin",
    "connectivity",
    "hidden_obstacles",
    "sensor_range",
    "options",
}
_ROBOT_KEYS = {"id", "start", "goal", "radius", "speed"}


def scenario_from_dict(data: Any, *, base_dir: Path | None = None, map_dirs: Sequence[Path] | None = None) -> Scenario:
    """Scenario JSON (already parsed) → checked Scenario. Map paths are looked up in ``base_dir`` and then
    ``map_dirs`` (default: the shipped ``static_maps/``)."""
    if not isinstance(data, Mapping):
        raise ScenarioError("a scenario must be a JSON object")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ScenarioError(f"unknown key(s) {unknown}; expected some of {sorted(_TOP_KEYS)}")
    if "map" not in data:
        raise ScenarioError("missing", field="map")
    if "robots" not in data:
        raise ScenarioError("missing", field="robots")
    try:
        grid = map_from_spec(data["map"], base_dir=base_dir, map_dirs=map_dirs)
    except ScenarioError:
        raise
    except InputError as exc:
        raise ScenarioError(exc.message, field=exc.field or "map") from None
    robots_in = data["robots"]
    if not isinstance(robots_in, list):
        raise ScenarioError("must be a list of robot objects", field="robots")
    robots = tuple(_robot_from_dict(r, i, grid.resolution) for i, r in enumerate(robots_in))
    return Scenario(
        name=_typed(data, "name", str, "scenario"),
        grid=grid,
        robots=robots,
        weights=_weights_from_dict(data.get("weights", {})),
        safety_margin=_number(data, "safety_margin", 0.05, "safety_margin"),
        method=_typed(data, "method", str, "auto"),
        time_limit_s=_number(data, "time_limit_s", 10.0, "time_limit_s"),
        seed=_integer(data, "seed", 0),
        connectivity=_integer(data, "connectivity", 8),
        map_spec=dict(data["map"]),
        hidden_obstacles=_hidden_from_list(data.get("hidden_obstacles", []), grid),
        sensor_range=_number(data, "sensor_range", 2.0, "sensor_range"),
        options=MethodOptions.from_dict(data.get("options", {})),
    )


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """Scenario → its JSON object (inverse of :func:`scenario_from_dict`)."""
    w = s.weights
    out = {
        "name": s.name,
        "map": dict(s.map_spec or _inline_spec(s.grid)),
        "robots": [
            {"id": r.id, "start": list(r.start), "goal": list(r.goal), "radius": r.radius, "speed": r.speed}
            for r in s.robots
        ],
        "method": s.method,
        "time_limit_s": s.time_limit_s,
        "seed": s.seed,
        "weights": {"rho": w.rho, "alpha": list(w.alpha), "beta": list(w.beta), "gamma": list(w.gamma)},
        "safety_margin": s.safety_margin,
        "connectivity": s.connectivity,
    }
    if s.options.to_dict():
        out["options"] = s.options.to_dict()
    if s.hidden_obstacles:
        out["hidden_obstacles"] = s.grid.cell_center(np.array(s.hidden_obstacles)).tolist()
        out["sensor_range"] = s.sensor_range
    return out


def load_scenario(path: str | Path, *, map_dirs: Sequence[Path] | None = None) -> Scenario:
    """Read a scenario JSON file; its map path is relative to the file's folder, then ``static_maps/``."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except OSError as exc:
        raise InputError(f"cannot read scenario {p}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p} is not valid JSON: {exc}") from None
    except RecursionError:  # e.g. 100 000 nested lists
        raise InputError(f"{p} is nested too deep to be a scenario") from None
    return scenario_from_dict(data, base_dir=p.resolve().parent, map_dirs=map_dirs)


def save_scenario(s: Scenario, path: str | Path) -> None:
    """Write a scenario JSON file (map referenced as it was given)."""
    Path(path).write_text(json.dumps(scenario_to_dict(s), indent=2) + "\n")


def load_movingai_scenario(
    map_path: str | Path,
    scen_path: str | Path,
    agents: int,
    *,
    map_dirs: Sequence[Path] | None = None,
    radius: float = DEFAULT_RADIUS_FRACTION,
    method: str = "auto",
    time_limit_s: float = 60.0,
    seed: int = 0,
) -> Scenario:
    """A MAPF benchmark instance: the first ``agents`` lines of a ``.scen`` on its ``.map``, cell centres as
    positions, 4-connected MAPF mode, resolution 1 m, no safety margin (the classical vertex and swap
    conflicts are then exactly the disc model's collisions for radius ≤ √2/4 m)."""
    if isinstance(agents, bool) or not isinstance(agents, int) or agents < 1:
        raise InputError(f"agents must be a positive integer, got {agents!r}", field="agents")
    dirs = tuple(map_dirs or default_map_dirs())
    mp = resolve_map_path(map_path, (Path.cwd(), *dirs))
    occ = load_movingai_map(mp)
    entries = load_movingai_scen(resolve_map_path(scen_path, (Path.cwd(), *dirs)), agents)
    grid = GridMap(occ, 1.0, np.zeros(2))
    for e in entries:
        for key, cell in (("start", e.start), ("goal", e.goal)):
            if not grid.in_bounds(np.array(cell)):
                raise InputError(f"agent {key} cell {cell} (row, col) lies outside the {grid.shape} map")
    robots = tuple(
        Robot(
            id=f"a{i}",
            start=tuple(float(v) for v in grid.cell_center(e.start)),
            goal=tuple(float(v) for v in grid.cell_center(e.goal)),
            radius=radius,
            speed=1.0,
        )
        for i, e in enumerate(entries)
    )
    return Scenario(
        name=f"{Path(map_path).stem}-{Path(scen_path).stem}-{agents}",
        grid=grid,
        robots=robots,
        safety_margin=0.0,
        method=method,
        time_limit_s=time_limit_s,
        seed=seed,
        connectivity=4,
        map_spec={"path": str(mp)},
    )


# ---------------------------------------------------------------------------------------------- parsing
def _robot_from_dict(d: Any, i: int, resolution: float) -> Robot:
    where = f"robots[{i}]"
    if not isinstance(d, Mapping):
        raise ScenarioError("must be an object with id, start and goal", field=where)
    rid = d.get("id")
    unknown = sorted(set(d) - _ROBOT_KEYS)
    if unknown:
        raise ScenarioError(
            f"unknown key(s) {unknown}; expected some of {sorted(_ROBOT_KEYS)}",
            field=where,
            robot=rid if isinstance(rid, str) else None,
        )
    if not isinstance(rid, str) or not rid:
        raise ScenarioError("id must be a non-empty string", field=f"{where}.id")
    pts = {}
    for key in ("start", "goal"):
        if key not in d:
            raise ScenarioError("missing", field=f"{where}.{key}", robot=rid)
        v = d[key]
        if (
            not isinstance(v, list | tuple)
            or len(v) != 2
            or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
            or not all(math.isfinite(x) for x in v)
        ):
            raise ScenarioError(f"must be a finite [x, y] pair, got {v!r}", field=f"{where}.{key}", robot=rid)
        pts[key] = (float(v[0]), float(v[1]))
    return Robot(
        id=rid,
        start=pts["start"],
        goal=pts["goal"],
        radius=_number(d, "radius", DEFAULT_RADIUS_FRACTION * resolution, f"{where}.radius", robot=rid),
        speed=_number(d, "speed", DEFAULT_SPEED, f"{where}.speed", robot=rid),
    )


def _hidden_from_list(items: Any, grid: GridMap) -> tuple[tuple[int, int], ...]:
    """World points [[x, y], ...] → the (row, col) cells containing them."""
    if not isinstance(items, list):
        raise ScenarioError("must be a list of [x, y] points", field="hidden_obstacles")
    for k, v in enumerate(items):
        if (
            not isinstance(v, list | tuple)
            or len(v) != 2
            or not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        ):
            raise ScenarioError(f"must be a finite [x, y] point, got {v!r}", field=f"hidden_obstacles[{k}]")
    # all points at once: a request may hold tens of thousands (one numpy call each took seconds)
    points = np.array(items, dtype=np.float64).reshape(-1, 2)
    outside = np.flatnonzero(~grid.contains(points))
    if outside.size:
        k = int(outside[0])
        raise ScenarioError(f"{list(items[k])} is outside the map", field=f"hidden_obstacles[{k}]")
    return tuple((r, c) for r, c in grid.world_to_cell(points).tolist())


def _weights_from_dict(d: Any) -> Weights:
    if not isinstance(d, Mapping):
        raise ScenarioError("must be an object", field="weights")
    unknown = sorted(set(d) - {"rho", "alpha", "beta", "gamma"})
    if unknown:
        raise ScenarioError(f"unknown key(s) {unknown}; expected rho, alpha, beta, gamma", field="weights")
    base = Weights()
    kw: dict[str, Any] = {}
    if "rho" in d:
        kw["rho"] = _number(d, "rho", base.rho, "weights.rho")
    for name in ("alpha", "beta", "gamma"):
        if name in d:
            v = d[name]
            if not isinstance(v, list | tuple) or not all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in v
            ):
                raise ScenarioError(f"must be a list of numbers, got {v!r}", field=f"weights.{name}")
            kw[name] = tuple(v)
    return Weights(**kw)


def _number(d: Mapping[str, Any], key: str, default: float, where: str, robot: str | None = None) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ScenarioError(f"must be a finite number, got {v!r}", field=where, robot=robot)
    return float(v)


def _integer(d: Mapping[str, Any], key: str, default: int) -> int:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"must be an integer, got {v!r}", field=key)
    return v


def _typed(d: Mapping[str, Any], key: str, typ: type, default: Any) -> Any:
    v = d.get(key, default)
    if not isinstance(v, typ):
        raise ScenarioError(f"must be a {typ.__name__}, got {v!r}", field=key)
    return v
