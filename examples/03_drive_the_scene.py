"""Drive the 3D scene headlessly: build a scenario in code, start the viser scene on a free port, step it.

The scene (``app.viz.start_scene``) plans through a planning service and draws the map, the paths, the
collision regions and the robots; with ``fps=0`` nothing animates by itself, so a script (or a test) moves
the clock and draws frame by frame. Open the printed URL in a browser to watch while it runs.

Run: ``python examples/03_drive_the_scene.py``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from app.service import PlanningService
from app.settings import Settings
from app.viz import start_scene
from planner import Robot, Scenario, grid_from_rows


def crossing() -> Scenario:
    """Two robots whose paths cross in the middle of an open 10 x 10 map."""
    grid = grid_from_rows(["." * 10] * 10)
    robots = (Robot("a", (0.5, 2.5), (8.5, 2.5), 0.35), Robot("b", (4.5, 9.5), (4.5, 0.5), 0.35))
    return Scenario("crossing-in-code", grid, robots, method="coordination")


def _settings(folder: Path) -> Settings:
    """One planning worker; the scene on a free port of the loopback; saved scenarios in ``folder``."""
    return Settings(workers=1, queue_size=2, viz_port=0, host="127.0.0.1", db_path=folder / "scenarios.sqlite3")


def main() -> list[tuple[float, dict[str, tuple[float, float]]]]:
    samples = []
    with tempfile.TemporaryDirectory() as tmp, PlanningService(_settings(Path(tmp))) as service:
        scene = start_scene(service, service.settings, scenario=crossing(), fps=0)
        try:
            print("3D scene on", scene.url)
            scene.session.play(False)  # this script moves the clock
            if not scene.session.wait_idle(60):
                raise RuntimeError("the first plan did not arrive")
            result = scene.session.state().timeline.current.result
            if result is None or result.metrics is None:
                raise RuntimeError(f"no plan to show: {result.reason if result else 'none arrived'}")
            makespan = result.metrics.makespan
            print(f"plan: {result.status.value} by {result.method}, makespan {makespan:.2f} s")
            for t in (0.0, 2.0, 4.0, makespan):
                scene.session.seek(t)
                frame = scene.view.step()
                ids = [r.id for r in scene.session.state().scenario.robots]
                xy = frame.positions.round(2).tolist()
                where = {rid: (x, y) for rid, (x, y) in zip(ids, xy, strict=True)}
                print(f"  t = {t:5.2f} s: {where}")
                samples.append((t, where))
        finally:
            scene.close()
    return samples


if __name__ == "__main__":
    main()
