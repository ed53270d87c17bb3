"""Method ``coordination``: velocity planning in the coordination diagram with distributed selection
(Guo & Parker, "A distributed and optimal motion planning approach for multiple mobile robots", ICRA 2002).

Every robot keeps its D* Lite path (:func:`planner.paths.plan_paths`); the planner only decides, time step
by time step, which robots move at their fixed speed and which halt. The coordination diagram is the
lattice Π_i {0..K_i} of :class:`~planner.collision.Lattice`; its obstacles are the pairwise collision
regions of :class:`~planner.collision.CollisionRegions`, whose threshold makes every lattice step safe in
continuous time. A schedule is a monotone lattice path from the origin to (K_1..K_N) minimising

    f_vp = β1·d + β2·t_idle + β3·p    per step,

d the step's N-dimensional Euclidean length (m), t_idle the halted robots not yet at their goal × Δt, p the
time the search's owner halts while another robot moves (its yield penalty); collision regions (ρ) are
impassable.

The package, one idea a module:

- :mod:`~planner.coordination.problem`: the diagram, the f_vp weights and the pairwise deadlock proof;
- :mod:`~planner.coordination.search`: the anytime A* over the diagram (compiled core
  :mod:`planner._coordination_core`);
- :mod:`~planner.coordination.trajectories`: a schedule's timed trajectories;
- :mod:`~planner.coordination.selection`: distributed selection of the lowest-Γ candidate, and where the
  candidates run;
- :mod:`~planner.coordination.diagnostics`: the typed diagnostics the scene and the API read;
- :mod:`~planner.coordination.method`: the registered planner, :func:`solve`;
- :mod:`~planner.coordination.baseline`: the explicit lattice graph (tests and benchmarks only).
"""

from .diagnostics import CandidateReport, CoordinationDiagnostics, DiagnosticsFormatError, RegionReport
from .method import MAX_ROBOTS, METHOD, solve
from .problem import CoordinationOptions, CoordinationProblem
from .search import ANYTIME_RUNS, CoordinationSearch, ScheduleResult, search_schedule
from .selection import Candidate, CandidateTask, run_candidate, run_candidates, select
from .trajectories import schedule_trajectories

__all__ = [
    "ANYTIME_RUNS",
    "MAX_ROBOTS",
    "METHOD",
    "Candidate",
    "CandidateReport",
    "CandidateTask",
    "CoordinationDiagnostics",
    "CoordinationOptions",
    "CoordinationProblem",
    "CoordinationSearch",
    "DiagnosticsFormatError",
    "RegionReport",
    "ScheduleResult",
    "run_candidate",
    "run_candidates",
    "schedule_trajectories",
    "search_schedule",
    "select",
    "solve",
]
