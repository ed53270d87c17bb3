"""Planning-service benchmark: what the job machinery and HTTP cost on top of planning itself.

One shipped scenario (default ``arena``, method ``independent``), medians of ``--runs`` requests after warm-up:

1. ``direct``: :func:`planner.solve` in this process (the baseline: the planner and its validator).
2. ``job``: ``PlanningService.solve`` on local worker processes (queue, pickling, supervisor, result back).
3. ``http``: ``POST /api/plan`` to ``fleetplan serve``'s app under uvicorn on 127.0.0.1 (JSON both ways).
4. ``http_throughput``: ``--clients`` threads posting at once against ``--workers`` workers: plans per second,
   and its ratio to ``workers / direct`` (1.0 would be perfect scaling with no overhead).
5. ``dask`` (with ``--dask``): the job path on a 2-worker ``distributed.LocalCluster``.

Run: ``python benchmarks/bench_service.py [--json] [--dask]``; with ``--json`` the last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
from _timing import median_time

from app.api import create_app
from app.api.serving import serve_in_thread
from app.service import PlanningService
from app.settings import Settings
from planner import load_scenario, scenario_to_dict, solve

ROOT = Path(__file__).resolve().parents[1]


def _http(service, body, args, db: Path) -> tuple[float, float]:
    app = create_app(service.settings.model_copy(update={"db_path": db}), service=service)
    with serve_in_thread(app) as url, httpx.Client(base_url=url, timeout=60) as client:

        def one() -> None:
            r = client.post("/api/plan", json=body)
            r.raise_for_status()

        one()
        latency = median_time(one, args.runs)
        clients = [httpx.Client(base_url=url, timeout=60) for _ in range(args.clients)]

        def post_many(c: httpx.Client) -> list[int]:  # one keep-alive connection per client thread
            return [c.post("/api/plan", json=body).status_code for _ in range(args.runs)]

        t0 = time.perf_counter()
        with ThreadPoolExecutor(args.clients) as pool:
            codes = [code for batch in pool.map(post_many, clients) for code in batch]
        rate = codes.count(200) / (time.perf_counter() - t0)
        for c in clients:
            c.close()
    return latency, rate


def _dask(scenario, method: str, runs: int) -> float:
    from distributed import Client, LocalCluster

    from app.dask_backend import DaskPool

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None, silence_logs=40) as cluster,
        Client(cluster, set_as_default=False) as client,
        PlanningService(Settings(workers=2), pool=DaskPool(client, 2)) as svc,
    ):
        svc.solve(scenario, method)
        return median_time(lambda: svc.solve(scenario, method), runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="arena")
    ap.add_argument("--method", default="independent")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--dask", action="store_true", help="also time jobs on a distributed.LocalCluster")
    ap.add_argument("--json", action="store_true", help="end with one line of JSON")
    args = ap.parse_args()

    scenario = load_scenario(ROOT / "static_maps" / f"{args.scenario}.json")
    body = {**scenario_to_dict(scenario), "method": args.method}
    solve(scenario, method=args.method)  # warm-up: compiles
    t_direct = median_time(lambda: solve(scenario, method=args.method), args.runs)

    settings = Settings(workers=args.workers, queue_size=4 * args.clients)
    with PlanningService(settings) as service, tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.workers):
            service.solve(scenario, args.method)  # every worker has warmed up
        t_job = median_time(lambda: service.solve(scenario, args.method), args.runs)
        t_http, rate = _http(service, body, args, Path(tmp) / "bench.sqlite3")

    ideal = args.workers / t_direct
    result = {
        "scenario": args.scenario,
        "method": args.method,
        "direct_ms": round(t_direct * 1e3, 3),
        "job_ms": round(t_job * 1e3, 3),
        "http_ms": round(t_http * 1e3, 3),
        "job_over_direct": round(t_job / t_direct, 2),
        "http_over_direct": round(t_http / t_direct, 2),
        "http_plans_per_s": round(rate, 1),
        "http_throughput_vs_ideal": round(rate / ideal, 3),
    }
    print(f"scenario {args.scenario} ({scenario.n_robots} robots), method {args.method}, {args.runs} runs")
    print(f"direct solve       {t_direct * 1e3:8.2f} ms   (baseline)")
    print(f"job on processes   {t_job * 1e3:8.2f} ms   {t_job / t_direct:6.2f}x")
    print(f"POST /api/plan     {t_http * 1e3:8.2f} ms   {t_http / t_direct:6.2f}x")
    print(
        f"throughput         {rate:8.1f} plans/s with {args.clients} clients on {args.workers} workers "
        f"({rate / ideal:.2f} of {ideal:.0f}/s, the workers at the direct speed)"
    )
    if args.dask:
        t_dask = _dask(scenario, args.method, args.runs)
        result |= {"dask_job_ms": round(t_dask * 1e3, 3), "dask_over_direct": round(t_dask / t_direct, 2)}
        print(f"job on Dask        {t_dask * 1e3:8.2f} ms   {t_dask / t_direct:6.2f}x")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
