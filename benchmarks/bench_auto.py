"""``auto`` (the portfolio) against the best single method at the same time limit.

Instances: every shipped scenario (``static_maps/*.json``, its own robots) and seeded random instances on shipped
maps and a MovingAI map (robots sized as in the map's scenario, starts and goals at least 3 radii apart, as
``fleetplan bench`` builds them). Each instance is planned by every single method ``auto`` draws on (those that
take its robot count) and by ``auto``, each with the same ``--time-limit`` (wall clock), in this process, one
after another. ``auto`` runs its members in threads (its default on 2+ cores) and, for comparison, serially
(``auto serial``: a one-worker executor, the members share the limit). Every plan goes through
:func:`planner.solve` and so through the validator. The ratio is auto's Γ over the best single method's Γ
(target: <= 1 on every instance; 1 + 1e-9 allows rounding).

``--parallel`` also runs ``auto`` through a warm 2-process executor on the shipped scenarios and reports its Γ
and wall time beside the threaded run's (do processes pay on this machine?).

Run: ``python benchmarks/bench_auto.py [--time-limit 5] [--parallel] [--json]``; with ``--json`` the last line
is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from app.bench import MapSource, RunSpec, build_scenario
from planner import ProcessExecutor, SerialExecutor, SolveContext, default_registry, load_scenario, solve
from planner.auto import PORTFOLIO
from planner.warmup import warm_executor, warm_up

ROOT = Path(__file__).resolve().parents[1]
STATIC = ROOT / "static_maps"
RANDOM = [("crossing", 4), ("crossing", 8), ("warehouse", 4), ("warehouse", 8), ("office", 4), ("office", 8)]
RANDOM += [("hills", 4), ("random-32-32-10", 8), ("random-32-32-10", 32)]
SEEDS = (0, 1)


def instances() -> list:
    out = [load_scenario(p) for p in sorted(STATIC.glob("*.json"))]
    for name, k in RANDOM:
        if (STATIC / f"{name}.json").is_file():
            src = MapSource(name, "static", str(STATIC / f"{name}.json"))
        else:
            mai = STATIC / "movingai"
            src = MapSource(name, "movingai", str(mai / f"{name}.map"), str(mai / f"{name}-random-1.scen"))
        for seed in SEEDS:
            out.append(build_scenario(RunSpec(src, k, "auto", seed, 5.0)).replace(name=f"{name}-{k}-s{seed}"))
    return out


def singles(scenario) -> list[str]:
    reg = default_registry()
    names = [m.name for m in PORTFOLIO if m.name in reg] + ["prioritized"]
    return [n for n in names if reg.get(n).too_many(scenario) is None]


def gamma(res) -> float:
    return res.metrics.performance_index if res.solved else math.inf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--parallel", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warm_up()
    rows = []
    print(f"{'instance':<24} {'N':>3} " + " ".join(f"{m:>14}" for m in ("coordination", "hill-climbing", "prioritized"))
          + f" {'auto':>8} {'ran':>14} {'ratio':>7} {'serial':>8} {'ratio':>7}")  # fmt: skip
    for s in instances():
        single = {m: solve(s, method=m, time_limit_s=args.time_limit, seed=0) for m in singles(s)}
        auto = solve(s, method="auto", time_limit_s=args.time_limit, seed=0)
        one = SolveContext(executor=SerialExecutor())
        serial = solve(s, method="auto", time_limit_s=args.time_limit, seed=0, context=one)
        best = min((gamma(r) for r in single.values()), default=math.inf)
        ratio = gamma(auto) / best if math.isfinite(best) else (1.0 if not auto.solved else 0.0)
        row = {
            "instance": s.name,
            "robots": s.n_robots,
            **{m: (gamma(r) if r.solved else r.status.value) for m, r in single.items()},
            "auto": gamma(auto) if auto.solved else auto.status.value,
            "auto_ran": auto.method,
            "auto_serial": gamma(serial) if serial.solved else serial.status.value,
            "auto_time_s": auto.metrics.planning_time_s if auto.metrics else None,
            "ratio": ratio,
        }
        rows.append(row)
        cells = []
        for m in ("coordination", "hill-climbing", "prioritized"):
            v = row.get(m, "–")
            cells.append(f"{v:>14.2f}" if isinstance(v, float) else f"{v:>14}")
        av, sv = row["auto"], row["auto_serial"]
        sratio = gamma(serial) / best if math.isfinite(best) else 1.0
        row["serial_ratio"] = sratio
        print(f"{s.name:<24} {s.n_robots:>3} " + " ".join(cells)
              + (f" {av:>8.2f}" if isinstance(av, float) else f" {av:>8}") + f" {auto.method:>14} {ratio:>7.3f}"
              + (f" {sv:>8.2f}" if isinstance(sv, float) else f" {sv:>8}") + f" {sratio:>7.3f}",
              flush=True)  # fmt: skip
    worst = max(r["ratio"] for r in rows)
    print(f"auto <= best single on {sum(r['ratio'] <= 1 + 1e-9 for r in rows)} of {len(rows)} instances; "
          f"worst ratio {worst:.4f} (target <= 1); serial auto: "
          f"{sum(r['serial_ratio'] <= 1 + 1e-9 for r in rows)} of {len(rows)}")  # fmt: skip
    out = {"time_limit_s": args.time_limit, "rows": rows, "worst_ratio": worst}
    if args.parallel:
        out["parallel"] = compare_parallel(args.time_limit)
    if args.json:
        print(json.dumps(out))


def compare_parallel(limit: float) -> list[dict]:
    """auto in threads (the default) vs auto with its members on a warm 2-process pool, on the shipped scenarios."""
    res = []
    with ProcessExecutor(2) as ex:
        warm_executor(ex)  # both workers started and their kernels loaded before any clock runs
        for p in sorted(STATIC.glob("*.json")):
            s = load_scenario(p)
            t0 = time.perf_counter()
            serial = solve(s, method="auto", time_limit_s=limit, seed=0)
            t1 = time.perf_counter()
            par = solve(s, method="auto", time_limit_s=limit, seed=0, context=SolveContext(executor=ex))
            t2 = time.perf_counter()
            mode = par.diagnostics["auto"].mode if "auto" in par.diagnostics else "?"
            row = {"instance": s.name, "threads": gamma(serial), "threads_s": t1 - t0}
            row.update({"parallel": gamma(par), "parallel_s": t2 - t1, "mode": mode})
            res.append(row)
            print(f"parallel check {s.name:<14} threads Γ {row['threads']:.2f} in {row['threads_s']:.2f} s, "
                  f"{mode} Γ {row['parallel']:.2f} in {row['parallel_s']:.2f} s", flush=True)  # fmt: skip
    return res


if __name__ == "__main__":
    main()
