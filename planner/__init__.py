"""fleetplan's planning library: multi-robot motion planning after Guo & Parker (ICRA 2002), extended.

Pure (numpy, scipy, numba, trimesh): no web, no viser, no printing. The public API is chosen here; modules
starting with an underscore are private.

Problem in, answer out::

    from planner import load_scenario, solve, validate_plan
    scenario = load_scenario("static_maps/crossing.json")
    result = solve(scenario, method="auto")
    validate_plan(scenario, result)   # solve() already did; raises PlanViolation if unsafe

The names are imported on first use (PEP 562): ``import planner`` and listing the methods
(:func:`default_registry`) load neither scipy nor numba, so the command line starts at once.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

#: public name -> the module (in this package) that defines it
_WHERE = {
    "BudgetError": "errors",
    "Cancelled": "base",
    "CollisionModel": "prioritized",
    "CollisionRegions": "collision",
    "constant_speed_trajectory": "paths",
    "CoordinationDiagnostics": "coordination",
    "CoordinationOptions": "coordination",
    "CoordinationProblem": "coordination",
    "CostGrid": "costgrid",
    "default_registry": "methods",
    "DStarLite": "dstar",
    "Executor": "executor",
    "find_violations": "validate",
    "FleetplanError": "errors",
    "grid_from_rows": "mapio",
    "GridMap": "maps",
    "GridPath": "dstar",
    "inflate_occupancy": "maps",
    "InputError": "errors",
    "Lattice": "collision",
    "load_heightmap": "mapio",
    "load_map": "mapio",
    "load_movingai_map": "mapio",
    "load_movingai_scen": "mapio",
    "load_movingai_scenario": "scenario",
    "load_ros_map": "mapio",
    "load_scenario": "scenario",
    "map_from_spec": "mapio",
    "MapFormatError": "errors",
    "MethodInfo": "registry",
    "MethodOptions": "scenario",
    "Metrics": "result",
    "NoPathError": "errors",
    "Objective": "objective",
    "PairRegion": "collision",
    "plan_path": "dstar",
    "plan_paths": "paths",
    "PlanResult": "result",
    "PlanViolation": "errors",
    "PrioritizedPlanner": "prioritized",
    "PrioritySearch": "priority_search",
    "ProcessExecutor": "executor",
    "Registry": "registry",
    "Robot": "scenario",
    "RobotPath": "paths",
    "save_scenario": "scenario",
    "Scenario": "scenario",
    "scenario_from_dict": "scenario",
    "scenario_to_dict": "scenario",
    "ScenarioError": "errors",
    "SerialExecutor": "executor",
    "solve": "solver",
    "SolveContext": "base",
    "Status": "result",
    "Trajectory": "result",
    "validate_plan": "validate",
    "Weights": "scenario",
    "write_movingai_map": "mapio",
}

__all__ = [
    "BudgetError",
    "Cancelled",
    "CollisionModel",
    "CollisionRegions",
    "CoordinationDiagnostics",
    "CoordinationOptions",
    "CoordinationProblem",
    "CostGrid",
    "DStarLite",
    "Executor",
    "FleetplanError",
    "GridMap",
    "GridPath",
    "InputError",
    "Lattice",
    "MapFormatError",
    "MethodInfo",
    "MethodOptions",
    "Metrics",
    "NoPathError",
    "Objective",
    "PairRegion",
    "PlanResult",
    "PlanViolation",
    "PrioritizedPlanner",
    "PrioritySearch",
    "ProcessExecutor",
    "Registry",
    "Robot",
    "RobotPath",
    "Scenario",
    "ScenarioError",
    "SerialExecutor",
    "SolveContext",
    "Status",
    "Trajectory",
    "Weights",
    "constant_speed_trajectory",
    "default_registry",
    "find_violations",
    "grid_from_rows",
    "inflate_occupancy",
    "load_heightmap",
    "load_map",
    "load_movingai_map",
    "load_movingai_scen",
    "load_movingai_scenario",
    "load_ros_map",
    "load_scenario",
    "map_from_spec",
    "plan_path",
    "plan_paths",
    "save_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "solve",
    "validate_plan",
    "write_movingai_map",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        if importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module 'planner' has no attribute {name!r}")
        return importlib.import_module(f".{name}", __name__)  # a submodule, e.g. planner.prioritized
    value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


if TYPE_CHECKING:  # the eager imports, for type checkers and IDEs
    from .base import Cancelled, SolveContext
    from .collision import CollisionRegions, Lattice, PairRegion
    from .coordination import CoordinationDiagnostics, CoordinationOptions, CoordinationProblem
    from .costgrid import CostGrid
    from .dstar import DStarLite, GridPath, plan_path
    from .errors import (
        BudgetError,
        FleetplanError,
        InputError,
        MapFormatError,
        NoPathError,
        PlanViolation,
        ScenarioError,
    )
    from .executor import Executor, ProcessExecutor, SerialExecutor
    from .mapio import (
        grid_from_rows,
        load_heightmap,
        load_map,
        load_movingai_map,
        load_movingai_scen,
        load_ros_map,
        map_from_spec,
        write_movingai_map,
    )
    from .maps import GridMap, inflate_occupancy
    from .methods import default_registry
    from .objective import Objective
    from .paths import RobotPath, constant_speed_trajectory, plan_paths
    from .prioritized import CollisionModel, PrioritizedPlanner
    from .priority_search import PrioritySearch
    from .registry import MethodInfo, Registry
    from .result import Metrics, PlanResult, Status, Trajectory
    from .scenario import (
        MethodOptions,
        Robot,
        Scenario,
        Weights,
        load_movingai_scenario,
        load_scenario,
        save_scenario,
        scenario_from_dict,
        scenario_to_dict,
    )
    from .solver import solve
    from .validate import find_violations, validate_plan
