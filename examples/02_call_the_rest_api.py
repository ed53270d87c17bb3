"""Call the REST API: start the service in-process on a free port, plan a scenario over HTTP, fetch a job.

The same app ``fleetplan serve`` runs (``app.api.create_app``), served by uvicorn in a background thread on
127.0.0.1 with a port the system picks, and one worker process. ``POST /api/plan`` plans and waits;
``POST /api/plans`` queues a job that ``GET /api/plans/{id}`` reports on.

Run: ``python examples/02_call_the_rest_api.py``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from app.api import create_app
from app.api.serving import serve_in_thread
from app.settings import Settings

SCENARIO: dict[str, Any] = {
    "name": "two-lanes",
    "map": {"rows": ["........", "........", "........"], "resolution": 1.0},
    "robots": [
        {"id": "a", "start": [0.5, 0.5], "goal": [7.5, 2.5]},
        {"id": "b", "start": [7.5, 0.5], "goal": [0.5, 2.5]},
    ],
    "method": "coordination",
    "time_limit_s": 10.0,
}


def main() -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(workers=1, queue_size=2, viz=False, db_path=Path(tmp) / "scenarios.sqlite3")
        with serve_in_thread(create_app(settings)) as url, httpx.Client(base_url=url, timeout=60.0) as http:
            print("methods:", http.get("/api/methods").json())
            plan = http.post("/api/plan", json=SCENARIO).raise_for_status().json()
            gamma = plan["metrics"]["performance_index"]
            print(f"POST /api/plan: {plan['status']} by {plan['method']}, Γ {gamma:.2f}")
            job = http.post("/api/plans", json=SCENARIO).raise_for_status().json()
            while job["status"] in ("queued", "running"):
                time.sleep(0.05)
                job = http.get(f"/api/plans/{job['id']}").json()
            print(f"GET /api/plans/{job['id']}: {job['status']}, plan {job['plan']['status']}")
            return plan


if __name__ == "__main__":
    main()
