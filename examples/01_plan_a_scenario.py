"""Plan a scenario from Python: load a shipped scenario, plan it, check it, read the answer.

``planner.solve`` runs a method from the registry (here ``auto``) and passes every solved plan through the
independent validator; "cannot plan" comes back as a status with a reason, never as an exception.

Run: ``python examples/01_plan_a_scenario.py [SCENARIO.json]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from planner import PlanResult, load_scenario, solve, validate_plan

ROOT = Path(__file__).resolve().parents[1]


def main(path: str | Path = ROOT / "static_maps" / "crossing.json") -> PlanResult:
    scenario = load_scenario(path)
    result = solve(scenario, method="auto", time_limit_s=20.0, seed=0)
    why = f" ({result.reason})" if result.reason else ""
    print(f"{scenario.name}: {result.status.value} by {result.method}{why}")
    m = result.metrics  # None unless solved
    if m is not None:
        validate_plan(scenario, result)  # solve() already did: raises PlanViolation if unsafe
        print(f"  Γ {m.performance_index:.2f}, makespan {m.makespan:.2f} s, idle {m.total_idle_time:.2f} s")
        for t in result.trajectories:
            print(f"  {t.robot_id}: arrives at {t.arrival_time:.2f} s after {t.length:.2f} m")
    return result


if __name__ == "__main__":
    main(*sys.argv[1:2])
