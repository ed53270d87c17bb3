"""The library's limits, in a module light enough for listing the methods (no numpy, scipy or numba).

Three kinds, each documented here once (README "Reliability", docs/api.md and the API's OpenAPI schema quote
them):

- **Robot limits** of the methods (``COORDINATION_MAX_ROBOTS``).
- **Physical bounds** every :class:`~planner.Scenario` (and every plan-repair event) is checked against when it
  is built, so that no planner sees a number it cannot represent: a ``ScenarioError`` naming the field and the
  robot (HTTP 422, CLI exit 1). They are wide for real robots (a disc of 1 % of a cell to 10 km, 1 mm/s to
  1 km/s, two robots of one fleet at most 100 times apart in speed) and narrow enough that every time, step and
  count a planner derives from them stays finite and far from overflow.
- **Memory budgets** of the planners' big tables (cells × time steps × robots). A planner checks the size of a
  table before it allocates it; a table over its budget raises :class:`~planner.errors.BudgetError`, which
  :func:`planner.solve` turns into an ``unsolved`` result naming the budget (the portfolio goes on with its
  other members), never a ``MemoryError`` or a worker killed by the kernel. With the physical bounds, a request
  under the service's body cap grows a worker by less than 1 GiB (README "Reliability" has the figures).
"""

from __future__ import annotations

__all__ = [
    "COORDINATION_MAX_ROBOTS",
    "MAX_COORDINATE",
    "MAX_DIAGRAM_SAMPLES",
    "MAX_GRAPH_VERTICES",
    "MAX_HEIGHT",
    "MAX_LATTICE_STEPS",
    "MAX_RADIUS",
    "MAX_REGION_CELLS",
    "MAX_RESOLUTION",
    "MAX_SAFETY_MARGIN",
    "MAX_SENSOR_RANGE",
    "MAX_SIM_DURATION_S",
    "MAX_SIM_TICKS",
    "MAX_SPEED",
    "MAX_SPEED_RATIO",
    "MAX_TABLE_CELLS",
    "MAX_TIME_LIMIT_S",
    "MAX_TIME_S",
    "MIN_RADIUS_FRACTION",
    "MIN_RESOLUTION",
    "MIN_SPEED",
]

#: the coordination diagram is N-dimensional; beyond this its search is hopeless within any time limit
COORDINATION_MAX_ROBOTS = 10

# ---------------------------------------------------------------------------------------------- physical bounds
#: m per cell: from a millimetre grid to 10 km cells
MIN_RESOLUTION, MAX_RESOLUTION = 1e-3, 1e4
#: m: the largest |x| or |y| of a map's origin (and so of any point on a map)
MAX_COORDINATE = 1e9
#: m/s: a robot's cruise speed
MIN_SPEED, MAX_SPEED = 1e-3, 1e3
#: fastest / slowest robot of one scenario. The prioritized planner's time lattice takes the fastest robot's
#: step, so the slowest one's move lasts this many times more steps (and its tables grow with it): a speed of
#: 1e7 beside 1 m/s asked 273 GiB.
MAX_SPEED_RATIO = 100.0
#: a robot's radius is at least this fraction of the map's resolution (the coordination diagram samples paths
#: every half radius, so a radius of 5e-324 m asked for more samples than a computer has bytes)
MIN_RADIUS_FRACTION = 0.01
#: m: largest radius (and, with the placement check, no disc larger than the free space around its start)
MAX_RADIUS = 1e4
#: m: the largest |height| of a terrain cell
MAX_HEIGHT = 1e5
#: m: largest safety margin and sensor range
MAX_SAFETY_MARGIN = 1e4
MAX_SENSOR_RANGE = 1e6
#: s: the longest time limit a plan may be given (a day; the service caps it further, ``max_time_limit_s``)
MAX_TIME_LIMIT_S = 86_400.0
#: s: the latest instant a plan-repair event may name, and the longest delay (about 11.6 days)
MAX_TIME_S = 1e6
#: s: the longest simulated run (``fleetplan simulate --duration``), and its most clock ticks
MAX_SIM_DURATION_S = 86_400.0
MAX_SIM_TICKS = 2_000_000

# ---------------------------------------------------------------------------------------------- memory budgets
#: the prioritized planner's reservation table: lattice steps of all reserved trajectories together (~150 bytes
#: a step with its hash table: 4 Mi steps are ~600 MiB)
MAX_LATTICE_STEPS = 1 << 22
#: LaCAM's graph: the map's cells with a border (its builder holds ~300 bytes a vertex: 2 Mi are ~600 MiB)
MAX_GRAPH_VERTICES = 1 << 21
#: cells × robots of the per-robot tables (the exact distance-to-goal of every cell, 8 bytes each: 512 MiB)
MAX_TABLE_CELLS = 1 << 26
#: the coordination diagram: samples of all robots' paths together (16 bytes each, and their k-d trees)
MAX_DIAGRAM_SAMPLES = 1 << 22
#: the coordination diagram: cells of the bounding boxes of all collision regions together (1 byte each)
MAX_REGION_CELLS = 1 << 27
