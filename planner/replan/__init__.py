"""Online replanning: repair a plan from time t after events, keeping it unchanged up to t.

The seed paper's robots replan in real time when what they sense differs from their map (Guo & Parker 2002,
the map-discrepancy assumption): here a :class:`FleetState` holds the scenario as the robots know it now, the
plan in force and one incremental D* Lite search per robot (Koenig & Likhachev 2002), and
:meth:`FleetState.repair` applies events (:mod:`planner.events`) at time t:

1. Every robot's state at t on the plan in force: its position and, for a robot between two cell centres, the
   centre it is heading for. A robot mid-move keeps going to that centre (the straight rest of the move it is
   on) instead of turning back to its own cell's, unless the new map blocks that move.
2. The repair scenario: the robots at those states, the new map and goals. When two robots are momentarily in
   one cell (not a valid start), the repair starts a little later on the current plan.
3. The affected robots: those an event names, those whose remaining trajectory now passes within their
   radius + margin of a newly blocked cell, and (freed cells) those whose D* Lite path got shorter. Their
   D* Lite searches are repaired incrementally; a robot with no path at all either makes the repair
   ``infeasible`` (a proof) or, with ``park_unreachable``, waits where it is.
4. Strategies, tried in turn until one gives a plan that passes the validator from t on
   (:func:`planner.validate.validate_plan` on the repair scenario): ``reprioritize`` plans only the affected
   robots in space-time around the others' unchanged trajectories; ``recoordinate`` runs method
   ``coordination`` on everybody's D* Lite paths (up to its robot limit); ``replan`` plans every robot afresh
   (prioritized, longest first). A strategy is anything with a ``name`` and ``__call__(problem, context)``
   returning a :class:`~planner.result.PlanResult` of the repair scenario. On request (``strategies=``),
   ``reprioritize+lns`` (:class:`ReprioritizeLNS`) re-prioritises and then runs LNS around the affected
   robots (:func:`planner.lns.refine`) within a time budget. The result says which one ran
   (``diagnostics["repair"]``).
5. The new trajectories are spliced at t: up to t each robot's samples are the old ones.

The package, one idea a module: :mod:`~planner.replan.fleet` (:class:`FleetState`, steps 1-5),
:mod:`~planner.replan.states` (robot states at t, splicing, a plan's part from t, sensing),
:mod:`~planner.replan.strategies` (the strategies and :class:`RepairInfo`), :mod:`~planner.replan.entry`
(:func:`repair`, :func:`scenario_after`, :class:`RepairJob`).

Time-0 of the repair scenario is t. Exceptions are typed: :class:`~planner.events.EventError` (an event that
does not fit), :class:`NotRepairable` (no solved plan to repair); "cannot plan" is a non-solved result.
"""

from ..events import Event, EventError, event_from_dict, events_from_list
from .entry import RepairJob, repair, scenario_after
from .fleet import START_RETRY_S as START_RETRY_S
from .fleet import START_RETRY_STEPS as START_RETRY_STEPS
from .fleet import FleetState, NotRepairable
from .states import _segment_square_distance as _segment_square_distance
from .states import _unchecked as _unchecked
from .states import plan_suffix, sense, splice, suffix
from .strategies import (
    Recoordinate,
    RepairInfo,
    RepairProblem,
    RepairStrategy,
    Replan,
    Reprioritize,
    ReprioritizeLNS,
    default_strategies,
)

__all__ = [
    "Event",
    "EventError",
    "FleetState",
    "NotRepairable",
    "Recoordinate",
    "RepairInfo",
    "RepairJob",
    "RepairProblem",
    "RepairStrategy",
    "Replan",
    "Reprioritize",
    "ReprioritizeLNS",
    "default_strategies",
    "event_from_dict",
    "events_from_list",
    "plan_suffix",
    "repair",
    "scenario_after",
    "sense",
    "splice",
    "suffix",
]
