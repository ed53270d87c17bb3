"""Plan repair benchmark (planner.replan, planner.simulate).

1. Warehouse, 100 robots (static_maps/warehouse.map tiled 2 x 2: 64 x 40 cells, seeded random starts and goals,
   the 8-connected disc model, method ``prioritized``): at t = a quarter of the longest robot's travel, one cell
   ahead on its path is blocked. The repair (FleetState with its D* Lite searches built beforehand) against
   planning the same fleet from scratch at that moment (prioritized, from the robots' states at t). Reported:
   planning times (validation apart), their ratio, and Γ of both spliced plans. Target: ratio <= 0.10 with
   the same or better Γ. With ``--lns``: also the opt-in strategy ``reprioritize+lns`` (LNS around the
   affected robots for ``--lns-budget`` s after its set-up): its planning time and Γ.
2. Office (static_maps/office.json): ``simulate``; the planning time of each discovery's repair. Target <= 0.2 s.
3. Lifelong: the 100-robot warehouse for ``--duration`` simulated seconds (default 600) with seeded random
   tasks: status (no invalid or stuck state), tasks completed, throughput (tasks per minute).

The compiled code is loaded first (:func:`planner.warmup.warm_up`, as a service worker does), so that no
trial's timing includes it. Timings are wall-clock on a shared machine: noisy. Run:
``python benchmarks/bench_replan.py [--trials 5] [--duration 600] [--skip-lifelong] [--json]``; with ``--json``
the last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from planner import GridMap, load_scenario, prioritized, solve, validate_plan
from planner.events import BlockCells
from planner.instances import random_instance
from planner.replan import FleetState, ReprioritizeLNS, splice
from planner.result import compute_metrics
from planner.simulate import random_tasks, simulate, simulate_lifelong, tick_length
from planner.warmup import warm_up

ROOT = Path(__file__).resolve().parents[1]
TARGET_RATIO = 0.10
TARGET_OFFICE_S = 0.2


def warehouse(n_robots: int, seed: int):
    base = load_scenario(ROOT / "static_maps" / "warehouse.json")
    grid = GridMap(np.tile(base.grid.occupancy, (2, 2)))
    return random_instance(grid, n_robots, seed, method="prioritized", name="warehouse-2x2", time_limit_s=60.0)


def _blocked_cell(s, plan, t):
    """A free cell on the longest robot's path ahead of it (2+ cells), away from every robot and goal."""
    g = s.grid
    trajs = sorted(plan.trajectories, key=lambda tr: -tr.arrival_time)
    pos = np.array([tr.position_at(t) for tr in plan.trajectories])
    goals = np.array([r.goal for r in s.robots])
    for tr in trajs:
        ahead = tr.samples[tr.samples[:, 0] > t + 2.0 / tr.speed]
        for x, y in ahead[:, 1:]:
            cell = tuple(int(v) for v in g.world_to_cell(np.array([x, y])))
            centre = g.cell_center(np.array(cell))
            near = np.hypot(*(np.vstack([pos, goals]) - centre).T).min()
            if near > 2.0 * g.resolution:
                return tr.robot_id, cell
    raise RuntimeError("no cell to block")


def bench_warehouse(trials: int, lns_budget: float | None = None) -> dict:
    rows = []
    for seed in range(trials):
        s = warehouse(100, seed)
        plan = solve(s, method="prioritized")
        if not plan.solved:
            rows.append({"seed": seed, "error": plan.reason})
            continue
        tau = tick_length(s)
        t = round(0.25 * max(tr.arrival_time for tr in plan.trajectories) / tau) * tau
        rid, cell = _blocked_cell(s, plan, t)
        fleet = FleetState(s, plan)
        t0 = time.perf_counter()
        fleet.prepare()
        prepare_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        rep = fleet.repair(t, [BlockCells((cell,))])
        repair_wall = time.perf_counter() - t0
        info = rep.diagnostics["repair"]
        # from scratch at the same moment: the repair scenario (robots at their states at t, the new map)
        state = FleetState(s, plan, strategies=[])
        scen_t = state._repair_scenario(t, state._apply([BlockCells((cell,))]))[1]
        t0, c0 = time.perf_counter(), time.process_time()
        scratch = prioritized.solve(scen_t, time_limit_s=60.0, seed=0)  # the method itself: no validation
        scratch_wall, scratch_cpu = time.perf_counter() - t0, time.process_time() - c0
        if scratch.solved:
            validate_plan(scen_t, scratch)
        row = {
            "seed": seed,
            "t": t,
            "blocked": list(cell),
            "on_path_of": rid,
            "repair_status": rep.status.value,
            "strategy": info.get("strategy"),
            "replanned": len(info.get("replanned", [])),
            "repair_planning_s": info["planning_time_s"],
            "repair_validation_s": info["validation_time_s"],
            "repair_wall_s": repair_wall,
            "dstar_prepare_s": prepare_s,
            "scratch_status": scratch.status.value,
        }
        if scratch.solved and rep.solved:
            by_id = {tr.robot_id: tr for tr in plan.trajectories}
            spliced = [splice(by_id[tr.robot_id], t, tr) for tr in scratch.trajectories]
            g_scratch = compute_metrics(spliced, s.weights).performance_index
            row |= {
                "scratch_planning_s": scratch_wall,
                "scratch_cpu_s": scratch_cpu,
                "repair_cpu_s": info["planning_cpu_s"],
                "ratio": info["planning_time_s"] / scratch_wall,
                "ratio_cpu": info["planning_cpu_s"] / scratch_cpu,
                "gamma_repair": rep.metrics.performance_index,
                "gamma_scratch": g_scratch,
            }
        if lns_budget is not None:
            refined = FleetState(s, plan, strategies=[ReprioritizeLNS(budget_s=lns_budget)])
            refined.prepare()
            out = refined.repair(t, [BlockCells((cell,))])
            if out.solved:
                lns = out.diagnostics.get("lns", {})
                row |= {
                    "lns_planning_s": out.diagnostics["repair"]["planning_time_s"],
                    "lns_replanned": len(out.diagnostics["repair"]["replanned"]),
                    "lns_iterations": lns.get("iterations") if isinstance(lns, dict) else None,
                    "gamma_lns": out.metrics.performance_index,
                }
        rows.append(row)
    ok = [r for r in rows if "ratio" in r]
    summary = {
        "trials": rows,
        "median_ratio": statistics.median(r["ratio"] for r in ok) if ok else None,
        "median_ratio_cpu": statistics.median(r["ratio_cpu"] for r in ok) if ok else None,
        "gamma_not_worse": sum(r["gamma_repair"] <= r["gamma_scratch"] + 1e-9 for r in ok),
        "solved": len(ok),
    }
    return summary


def bench_office() -> dict:
    s = load_scenario(ROOT / "static_maps" / "office.json")
    run = simulate(s)
    return {
        "status": run.status.value,
        "reason": run.reason,
        "repairs": run.replans,
        "repair_planning_s": list(run.repair_times_s),
        "max_repair_planning_s": max(run.repair_times_s, default=0.0),
    }


def bench_lifelong(duration: float, seed: int = 0) -> dict:
    s = warehouse(100, seed)
    tasks = random_tasks(s, 5000, seed)
    t0 = time.perf_counter()
    run = simulate_lifelong(s, tasks, duration_s=duration)
    wall = time.perf_counter() - t0
    rt = run.repair_times_s
    return {
        "status": run.status.value,
        "reason": run.reason,
        "duration_s": run.duration_s,
        "tasks_completed": run.tasks_completed,
        "throughput_per_min": run.throughput_per_min,
        "repairs": run.replans,
        "max_repair_planning_s": max(rt, default=0.0),
        "mean_repair_planning_s": float(np.mean(rt)) if rt else 0.0,
        "wall_s": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--skip-lifelong", action="store_true")
    ap.add_argument("--lns", action="store_true", help="also the opt-in repair strategy reprioritize+lns")
    ap.add_argument("--lns-budget", type=float, default=0.3, help="its LNS time (s) after its set-up")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warm_up()  # as the service's workers do: no trial pays for loading compiled code
    out = {"warehouse": bench_warehouse(args.trials, args.lns_budget if args.lns else None), "office": bench_office()}
    w = out["warehouse"]
    for r in w["trials"]:
        if "ratio" in r:
            print(
                f"warehouse seed {r['seed']}: repair {r['repair_planning_s'] * 1e3:.0f} ms ({r['strategy']}, "
                f"{r['replanned']} robots; validation {r['repair_validation_s'] * 1e3:.0f} ms) vs scratch "
                f"{r['scratch_planning_s'] * 1e3:.0f} ms: ratio {r['ratio']:.3f} (CPU {r['repair_cpu_s'] * 1e3:.0f} / "
                f"{r['scratch_cpu_s'] * 1e3:.0f} ms = {r['ratio_cpu']:.3f}); "
                f"Γ {r['gamma_repair']:.2f} vs {r['gamma_scratch']:.2f}"
            )
        else:
            print(f"warehouse seed {r['seed']}: {r}")
        if "gamma_lns" in r:
            print(
                f"   reprioritize+lns: {r['lns_planning_s'] * 1e3:.0f} ms ({r['lns_iterations']} LNS iterations, "
                f"{r['lns_replanned']} robots), Γ {r['gamma_lns']:.2f} (ratio to scratch "
                f"{r['lns_planning_s'] / r['scratch_planning_s']:.2f})"
            )
    print(
        f"warehouse: median ratio {w['median_ratio']:.3f}, CPU {w['median_ratio_cpu']:.3f} (target <= {TARGET_RATIO}); "
        f"Γ same or better in {w['gamma_not_worse']} of {w['solved']}"
    )
    o = out["office"]
    print(
        f"office: {o['status']}, {o['repairs']} repairs, max {o['max_repair_planning_s'] * 1e3:.0f} ms (target <= 200)"
    )
    if not args.skip_lifelong:
        out["lifelong"] = lf = bench_lifelong(args.duration)
        print(
            f"lifelong warehouse 100 robots, {lf['duration_s']:g} s: {lf['status']} ({lf['reason']}), "
            f"{lf['tasks_completed']} tasks, {lf['throughput_per_min']:.1f} per minute, {lf['repairs']} repairs "
            f"(max {lf['max_repair_planning_s'] * 1e3:.0f} ms, mean {lf['mean_repair_planning_s'] * 1e3:.0f} ms), "
            f"wall {lf['wall_s']:.0f} s"
        )
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
