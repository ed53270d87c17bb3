"""Prioritized planning benchmark on MovingAI instances in MAPF mode (4-connected, unit time).

Maps random-32-32-10 and room-32-32-4, the first K = 32, 64, 128, 256 agents of ``*-random-1.scen``. For
each instance: method ``prioritized`` (the longest-first order, once) and ``hill-climbing`` with the sum of
costs as its objective under ``--time-limit`` (anytime: the time of its first feasible order and of its best
one are reported). SOC is divided by the sum of the individual shortest paths, a lower bound computed with
scipy's compiled breadth-first search (``scipy.sparse.csgraph``) on the free cells, independently of the
planner. Every solved plan is checked by the continuous validator.

Targets: 128 agents on random-32-32-10 with SOC <= 3150 within 30 s (ECBS w=1.5: 3082, LaCAM3: 3121);
256 agents solved.

Run: ``python benchmarks/bench_prioritized.py [--time-limit 30] [--workers 1] [--json]``; with ``--json`` the
last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from planner import (
    ProcessExecutor,
    SerialExecutor,
    SolveContext,
    load_movingai_scenario,
    prioritized,
    priority_search,
    validate_plan,
)
from planner.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DIR = ROOT / "static_maps" / "movingai"
# ../shared/movingai/README.md: (CBS, ECBS w=1.5, LaCAM3, PIBT) sums of costs, None where not given
REFERENCE = {
    ("random-32-32-10", 32): (770, 771, 771, 791),
    ("random-32-32-10", 64): (None, 1424, 1439, 1712),
    ("random-32-32-10", 128): (None, 3082, 3121, 4147),
    ("random-32-32-10", 256): (None, 6540, 6870, 9976),
}
TARGET_SOC_128 = 3150


def lower_bound(s: Scenario) -> int:
    """Σ of the robots' shortest 4-connected path lengths, by scipy's BFS on the free cells."""
    free = ~s.grid.occupancy
    h, w = free.shape
    idx = np.arange(h * w).reshape(h, w)
    src, dst = [], []
    for a, b in ((free[:, :-1] & free[:, 1:], (0, 1)), (free[:-1, :] & free[1:, :], (1, 0))):
        r, c = np.nonzero(a)
        src.append(idx[r, c])
        dst.append(idx[r + b[0], c + b[1]])
    src, dst = np.concatenate(src), np.concatenate(dst)
    graph = sparse.coo_matrix((np.ones(src.size), (src, dst)), shape=(h * w, h * w)).tocsr()
    cells = lambda key: [int(idx[int(p[1]), int(p[0])]) for p in (getattr(r, key) for r in s.robots)]  # noqa: E731
    starts, goals = cells("start"), cells("goal")
    dist = csgraph.shortest_path(graph, directed=False, unweighted=True, indices=goals)
    return int(sum(dist[i, starts[i]] for i in range(len(starts))))


def run_instance(path: Path, name: str, agents: int, args: argparse.Namespace, executor) -> dict:
    s = load_movingai_scenario(path / f"{name}.map", path / f"{name}-random-1.scen", agents)
    lb = lower_bound(s)
    t0 = time.perf_counter()
    fixed = prioritized.solve(s, time_limit_s=args.time_limit, seed=args.seed)
    t_fixed = time.perf_counter() - t0
    if fixed.solved:
        validate_plan(s, fixed)
    if round(fixed.diagnostics.get("lower_bound_sum_of_costs", lb)) != lb:
        raise RuntimeError(f"{name}/{agents}: planner lower bound differs from scipy's BFS ({lb})")

    history: list[tuple[float, float]] = []
    start = time.perf_counter()

    def progress(_fraction: float, best: float | None) -> None:
        if best is not None and (not history or best < history[-1][1]):
            history.append((time.perf_counter() - start, best))

    ctx = SolveContext(progress=progress, executor=executor).start(args.time_limit)
    hc = priority_search.solve(s, time_limit_s=args.time_limit, seed=args.seed, context=ctx, objective="soc")
    t_hc = time.perf_counter() - start
    if hc.solved:
        validate_plan(s, hc)
    target_t = None
    if (name, agents) == ("random-32-32-10", 128):
        target_t = next((t for t, b in history if b <= TARGET_SOC_128), None)
    return {
        "map": name,
        "agents": agents,
        "lower_bound": lb,
        "prioritized_solved": fixed.solved,
        "prioritized_soc": fixed.metrics.sum_of_costs if fixed.solved else None,
        "prioritized_time_s": round(t_fixed, 4),
        "hill_climbing_solved": hc.solved,
        "hill_climbing_soc": hc.metrics.sum_of_costs if hc.solved else None,
        "hill_climbing_ratio": round(hc.metrics.sum_of_costs / lb, 4) if hc.solved else None,
        "hill_climbing_first_s": round(history[0][0], 3) if history else None,
        "hill_climbing_best_s": round(history[-1][0], 3) if history else None,
        "hill_climbing_total_s": round(t_hc, 3),
        "time_to_soc_3150_s": round(target_t, 3) if target_t is not None else None,
        "evaluations": hc.diagnostics.get("evaluations"),
        "reason": None if hc.solved else hc.reason,
    }


def _fmt(v, spec: str = "") -> str:
    return "-" if v is None else format(v, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=DEFAULT_DIR, help="folder of the MovingAI files")
    ap.add_argument("--maps", default="random-32-32-10,room-32-32-4")
    ap.add_argument("--agents", default="32,64,128,256")
    ap.add_argument("--time-limit", type=float, default=30.0, help="seconds per hill-climbing run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help="> 1: evaluate priority orders in worker processes")
    ap.add_argument("--json", action="store_true", help="end with one line of JSON")
    args = ap.parse_args()

    prioritized.warm_up()  # compile outside the timings
    executor = ProcessExecutor(args.workers) if args.workers > 1 else SerialExecutor()
    rows = []
    try:
        for name in args.maps.split(","):
            for k in (int(a) for a in args.agents.split(",")):
                rows.append(run_instance(args.dir, name, k, args, executor))
                r = rows[-1]
                print(
                    f"{name:>16} {k:4d}  LB {r['lower_bound']:5d} | prioritized "
                    f"{_fmt(r['prioritized_soc'], '6.0f')} {r['prioritized_time_s']:6.3f} s | hill-climbing "
                    f"{_fmt(r['hill_climbing_soc'], '6.0f')} ×{_fmt(r['hill_climbing_ratio'], '.3f')} "
                    f"first {_fmt(r['hill_climbing_first_s'], '.2f')} s best {_fmt(r['hill_climbing_best_s'], '.2f')}"
                    f" s ({r['evaluations']} orders)",
                    flush=True,
                )
    finally:
        if hasattr(executor, "close"):
            executor.close()

    print()
    print("| map | K | LB | prioritized SOC | hill-climbing SOC | SOC / LB | first / best (s) | ECBS w=1.5 | LaCAM3 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ref = REFERENCE.get((r["map"], r["agents"]), (None,) * 4)
        print(
            f"| {r['map']} | {r['agents']} | {r['lower_bound']} | {_fmt(r['prioritized_soc'], '.0f')} | "
            f"{_fmt(r['hill_climbing_soc'], '.0f')} | {_fmt(r['hill_climbing_ratio'], '.3f')} | "
            f"{_fmt(r['hill_climbing_first_s'], '.2f')} / {_fmt(r['hill_climbing_best_s'], '.2f')} | "
            f"{_fmt(ref[1])} | {_fmt(ref[2])} |"
        )
    by = {(r["map"], r["agents"]): r for r in rows}
    r128 = by.get(("random-32-32-10", 128))
    targets = {
        "random128_soc": r128["hill_climbing_soc"] if r128 else None,
        "random128_time_to_3150_s": r128["time_to_soc_3150_s"] if r128 else None,
        "random128_target_met": bool(
            r128 and r128["time_to_soc_3150_s"] is not None and r128["time_to_soc_3150_s"] <= 30.0
        ),
        "solved_256": {m: by[(m, 256)]["hill_climbing_solved"] for m, k in by if k == 256},
    }
    print(f"targets: {targets}")
    if args.json:
        print(json.dumps({"time_limit_s": args.time_limit, "instances": rows, "targets": targets}, default=_nan))


def _nan(v):
    return None if isinstance(v, float) and math.isnan(v) else str(v)


if __name__ == "__main__":
    main()
