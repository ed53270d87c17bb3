"""Coordination-diagram benchmark: scaling with the number of robots, and A* against scipy's Dijkstra.

Map: an open 64×64 grid (1 m cells). N robots (radius 0.35 m, 1 m/s) start on a circle of radius 26 m
around the centre and drive to the nearly antipodal point (rotated by ``--offset`` rad, default 0.1, so
that no two paths are exactly head-on): every pair's D* Lite paths cross near the centre.

1. ``scaling``: ``planner.solve(method="coordination")`` for N = 2 .. ``--n-max`` under a ``--time-limit``
   (default 10 s), with the default executor (in-process, or local worker processes when that pays):
   wall time, nodes expanded and generated (all candidates), the largest candidate search's memory, Γ,
   whether the selected schedule is proven optimal, and its gap to the proven lower bound. Also robot
   0's candidate alone, in-process: the time to its first schedule (weighted A*, w = 5) and to the end
   of the anytime search.
2. ``dijkstra_ratio``: for N = 3, the optimal A* (``CoordinationSearch``, weight 1, pairwise tables
   included) over ``scipy.sparse.csgraph.dijkstra`` from the origin on the explicit lattice graph with
   the same edge costs (``explicit_lattice_graph``, built outside the timing), median of ``--runs``.
   Two instances: the circle with N = 3, sampled with the step that keeps the explicit graph under
   ``--dijkstra-nodes`` nodes (the default step would need ~3·10⁷ nodes and ~3 GB), and a harder one at
   the default step: three robots of ``static_maps/office.json`` (mail, coffee, guide) that share the
   corridor, where one must wait for another to clear it (4.6·10⁶ lattice nodes). The headline ratio is
   the larger of the two. Target ≤ 3, and the same optimum (asserted).

Run: ``python benchmarks/bench_coordination.py [--json]``; with ``--json`` the last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from _timing import median_time
from scipy.sparse.csgraph import dijkstra

from planner import GridMap, Robot, Scenario, default_registry, load_scenario, solve
from planner.coordination import CoordinationProblem, CoordinationSearch, search_schedule
from planner.coordination.baseline import explicit_lattice_graph


def crossing_scenario(n: int, *, size: int = 64, radius: float = 26.0, offset: float = 0.1) -> Scenario:
    """N robots on a circle, each driving to the nearly antipodal point (cell centres)."""
    c = size / 2
    robots = []
    for i in range(n):
        a = 2 * math.pi * i / n
        b = a + math.pi + offset
        start = (math.floor(c + radius * math.cos(a)) + 0.5, math.floor(c + radius * math.sin(a)) + 0.5)
        goal = (math.floor(c + radius * math.cos(b)) + 0.5, math.floor(c + radius * math.sin(b)) + 0.5)
        robots.append(Robot(f"r{i}", start, goal, 0.35, 1.0))
    return Scenario(f"circle-{n}", GridMap(np.zeros((size, size), dtype=bool), 1.0), tuple(robots))


def bench_scaling(n: int, time_limit: float, offset: float) -> dict:
    s = crossing_scenario(n, offset=offset)
    t0 = time.perf_counter()
    registry = default_registry()
    info = registry.get("coordination")
    if info.max_robots is not None and n > info.max_robots:
        return {"n": n, "status": f"over max_robots={info.max_robots}"}
    r = solve(s, method="coordination", time_limit_s=time_limit, registry=registry)
    wall = time.perf_counter() - t0
    d = r.diagnostics.get("coordination")
    cands = [c.to_json() for c in d.candidates] if d is not None else []
    sel = next((c for c in cands if d is not None and c["owner"] == d.selected), None)
    row = {
        "n": n,
        "status": r.status.value,
        "time_s": round(wall, 3),
        "expanded": int(sum(c["expanded"] for c in cands)),
        "generated": int(sum(c["generated"] for c in cands)),
        "memory_mb": round(max((c["memory_bytes"] for c in cands), default=0) / 1e6, 1),
        "performance_index": round(r.metrics.performance_index, 3) if r.metrics else None,
        "makespan": round(r.metrics.makespan, 3) if r.metrics else None,
        "optimal": bool(sel and sel["optimal_on_lattice"]),
        "gap": round(sel["cost"] / sel["lower_bound"] - 1, 4) if sel and sel["lower_bound"] else None,
        "executor": d.executor if d is not None else None,
    }
    row.update(_single_candidate(s, time_limit))
    return row


def _single_candidate(s: Scenario, time_limit: float) -> dict:
    problem = CoordinationProblem.from_scenario(s)
    t0 = time.perf_counter()
    CoordinationSearch(problem, 0, weight=5.0).run(deadline=time.monotonic() + time_limit)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    full = search_schedule(problem, 0, deadline=time.monotonic() + time_limit)
    return {
        "first_schedule_s": round(t_first, 4),
        "candidate_s": round(time.perf_counter() - t0, 3),
        "candidate_optimal": full.optimal,
    }


def bench_dijkstra(offset: float, max_nodes: float, runs: int) -> list[dict]:
    s = crossing_scenario(3, offset=offset)
    fine = CoordinationProblem.from_scenario(s)
    # the step at which Π(K_i + 1) stays under max_nodes
    step = float(fine.lattice.step_length.max()) * (np.prod(fine.lattice.steps + 1) / max_nodes) ** (1 / 3)
    office = load_scenario(Path(__file__).resolve().parents[1] / "static_maps" / "office.json")
    office = office.replace(robots=tuple(r for r in office.robots if r.id in ("mail", "coffee", "guide")))
    return [
        _versus_dijkstra("circle-3", CoordinationProblem.from_scenario(s, step=step), runs),
        _versus_dijkstra("office-3", CoordinationProblem.from_scenario(office), runs),
    ]


def _versus_dijkstra(name: str, problem: CoordinationProblem, runs: int) -> dict:
    graph, src, dst = explicit_lattice_graph(problem, 0)
    dijkstra(graph, directed=True, indices=src)  # warm-up

    def astar():
        return CoordinationSearch(problem, 0).run()

    res = astar()  # warm-up: compiles
    t_astar = median_time(astar, runs)
    t_dij = median_time(lambda: dijkstra(graph, directed=True, indices=src), runs)
    ref = float(dijkstra(graph, directed=True, indices=src)[dst])
    assert math.isclose(ref, res.cost, rel_tol=1e-9), (ref, res.cost)
    return {
        "instance": name,
        "step_m": round(float(problem.lattice.step_length.max()), 4),
        "lattice_nodes": int(graph.shape[0]),
        "edges": int(graph.nnz),
        "optimum": round(res.cost, 6),
        "astar_ms": round(t_astar * 1e3, 3),
        "dijkstra_ms": round(t_dij * 1e3, 3),
        "expanded": res.expanded,
        "ratio": round(t_astar / t_dij, 5),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-min", type=int, default=2)
    ap.add_argument("--n-max", type=int, default=8)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--offset", type=float, default=0.1, help="goal rotation off the antipode (rad)")
    ap.add_argument("--dijkstra-nodes", type=float, default=2e6, help="explicit lattice size for the ratio")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", action="store_true", help="end with one line of JSON")
    args = ap.parse_args()

    solve(crossing_scenario(2, offset=args.offset), method="coordination")  # warm-up: numba cache, imports
    rows = [bench_scaling(n, args.time_limit, args.offset) for n in range(args.n_min, args.n_max + 1)]
    head = (
        f"{'N':>2} {'status':>8} {'time s':>7} {'expanded':>9} {'generated':>9} {'mem MB':>7} {'Γ':>8} "
        f"{'optimal':>7} {'gap':>7} {'1st sched s':>11} {'cand. s':>7}  executor"
    )
    print(f"open 64x64 map, robots on a circle swapping to near-antipodes (offset {args.offset} rad), "
          f"time limit {args.time_limit:g} s")  # fmt: skip
    print(head)
    for r in rows:
        if "time_s" not in r:
            print(f"{r['n']:>2} {r['status']}")
            continue
        gap = f"{r['gap']:.2%}" if r["gap"] is not None else "-"
        gamma = f"{r['performance_index']:.2f}" if r["performance_index"] is not None else "-"
        print(
            f"{r['n']:>2} {r['status']:>8} {r['time_s']:>7.2f} {r['expanded']:>9} {r['generated']:>9} "
            f"{r['memory_mb']:>7.1f} {gamma:>8} {r['optimal']!s:>7} {gap:>7} {r['first_schedule_s']:>11.4f} "
            f"{r['candidate_s']:>7.2f}  {r['executor']}"
        )
    solved = [r["n"] for r in rows if r.get("status") == "solved" and r["time_s"] <= args.time_limit + 0.5]
    proven = [r["n"] for r in rows if r["n"] in solved and r["optimal"]]
    print(f"largest N solved within {args.time_limit:g} s: {max(solved, default=None)}; "
          f"proven optimal: {max(proven, default=None)}")  # fmt: skip
    dij = bench_dijkstra(args.offset, args.dijkstra_nodes, args.runs)
    for d in dij:
        print(
            f"N=3 {d['instance']}: explicit lattice (step {d['step_m']} m, {d['lattice_nodes']} nodes, {d['edges']} "
            f"edges): A* {d['astar_ms']:.2f} ms ({d['expanded']} expansions), scipy dijkstra "
            f"{d['dijkstra_ms']:.1f} ms, ratio {d['ratio']:.4f} (target <= 3), same optimum {d['optimum']}"
        )
    if args.json:
        print(json.dumps({
            "dijkstra_ratio": max(d["ratio"] for d in dij),
            "largest_n_solved": max(solved, default=None),
            "largest_n_proven_optimal": max(proven, default=None),
            "scaling": rows,
            "dijkstra": dij,
        }))  # fmt: skip


if __name__ == "__main__":
    main()
