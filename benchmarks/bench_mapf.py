"""MAPF at scale: MovingAI instances from 32 to 1000 agents, next to LaCAM3's reference figures.

MAPF mode (4-connected unit moves, unit time, vertex and swap conflicts), the first K agents of a scenario
file (``*-random-1.scen`` where the benchmark ships one, else ``*-gen-1.scen``), from
``static_maps/movingai/`` (copies of ../shared/movingai/). Each run is one subprocess (``--one``) so that its
peak resident memory (``ru_maxrss``, including Python, numpy and numba: about 150 MB) is its own; it plans
with :func:`planner.solve`, which validates every solved plan in continuous time (an unsafe plan is never
reported solved).

Per run: status, sum of costs and makespan at the time limit (anytime methods use all of it), the time to the
first solution (from the call, distance tables included) and its sum of costs, peak RSS, the planner's own
table bytes, iterations (lacam: high-level iterations; lns, objective ``soc``: LNS iterations). Ratios: SOC
and first-solution time over LaCAM3's (reference table of
../shared/movingai/README.md, measured there on a 2-core machine with a 30 s budget).

``--disc``: the same starts and goals as disc robots (the issue's disc-mode target): radii uniform in
0.2-0.45 m (numpy seed 0, in scenario order), safety margin 0.05 m, 8-connected; ``lacam`` plans them in its
disc mode (synchronous steps, exact disc geometry), and there is no LaCAM3 figure to compare with.

Run: ``python benchmarks/bench_mapf.py [--methods lacam] [--maps random-64-64-10,...] [--agents 100,1000]
[--time-limit 30] [--first-only] [--disc] [--json]``; with ``--json`` the last line is a JSON object.
Disc target: ``--disc --maps warehouse-20-40-10-2-1 --agents 500,600 --first-only``.
"""

from __future__ import annotations

import argparse
import functools
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MOVINGAI = ROOT / "static_maps" / "movingai"

# ../shared/movingai/README.md, "LaCAM3 with a 30 s budget": (map, K) -> (SOC at 30 s, makespan, first s)
REFERENCE = {
    ("random-32-32-10", 32): (770, 53, 0.07),
    ("random-32-32-10", 64): (1427, 53, 0.35),
    ("random-32-32-10", 128): (3034, 53, 0.11),
    ("random-32-32-10", 256): (6334, 57, 0.20),
    ("random-32-32-20", 32): (679, 48, 0.01),
    ("random-32-32-20", 64): (1574, 48, 0.16),
    ("random-32-32-20", 128): (3336, 50, 0.20),
    ("random-32-32-20", 256): (8373, 67, 0.28),
    ("room-32-32-4", 32): (865, 49, 0.11),
    ("room-32-32-4", 64): (1873, 52, 0.21),
    ("room-32-32-4", 128): (4280, 64, 0.30),
    ("room-32-32-4", 256): (15834, 89, 0.42),
    ("random-64-64-10", 100): (4241, 102, 0.10),
    ("random-64-64-10", 200): (8662, 102, 0.13),
    ("random-64-64-10", 400): (17589, 102, 0.21),
    ("random-64-64-10", 700): (33446, 102, 1.1),
    ("random-64-64-10", 1000): (54190, 120, 2.0),
    ("warehouse-20-40-10-2-1", 100): (16229, 390, 0.32),
    ("warehouse-20-40-10-2-1", 200): (31831, 390, 1.1),
    ("warehouse-20-40-10-2-1", 400): (67157, 390, 1.4),
    ("warehouse-20-40-10-2-1", 700): (122520, 391, 3.7),
    ("warehouse-20-40-10-2-1", 1000): (177705, 398, 6.1),
    ("den520d", 100): (17899, 362, 0.32),
    ("den520d", 200): (35151, 387, 0.67),
    ("den520d", 400): (70905, 389, 1.2),
    ("den520d", 700): (121738, 392, 2.8),
    ("den520d", 1000): (177317, 421, 3.8),
    ("maze-32-32-2", 16): (917, 107, 0.05),
    ("maze-32-32-2", 32): (1914, 118, 0.05),
    ("maze-32-32-2", 64): (3954, 137, 0.08),
    ("maze-32-32-2", 128): (10360, 143, 0.17),
    ("empty-48-48", 100): (3052, 73, 0.04),
    ("empty-48-48", 200): (6408, 73, 0.08),
    ("empty-48-48", 400): (12553, 75, 0.27),
    ("empty-48-48", 700): (24177, 82, 0.66),
    ("empty-48-48", 1000): (45170, 95, 1.7),
}
MAPS = list(dict.fromkeys(m for m, _ in REFERENCE))


def scen_file(name: str) -> Path:
    for kind in ("random-1", "gen-1"):
        p = MOVINGAI / f"{name}-{kind}.scen"
        if p.exists():
            return p
    raise SystemExit(f"no scenario file for map {name!r} in {MOVINGAI}")


def scen_agents(name: str) -> int:
    """How many agents the map's scenario file holds (the largest K)."""
    return sum(1 for line in scen_file(name).read_text().splitlines()[1:] if line.strip())


def disc_robots(s):
    """The scenario's robots as mixed-radius discs on the 8-connected grid (see the module docstring)."""
    import dataclasses

    import numpy as np

    radii = np.random.default_rng(0).uniform(0.2, 0.45, s.n_robots)
    robots = tuple(dataclasses.replace(r, radius=float(x)) for r, x in zip(s.robots, radii, strict=True))
    return dataclasses.replace(s, robots=robots, connectivity=8, safety_margin=0.05)


def run_one(
    name: str, k: int, method: str, time_limit: float, seed: int, first_only: bool = False, disc: bool = False
) -> dict:
    """Plan one instance in this process; returns the row (peak RSS of this process). ``first_only``: lacam
    stops at its first solution (``anytime=False``), for the first-solution times alone; ``disc``: as disc
    robots (:func:`disc_robots`)."""
    from planner import Registry, default_registry, load_movingai_scenario, solve
    from planner.registry import MethodInfo
    from planner.warmup import warm_up

    only = Registry()
    info = default_registry().get(method)
    if method == "lns":  # the MovingAI comparison is by sum of costs (lns minimises Γ by default)
        info = MethodInfo(info.name, functools.partial(info.planner, objective="soc"), info.description)
    if method == "lacam" and first_only:
        info = MethodInfo(info.name, functools.partial(info.planner, anytime=False), info.description)
    only.add(info)
    warm_up(only)  # numba's cache loaded before the clock starts, as in a long-running service
    s = load_movingai_scenario(str(MOVINGAI / f"{name}.map"), str(scen_file(name)), k)
    if disc:
        s = disc_robots(s)
    t0 = time.perf_counter()
    r = solve(s, method=method, time_limit_s=time_limit, seed=seed, registry=only)
    wall = time.perf_counter() - t0
    d = r.diagnostics
    row = {
        "map": name,
        "agents": k,
        "method": method,
        "status": r.status.value,
        "reason": r.reason,
        "soc": r.metrics.sum_of_costs if r.metrics else None,
        "makespan": r.metrics.makespan if r.metrics else None,
        "first_s": d.get("first_solution_s", wall if r.solved else None),
        "first_soc": d.get("first_sum_of_costs", r.metrics.sum_of_costs if r.metrics else None),
        "wall_s": wall,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "table_mb": (d.get("table_bytes", 0) + d.get("distance_table_bytes", 0)) / 1e6,
        "bytes_per_config": d.get("bytes_per_config"),
        "optimal": d.get("optimal"),
        "iterations": d.get("iterations"),
        "accepted_moves": d.get("accepted_moves"),
        "validated": r.solved,  # planner.solve validated it; an unsafe plan would not be "solved"
        "collision_model": d.get("collision_model"),
    }
    ref = None if disc else REFERENCE.get((name, k))
    if ref is not None:
        soc3, _, first3 = ref
        row["lacam3_soc"], row["lacam3_first_s"] = soc3, first3
        row["soc_ratio"] = row["soc"] / soc3 if row["soc"] else None
        row["first_ratio"] = row["first_s"] / first3 if row["first_s"] is not None else None
    return row


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="lacam", help="comma-separated method names (e.g. lacam,lns)")
    ap.add_argument("--maps", default=",".join(MAPS), help="comma-separated map names")
    ap.add_argument("--agents", default=None, help="comma-separated K (default: the reference table's)")
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--first-only", action="store_true", help="lacam: stop at the first solution (its time)")
    ap.add_argument("--disc", action="store_true", help="mixed-radius disc robots, 8-connected (disc mode)")
    ap.add_argument("--one", nargs=4, metavar=("MAP", "K", "METHOD", "LIMIT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        name, k, method, limit = args.one
        print(json.dumps(run_one(name, int(k), method, float(limit), args.seed, args.first_only, args.disc)))
        return
    maps = [m for m in args.maps.split(",") if m]
    ks = [int(k) for k in args.agents.split(",")] if args.agents else None
    rows = []
    head = (
        f"{'map':<24}{'K':>5} {'method':<8}{'status':<10}{'SOC':>8}{'mksp':>6}{'first s':>9}{'1st SOC':>9}"
        f"{'RSS MB':>8}{'L3 SOC':>8}{'SOC/L3':>7}{'L3 1st':>7}{'1st/L3':>7}{'iters':>8}"
    )
    print(head)
    for name in maps:
        agents = ks or sorted(k for m, k in REFERENCE if m == name)
        for k in agents:
            if k > scen_agents(name):
                print(f"{name:<24}{k:>5} (the scenario file has {scen_agents(name)} agents)")
                continue
            for method in args.methods.split(","):
                cmd = [sys.executable, __file__, "--one", name, str(k), method, str(args.time_limit)]
                cmd += ["--seed", str(args.seed)] + (["--first-only"] if args.first_only else [])
                cmd += ["--disc"] if args.disc else []
                try:  # the limit, start-up and warm-up, and validation (under a second at 1000 agents)
                    p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.time_limit * 2 + 60)
                except subprocess.TimeoutExpired:
                    p = subprocess.CompletedProcess(cmd, -1, "", "the run overran the harness's limit")
                if p.returncode != 0:
                    row = {"map": name, "agents": k, "method": method, "status": "crashed", "reason": p.stderr[-500:]}
                else:
                    row = json.loads(p.stdout.strip().splitlines()[-1])
                rows.append(row)
                g = row.get
                print(
                    f"{name:<24}{k:>5} {method:<8}{g('status'):<10}{_fmt(g('soc'), '.0f'):>8}"
                    f"{_fmt(g('makespan'), '.0f'):>6}{_fmt(g('first_s'), '.2f'):>9}{_fmt(g('first_soc'), '.0f'):>9}"
                    f"{_fmt(g('peak_rss_mb'), '.0f'):>8}{_fmt(g('lacam3_soc'), 'd'):>8}{_fmt(g('soc_ratio'), '.3f'):>7}"
                    f"{_fmt(g('lacam3_first_s'), '.2f'):>7}{_fmt(g('first_ratio'), '.2f'):>7}"
                    f"{_fmt(g('iterations'), 'd'):>8}",
                    flush=True,
                )
    solved = [r for r in rows if r.get("status") == "solved"]
    summary = {
        "runs": len(rows),
        "solved": len(solved),
        "all_validated": all(r.get("validated") for r in solved),
        "max_first_ratio": max((r["first_ratio"] for r in solved if r.get("first_ratio") is not None), default=None),
        "max_peak_rss_mb": max((r.get("peak_rss_mb", 0) for r in rows), default=None),
    }
    print(
        f"solved {summary['solved']}/{summary['runs']}, every plan validated: {summary['all_validated']}, "
        f"worst first-solution ratio to LaCAM3: {_fmt(summary['max_first_ratio'], '.2f')}, "
        f"peak RSS {_fmt(summary['max_peak_rss_mb'], '.0f')} MB"
    )
    if args.json:
        print(json.dumps({"rows": rows, "summary": summary}))


if __name__ == "__main__":
    main()
