"""D* Lite benchmark: first plan vs scipy's compiled Dijkstra, and incremental repair vs a fresh plan.

512×512 grid, 20 % random obstacles, fixed seed, α3 = 0. Medians of ``--runs`` runs after a warm-up that
excludes compilation.

1. ``first_plan_vs_scipy``: D* Lite's first plan (init + search + path extraction) over
   ``scipy.sparse.csgraph.dijkstra`` single-source on exactly the same graph (exported by
   ``CostGrid.to_csgraph``, built outside the timing). Target ≤ 1.0.
2. ``replan_speedup``: the robot moves a quarter along its path, a 7×7 obstacle blocks the path just
   ahead; a fresh D* Lite plan from the new start on the changed map over the incremental repair
   (``update_cells`` + ``plan``, re-inflation included). Target ≥ 20.

Run: ``python benchmarks/bench_dstar.py [--json]``; with ``--json`` the last line is a JSON object.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import time

import numpy as np
from _timing import median_time
from scipy.sparse.csgraph import dijkstra

from planner.costgrid import CostGrid
from planner.dstar import DStarLite
from planner.maps import GridMap


def make_problem(size: int, density: float, seed: int) -> tuple[GridMap, tuple[int, int], tuple[int, int]]:
    """A random grid and a start/goal pair near opposite corners, connected by a free path."""
    rng = np.random.default_rng(seed)
    occ = rng.random((size, size)) < density
    occ[:4, :4] = False
    occ[-4:, -4:] = False
    return GridMap(occ, 1.0), (1, 1), (size - 2, size - 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--density", type=float, default=0.20)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--json", action="store_true", help="end with one line of JSON")
    args = ap.parse_args()

    grid, start, goal = make_problem(args.size, args.density, args.seed)
    clearance = 0.35 + 0.05
    costs = CostGrid(grid, clearance)
    graph = costs.to_csgraph()
    src = int(costs.index(start))

    def first_plan():
        return DStarLite(costs, start, goal).plan()

    path = first_plan()  # warm-up: compiles
    dijkstra(graph, directed=True, indices=src)
    t_dstar = median_time(first_plan, args.runs)
    t_scipy = median_time(lambda: dijkstra(graph, directed=True, indices=src), args.runs)
    ref = dijkstra(graph, directed=True, indices=src)[int(costs.index(goal))]
    assert np.isclose(ref, path.cost), (ref, path.cost)

    # (2) the robot advances a quarter along its path; a 7×7 block appears just ahead of it.
    base = DStarLite(copy.deepcopy(costs), start, goal)
    p0 = base.plan()
    k = len(p0.cells) // 4
    here = tuple(int(v) for v in p0.cells[k])
    ahead = p0.cells[min(k + 6, len(p0.cells) - 1)]
    block = np.array([(ahead[0] + dr, ahead[1] + dc) for dr in range(-3, 4) for dc in range(-3, 4)])
    block = block[np.all((block >= 0) & (block < args.size), axis=1)]
    base.move_to(here)
    base.plan()  # the robot re-queries as it moves (no map change yet)

    def incremental():
        d = copy.deepcopy(base)
        t0 = time.perf_counter()
        d.update_cells(block, True)
        p = d.plan()
        return time.perf_counter() - t0, p

    changed = copy.deepcopy(costs)
    changed.set_cells(block, True)

    def fresh():
        return DStarLite(changed, here, goal).plan()

    incremental()
    fresh()
    inc_runs = [incremental() for _ in range(args.runs)]
    t_inc = statistics.median(t for t, _ in inc_runs)
    t_fresh = median_time(fresh, args.runs)
    p_inc, p_fresh = inc_runs[0][1], fresh()
    assert np.isclose(p_inc.cost, p_fresh.cost), (p_inc.cost, p_fresh.cost)

    r1, r2 = t_dstar / t_scipy, t_fresh / t_inc
    print(f"grid {args.size}x{args.size}, {args.density:.0%} obstacles, seed {args.seed}, {args.runs} runs")
    print(f"path: {len(path.cells)} cells, cost {path.cost:.2f}, {path.expansions} expansions")
    print(f"first plan: D* Lite {t_dstar * 1e3:8.2f} ms  scipy dijkstra {t_scipy * 1e3:8.2f} ms  ratio {r1:.3f}")
    print(
        f"replan:     fresh   {t_fresh * 1e3:8.2f} ms  incremental    {t_inc * 1e3:8.2f} ms  "
        f"speed-up {r2:.1f}x ({p_inc.expansions} vs {p_fresh.expansions} expansions)"
    )
    result = {
        "first_plan_vs_scipy": round(r1, 4),
        "replan_speedup": round(r2, 2),
        "dstar_first_ms": round(t_dstar * 1e3, 3),
        "scipy_dijkstra_ms": round(t_scipy * 1e3, 3),
        "fresh_replan_ms": round(t_fresh * 1e3, 3),
        "incremental_replan_ms": round(t_inc * 1e3, 3),
        "first_expansions": path.expansions,
        "incremental_expansions": p_inc.expansions,
        "fresh_expansions": p_fresh.expansions,
    }
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
