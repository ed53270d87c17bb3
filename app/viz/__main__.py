"""Run the 3D scene stand-alone: ``python -m app.viz [--scenario crossing] [--port 8080] [--workers 2]``.

Starts a :class:`~app.service.PlanningService` and the scene, prints the URL, and runs until Ctrl-C.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Sequence

from app.service import PlanningService
from app.settings import Settings
from planner import FleetplanError

from .scene import start_scene


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.viz", description="fleetplan's viser 3D scene, stand-alone")
    ap.add_argument("--scenario", help="shipped scenario name, saved scenario id, or a scenario JSON file")
    ap.add_argument("--host", help="interface to bind (default: the settings' host)")
    ap.add_argument("--port", type=int, help="viser port (default 8080; 0 picks a free one)")
    ap.add_argument("--workers", type=int, help="planning worker processes")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    overrides = {
        k: v
        for k, v in {
            "default_scenario": args.scenario,
            "host": args.host,
            "viz_port": args.port,
            "workers": args.workers,
        }.items()
        if v is not None
    }
    settings = Settings(**overrides)
    with PlanningService(settings) as service:
        try:
            handle = start_scene(service, settings)
        except FleetplanError as exc:
            print(f"fleetplan: error: {exc}", file=sys.stderr)
            return 1
        print(f"3D scene: {handle.url}", flush=True)
        try:
            threading.Event().wait()
        except KeyboardInterrupt:
            pass
        finally:
            handle.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
