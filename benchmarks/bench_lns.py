"""Large neighbourhood search benchmark (method ``lns``) on MovingAI instances in MAPF mode.

Instances: random-32-32-10 with K = 128 and 256 (``*-random-1.scen``), room-32-32-4 with K = 256 (where
every priority order fails: the LNS2 repair case), random-64-64-10 with K = 400, 700, 1000
(``*-gen-1.scen``); 4-connected unit moves, unit time, vertex and swap conflicts. Per instance: ``lns`` with
the sum of costs as its objective under ``--time-limit`` (seed 0): solved, SOC, makespan, how it started
(the initial method's plan or the repair), time to the first collision-free plan, iterations; SOC divided by
the reference LaCAM3 30 s SOC and by ECBS w=1.5 (../shared/movingai/README.md, measured on this kind of
2-core machine). Every solved plan is checked by the continuous validator.

Targets: SOC ratio vs LaCAM3 <= 1.00 and vs ECBS <= 1.02 where ECBS has a figure; room-32-32-4 K=256 solved.

With ``--replanners`` it instead compares LNS's two MAPF-mode replanners in the same run: from ``lacam``'s
first plan of each instance, ``--time-limit`` seconds of refinement (objective ``soc``, seed 0) replanning
with SIPP (:mod:`planner.sipp`, the default) and with the space-time A* (``LNSSearch(sipp=False)``), both with
one worker (the A* replanner has one table), printing
iterations per second, the SOC reached, and the ratios SIPP / A* (warehouse-20-40-10-2-1 with 400 and 1000
agents and empty-48-48 with 1000 join the instances). Both plans are checked by the continuous validator.

Run: ``python benchmarks/bench_lns.py [--time-limit 30] [--only random-32-32-10:128] [--replanners] [--json]``;
with ``--json`` the last line is a JSON object.
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from pathlib import Path

from planner import lacam, lns, load_movingai_scenario, solve, validate_plan
from planner.base import SolveContext
from planner.methods import default_registry
from planner.prioritized import PrioritizedPlanner
from planner.registry import MethodInfo, Registry

ROOT = Path(__file__).resolve().parents[1]
MAPS = ROOT / "static_maps" / "movingai"
# ../shared/movingai/README.md: (LaCAM3 30 s SOC, ECBS w=1.5 SOC or None)
REFERENCE = {
    ("random-32-32-10", 128): (3034, 3082),
    ("random-32-32-10", 256): (6334, 6540),
    ("room-32-32-4", 256): (15834, None),
    ("random-64-64-10", 400): (17589, 17731),
    ("random-64-64-10", 700): (33446, None),
    ("random-64-64-10", 1000): (54190, None),
}
SCEN = {"random-32-32-10": "random-1", "room-32-32-4": "random-1", "random-64-64-10": "gen-1"}
# --replanners: the instances above plus these (LaCAM3 30 s SOC, ../shared/movingai/README.md)
REPLAN_EXTRA = {("warehouse-20-40-10-2-1", 400): 67157, ("warehouse-20-40-10-2-1", 1000): 177705,
                ("empty-48-48", 1000): 45170}  # fmt: skip


def _registry(**params) -> Registry:
    reg = Registry()
    for info in default_registry():
        if info.name == lns.METHOD:
            info = MethodInfo(info.name, functools.partial(lns.solve, **params), info.description)
        reg.add(info)
    return reg


def run_one(name: str, k: int, time_limit: float, seed: int) -> dict:
    s = load_movingai_scenario(MAPS / f"{name}.map", MAPS / f"{name}-{SCEN[name]}.scen", k)
    t0 = time.perf_counter()
    plan = solve(s, method=lns.METHOD, time_limit_s=time_limit, seed=seed, registry=_registry(objective="soc"))
    wall = time.perf_counter() - t0
    lacam, ecbs = REFERENCE[(name, k)]
    row = {"map": name, "agents": k, "solved": plan.solved, "status": plan.status.value, "wall_s": round(wall, 2)}
    d = plan.diagnostics
    if plan.solved:  # solve() ran the continuous validator
        soc = plan.metrics.sum_of_costs
        row |= {
            "soc": soc,
            "makespan": plan.metrics.makespan,
            "start": d.get("start"),
            "initial_soc": d.get("initial_objective"),
            "first_solution_s": round(d.get("first_solution_s", float("nan")), 2),
            "iterations": d.get("iterations"),
            "accepted": d.get("accepted_moves"),
            "ratio_lacam3": round(soc / lacam, 4),
            "ratio_ecbs": round(soc / ecbs, 4) if ecbs else None,
        }
    else:
        row |= {"reason": plan.reason}
    row |= {
        "repair_iterations": d.get("repair_iterations"),
        "initial_colliding_pairs": d.get("initial_colliding_pairs"),
    }
    return row


def _scen(name: str) -> str:
    return SCEN.get(name, "gen-1")


def compare_replanners(name: str, k: int, time_limit: float, seed: int) -> dict:
    """From lacam's first plan: ``time_limit`` s of LNS refinement with SIPP, then with the space-time A*."""
    s = load_movingai_scenario(MAPS / f"{name}.map", MAPS / f"{name}-{_scen(name)}.scen", k)
    first = lacam.solve(s, time_limit_s=60.0, seed=seed, anytime=False)
    row: dict = {"map": name, "agents": k, "first_soc": first.metrics.sum_of_costs if first.metrics else None}
    if not first.solved:
        return row | {"status": first.status.value}
    planner = PrioritizedPlanner(s)
    paths = lns.lattice_paths(planner, first)
    for label, sipp in (("sipp", True), ("astar", False)):
        ctx = SolveContext().start(time_limit)
        search = lns.LNSSearch(planner, objective="soc", seed=seed, context=ctx, sipp=sipp, workers=1)
        search.load(paths)
        t0 = time.perf_counter()
        search.refine()
        wall = time.perf_counter() - t0
        plan = planner.to_plan(search.result(), lns.METHOD)
        validate_plan(s, plan)
        row |= {
            f"{label}_iterations": search.stats.iterations,
            f"{label}_per_s": round(search.stats.iterations / wall, 1),
            f"{label}_soc": plan.metrics.sum_of_costs,
        }
    row["iterations_ratio"] = round(row["sipp_per_s"] / max(row["astar_per_s"], 1e-9), 2)
    row["soc_ratio"] = round(row["sipp_soc"] / row["astar_soc"], 4)
    ref = REFERENCE.get((name, k), (REPLAN_EXTRA.get((name, k)),))[0]
    row["sipp_ratio_lacam3"] = round(row["sipp_soc"] / ref, 4) if ref else None
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", action="append", help="MAP:K, e.g. room-32-32-4:256 (repeatable)")
    ap.add_argument("--replanners", action="store_true", help="compare SIPP with the space-time A*")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    todo = list(REFERENCE) + (list(REPLAN_EXTRA) if args.replanners else [])
    if args.only:
        want = {(m, int(k)) for m, k in (o.rsplit(":", 1) for o in args.only)}
        todo = [key for key in todo if key in want]
    rows = []
    if args.replanners:
        for name, k in todo:
            row = compare_replanners(name, k, args.time_limit, args.seed)
            rows.append(row)
            if "sipp_soc" in row:
                print(
                    f"{name:22s} K={k:5d}  first {row['first_soc']:7.0f}  SIPP {row['sipp_per_s']:7.1f} it/s SOC "
                    f"{row['sipp_soc']:7.0f}  A* {row['astar_per_s']:6.1f} it/s SOC {row['astar_soc']:7.0f}  "
                    f"it/s x{row['iterations_ratio']}  SOC {row['soc_ratio']}  vs LaCAM3 {row['sipp_ratio_lacam3']}",
                    flush=True,
                )
            else:
                print(f"{name:22s} K={k:5d}  lacam: {row['status']}", flush=True)
        if args.json:
            print(json.dumps({"time_limit_s": args.time_limit, "seed": args.seed, "replanners": rows}))
        return
    for name, k in todo:
        row = run_one(name, k, args.time_limit, args.seed)
        rows.append(row)
        lacam, ecbs = REFERENCE[(name, k)]
        if row["solved"]:
            print(
                f"{name:16s} K={k:5d}  SOC {row['soc']:8.0f}  LaCAM3 {lacam:6d} ({row['ratio_lacam3']:.3f})  "
                f"ECBS {ecbs or '-':>6} ({row['ratio_ecbs'] or '-'})  first {row['first_solution_s']} s "
                f"({row['start']})  iterations {row['iterations']}",
                flush=True,
            )
        else:
            print(f"{name:16s} K={k:5d}  {row['status']}: {row['reason']}", flush=True)
    if args.json:
        print(json.dumps({"time_limit_s": args.time_limit, "seed": args.seed, "rows": rows}))


if __name__ == "__main__":
    main()
