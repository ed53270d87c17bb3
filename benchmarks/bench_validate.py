"""The independent validator at fleet scale: the pairwise check with its broad phase vs the brute force.

Real plans: ``lacam`` on MovingAI random-64-64-10 (its gen-1 scenario, first K agents, MAPF mode) for
K = 100, 300, 1000, and ``lacam`` in the disc model on ``static_maps/warehouse-fleet.json``. The planner is
called directly (not through :func:`planner.solve`, which would validate once more). On each plan: the time
of the new pairwise check (``planner.validate._check_pairs``), of the old brute force kept here as the baseline
(every pair over every global sample interval, in chunks), their ratio; the map-clearance check
(``_check_static``) and the whole :func:`planner.find_violations`. Both pairwise checks must agree (the same
violations, same times), on the plan and on a copy where every robot's plan is delayed so that the fleet
collides.

Run: ``python benchmarks/bench_validate.py [--agents 100,300,1000] [--plan-time 20] [--runs 3] [--json]``;
with ``--json`` the last line is a JSON object. Timings on a shared machine are noisy.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from _timing import median_time

from planner import (
    PlanViolation,
    SolveContext,
    Trajectory,
    default_registry,
    find_violations,
    load_movingai_scenario,
    load_scenario,
)
from planner.geometry import closest_approach
from planner.validate import DIST_TOL, _check_pairs, _check_static, _first_contact

ROOT = Path(__file__).resolve().parents[1]

MOVINGAI = ROOT / "static_maps" / "movingai"
PAIR_CHUNK = 2_000_000


def brute_pairs(scenario, trajs, mask=None) -> list[PlanViolation]:
    """The validator's pairwise check before the broad phase: all N(N-1)/2 pairs over all K-1 intervals."""
    n = len(trajs)
    if n < 2:
        return []
    times = np.unique(np.concatenate([t.times for t in trajs] + [np.zeros(1)]))
    pos = np.stack([t.position_at(times) for t in trajs])
    radii = np.array([r.radius for r in scenario.robots])
    ii, jj = np.triu_indices(n, k=1)
    if mask is not None:
        keep = mask[ii] | mask[jj]
        ii, jj = ii[keep], jj[keep]
    k = len(times)
    per_chunk = max(1, PAIR_CHUNK // max(k, 1))
    worst = {}
    for a in range(0, len(ii), per_chunk):
        i, j = ii[a : a + per_chunk], jj[a : a + per_chunk]
        d = pos[i] - pos[j]
        need = (radii[i] + radii[j])[:, None] - DIST_TOL
        dist, _ = closest_approach(d[:, :-1].reshape(-1, 2), d[:, 1:].reshape(-1, 2))
        dist = dist.reshape(len(i), k - 1)
        bad_p, bad_k = np.nonzero(dist < need)
        for p, kk in zip(bad_p.tolist(), bad_k.tolist(), strict=True):
            key = (int(i[p]), int(j[p]))
            if key in worst:
                continue
            r_sum = float(need[p, 0] + DIST_TOL)
            t_first = times[kk] + _first_contact(d[p, kk], d[p, kk + 1], r_sum) * (times[kk + 1] - times[kk])
            worst[key] = (float(t_first), float(dist[p, kk]), r_sum)
    return [
        PlanViolation(
            f"discs overlap: closest centre distance {dd:.4g} m < {nd:g} m (sum of radii)",
            robots=(scenario.robots[a].id, scenario.robots[b].id),
            time=t,
        )
        for (a, b), (t, dd, nd) in worst.items()
    ]


def plan(scenario, limit: float) -> list[Trajectory]:
    lacam = default_registry().get("lacam")
    r = lacam.planner(scenario, time_limit_s=limit, seed=0, context=SolveContext().start(limit))
    if not r.solved:
        raise SystemExit(f"lacam did not solve {scenario.name}: {r.status.value} {r.reason}")
    by_id = {t.robot_id: t for t in r.trajectories}
    return [by_id[rb.id] for rb in scenario.robots]


def delayed(trajs: list[Trajectory]) -> list[Trajectory]:
    """Every other robot starts 1 s late: an unsafe plan with many colliding pairs."""
    out = []
    for k, t in enumerate(trajs):
        s = t.samples.copy()
        if k % 2 and len(s) > 1:
            s = np.vstack([s[:1], s + np.array([1.0, 0.0, 0.0])])
        out.append(Trajectory(t.robot_id, t.radius, t.speed, s))
    return out


def key(vs: list[PlanViolation]) -> list[tuple]:
    return sorted((v.robots, v.time, str(v)) for v in vs)


def measure(name: str, scenario, trajs, runs: int) -> dict:
    new = median_time(lambda: _check_pairs(scenario, trajs, None), runs)
    t0 = time.perf_counter()
    old_found = brute_pairs(scenario, trajs)
    old = time.perf_counter() - t0
    agree = key(_check_pairs(scenario, trajs, None)) == key(old_found)
    bad = delayed(trajs)
    bad_new, bad_old = _check_pairs(scenario, bad, None), brute_pairs(scenario, bad)
    agree = agree and key(bad_new) == key(bad_old)
    static = median_time(lambda: _check_static(scenario, trajs, None), runs)
    full = median_time(lambda: find_violations(scenario, trajs), runs)
    k = len(np.unique(np.concatenate([t.times for t in trajs])))
    return {
        "plan": name,
        "robots": len(trajs),
        "samples": k,
        "pairs_new_s": new,
        "pairs_old_s": old,
        "ratio": old / new,
        "static_s": static,
        "find_violations_s": full,
        "agree": agree,
        "violations_on_delayed": len(bad_new),
        "valid": not old_found,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", default="100,300,1000")
    ap.add_argument("--plan-time", type=float, default=20.0, help="lacam's time limit per plan (s)")
    ap.add_argument("--runs", type=int, default=3, help="median of this many runs of the new check")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cases = []
    for k in (int(a) for a in args.agents.split(",") if a):
        s = load_movingai_scenario(
            str(MOVINGAI / "random-64-64-10.map"), str(MOVINGAI / "random-64-64-10-gen-1.scen"), k
        )
        cases.append((f"random-64-64-10 K={k} (MAPF)", s))
    cases.append(("warehouse-fleet (disc)", load_scenario(ROOT / "static_maps" / "warehouse-fleet.json")))
    _check_pairs(cases[0][1], plan(cases[0][1], 2.0), None)  # compile / load the broad phase
    rows = []
    print(f"{'plan':<32}{'N':>6}{'K':>7}{'new s':>9}{'old s':>9}{'ratio':>8}{'static s':>10}{'all s':>8} agree")
    for name, s in cases:
        row = measure(name, s, plan(s, args.plan_time), args.runs)
        rows.append(row)
        print(
            f"{name:<32}{row['robots']:>6}{row['samples']:>7}{row['pairs_new_s']:>9.3f}{row['pairs_old_s']:>9.2f}"
            f"{row['ratio']:>8.1f}{row['static_s']:>10.3f}{row['find_violations_s']:>8.3f} {row['agree']}",
            flush=True,
        )
    summary = {
        "all_agree": all(r["agree"] for r in rows),
        "ratio_at_max_robots": max(rows, key=lambda r: r["robots"])["ratio"],
        "max_find_violations_s": max(r["find_violations_s"] for r in rows),
    }
    print(
        f"new and old checks agree: {summary['all_agree']}; ratio at the largest fleet "
        f"{summary['ratio_at_max_robots']:.1f}x; slowest whole validation {summary['max_find_violations_s']:.2f} s"
    )
    if args.json:
        print(json.dumps({"rows": rows, "summary": summary}))


if __name__ == "__main__":
    main()
