"""32 simultaneous synchronous plan requests against a small pool (2 workers, a queue of 2) on a live server:
each gets a plan (200) or "busy" (429/503), never a crash or a 500, and the server still answers afterwards."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import httpx

from app.api import create_app

from .conftest import idle, live_server, tiny

REQUESTS = 32


def test_simultaneous_plan_requests_get_a_plan_or_busy(settings, service):
    with live_server(create_app(settings, service=service)) as url:
        # Every accepted job holds its worker for 1 s (patient), far longer than 32 requests take to arrive.
        bodies = [tiny("patient", time_limit_s=1.0) if i % 2 else tiny() for i in range(REQUESTS)]

        def post(body):
            r = httpx.post(f"{url}/api/plan", json=body, timeout=60)
            return r.status_code, r.headers.get("Retry-After"), r.json()

        with ThreadPoolExecutor(REQUESTS) as pool:
            answers = list(pool.map(post, bodies))
        codes = [code for code, _, _ in answers]
        assert set(codes) <= {200, 429, 503}, codes
        assert codes.count(200) >= 1 and codes.count(429) + codes.count(503) >= 1, codes
        for code, retry, body in answers:
            if code == 200:
                assert body["status"] in ("solved", "timeout")
            else:
                assert int(retry) >= 1 and body["detail"]
        health = httpx.get(f"{url}/api/health", timeout=10)
        assert health.status_code == 200 and health.json()["status"] == "ok"
        assert httpx.post(f"{url}/api/plan", json=tiny(), timeout=30).json()["status"] == "solved"
    idle(service)
