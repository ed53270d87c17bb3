"""fleetplan's planning library: multi-robot motion planning after Guo & Parker (ICRA 2002), extended.

Pure (numpy, scipy, numba, trimesh): no web, no viser, no printing. The public API is chosen here; modules
starting with an underscore are private.

Problem in, answer out::

    from planner import load_scenario, solve, validate_plan
    scenario = load_scenario("static_maps/crossing.json")
    result = solve(scenario, method="auto")
    validate_plan(scenario, result)   # solve() already did; raises PlanViolation if unsafe
"""

from .base import Cancelled, SolveContext
from .collision import CollisionRegions, Lattice, PairRegion
from .coordination import CoordinationOptions, CoordinationProblem
from .costgrid import CostGrid
from .dstar import DStarLite, GridPath, plan_path
from .errors import FleetplanError, InputError, MapFormatError, NoPathError, PlanViolation, ScenarioError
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
from .paths import RobotPath, constant_speed_trajectory, plan_paths
from .prioritized import PrioritizedPlanner
from .priority_search import PrioritySearch
from .registry import MethodInfo, Registry
from .result import Metrics, PlanResult, Status, Trajectory
from .objective import Objective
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

__all__ = [
    "Cancelled",
    "CollisionRegions",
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
