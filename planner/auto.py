"""Method ``auto``: the seed paper's velocity planning where it works, prioritized planning where it does not.

Coordination-diagram planning keeps every robot's D* Lite path (slope- and turn-aware) and only decides who
waits, so it runs first when the robot count is within its limit; it fails fast (a pairwise test) when the
fixed paths deadlock, e.g. two robots swapping the ends of a corridor. Then, or when there are too many robots
for it, hill climbing over priority orders plans in space-time and may change the paths. The result names the
method that ran (``PlanResult.method``) and says why (``PlanResult.note``, ``diagnostics["auto"]``).
"""

from __future__ import annotations

from dataclasses import replace

from . import coordination, priority_search
from .base import SolveContext
from .result import PlanResult

__all__ = ["COORDINATION_SHARE", "METHOD", "solve"]

METHOD = "auto"
#: the part of the time limit coordination may use before hill climbing gets the rest
COORDINATION_SHARE = 0.6


def _sub_context(ctx: SolveContext, seconds: float, lo: float, hi: float) -> SolveContext:
    """A context with its own deadline whose progress maps to [lo, hi] of the caller's."""

    def progress(fraction: float, best: float | None) -> None:
        ctx.report(lo + (hi - lo) * fraction, best)

    sub = SolveContext(
        progress=progress, should_stop=ctx.should_stop, executor=ctx.executor, paths=ctx.paths, incumbent=ctx.incumbent
    )
    return sub.start(max(seconds, 0.0))


def solve(scenario, *, time_limit_s: float, seed: int, context: SolveContext | None = None) -> PlanResult:
    ctx = context or SolveContext().start(time_limit_s)
    n, limit = scenario.n_robots, coordination.MAX_ROBOTS
    tried = None
    if n <= limit:
        sub = _sub_context(ctx, COORDINATION_SHARE * ctx.time_left(), 0.0, COORDINATION_SHARE)
        res = coordination.solve(scenario, time_limit_s=sub.time_left(), seed=seed, context=sub)
        if res.solved:
            why = f"{n} robots (coordination takes up to {limit}) and their fixed paths admit a schedule"
            return _annotated(res, why, None)
        tried = res.reason
        why = f"coordination found no schedule on the fixed paths ({res.status.value}: {res.reason})"
        lo = COORDINATION_SHARE
    else:
        why = f"{n} robots is more than coordination takes ({limit})"
        lo = 0.0
    sub = _sub_context(ctx, ctx.time_left(), lo, 1.0)
    res = priority_search.solve(scenario, time_limit_s=sub.time_left(), seed=seed, context=sub)
    return _annotated(res, f"{why}, so hill climbing over priority orders", tried)


def _annotated(res: PlanResult, why: str, coordination_reason: str | None) -> PlanResult:
    info = {"ran": res.method, "why": why}
    if coordination_reason is not None:
        info["coordination"] = coordination_reason
    out = res.with_diagnostics(auto=info)
    note = f"auto chose {res.method}: {why}"
    if not res.solved:
        return replace(out, note=note, reason=f"{res.reason} (auto tried: {why})")
    return replace(out, note=note)
