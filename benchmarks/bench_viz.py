"""Visualiser benchmark: scene updates for 50 animated robots, batched vs one node per robot.

50 robots on their own lanes of a 64 × 100 open map (seeded random start and goal columns and speeds, so that
``independent`` solves it), driving their D* Lite paths. Each frame evaluates every robot's position and motion
state at the frame's time and sends the scene update inside ``server.atomic()``, with a websocket client
connected and draining the messages (so the server really serialises and sends them), for ``--frames`` frames:

1. ``batched``: the scene's way: :class:`~app.viz.timeline.TrajectoryBundle` (one vectorised evaluation) and
   :class:`~app.viz.layers.RobotLayer` (one batched cylinder mesh plus one batched status light; two
   ``batched_positions`` messages a frame, colours only when a state changes).
2. ``naive`` (the baseline): per robot ``Trajectory.position_at`` and a cylinder node and a light node each
   moved by its own ``position`` message (and recoloured on state changes).
3. ``scene``: the whole :meth:`SceneView.step` of the real scene (session clock, sensing check, the batched
   update, the 5 Hz panel text), the plan coming from a real :class:`~app.service.PlanningService`.

Reported per frame: the calling thread's Python time (mean and 95th percentile), the implied update rate, and
the process CPU time over all threads (the event loop's serialisation included). Target: ≥ 30 Hz with 50
robots; ``speedup`` = naive / batched frame time.

4. ``browser``: the frame rate a real browser draws the whole scene at: headless Debian chromium (SwiftShader
   WebGL, the browser tests' settings) counts ``requestAnimationFrame`` callbacks over ``--seconds`` s while the
   robots drive (looping), for the 3-robot ``crossing`` and the 100-robot ``warehouse-100``, in alternating
   rounds in this run (median of 3 each). Target: warehouse-100 ≥ 80 % of crossing (``fps_ratio``).

Run: ``python benchmarks/bench_viz.py [--robots 50] [--frames 300] [--no-browser] [--json]``; with ``--json`` the
last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import viser
import websockets.sync.client

from app.catalog import MapCatalog, catalog_dirs
from app.service import PlanningService
from app.settings import Settings
from app.store import ScenarioStore
from app.viz import ScenarioLibrary, SceneView, Session, start_scene
from app.viz import geometry as geo
from app.viz.layers import RobotLayer, StateColors
from app.viz.timeline import TrajectoryBundle
from planner import GridMap, Robot, Scenario
from planner.paths import constant_speed_trajectory, plan_paths


def make_scenario(n: int, width: int, seed: int) -> Scenario:
    """``n`` robots, one per lane (rows 2 m apart), random start and goal columns and speeds."""
    rng = np.random.default_rng(seed)
    grid = GridMap(np.zeros((2 * n, width), dtype=bool), 1.0)
    robots = []
    for i in range(n):
        a, b = rng.choice(width, size=2, replace=False)
        y = 2 * i + 0.5
        robots.append(Robot(f"r{i}", (a + 0.5, y), (b + 0.5, y), 0.35, float(rng.uniform(0.5, 1.5))))
    return Scenario("bench-viz", grid, tuple(robots), method="independent")


def trajectories(scen: Scenario):
    return [constant_speed_trajectory(p.robot, p.points) for p in plan_paths(scen)]


class Drain:
    """A websocket client (like a browser tab) that receives and discards everything the server sends."""

    def __init__(self, port: int) -> None:
        self.bytes = 0
        self._ws = websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None
        )
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            for msg in self._ws:
                self.bytes += len(msg)
        except websockets.exceptions.ConnectionClosed:
            pass

    def close(self) -> None:
        self._ws.close()


class NaiveRobots:
    """The baseline: one cylinder and one light node per robot, each moved by its own message."""

    def __init__(self, scene: viser.SceneApi, radii: np.ndarray, colors: np.ndarray) -> None:
        self.bodies = [
            scene.add_cylinder(f"/naive/body/{i}", radius=float(r), height=0.2, color=tuple(int(c) for c in colors[i]))
            for i, r in enumerate(radii)
        ]
        self.lights = [
            scene.add_icosphere(f"/naive/light/{i}", radius=0.3 * float(r), color=tuple(int(c) for c in StateColors[1]))
            for i, r in enumerate(radii)
        ]
        self.states: list[int] = [-1] * len(radii)

    def update(self, positions: list[np.ndarray], states: list[int]) -> None:
        for i, p in enumerate(positions):
            self.bodies[i].position = (float(p[0]), float(p[1]), 0.1)
            self.lights[i].position = (float(p[0]), float(p[1]), 0.3)
            if states[i] != self.states[i]:
                self.lights[i].color = tuple(int(c) for c in StateColors[states[i]])
                self.states[i] = states[i]


def naive_state(traj, t: float) -> int:
    """Motion state of one trajectory at t, one robot at a time (0 moving, 1 halted, 2 arrived)."""
    s = traj.samples
    k = int(np.searchsorted(s[:, 0], t, side="right")) - 1
    if k >= len(s) - 1:
        return 2
    moving = np.hypot(*(s[k + 1, 1:] - s[k, 1:])) > 1e-12
    return 0 if moving else (2 if t >= traj.arrival_time else 1)


def run(frame_fn, frames: int, fps: float, horizon: float) -> dict:
    """Call ``frame_fn(t)`` at ``fps`` for ``frames`` frames; per-frame thread time and all-thread CPU time."""
    times = []
    period = 1.0 / fps
    cpu0, due = time.process_time(), time.perf_counter()
    for k in range(frames):
        t = (k * period) % horizon
        t0 = time.perf_counter()
        frame_fn(t)
        times.append(time.perf_counter() - t0)
        due += period
        time.sleep(max(0.0, due - time.perf_counter()))
    time.sleep(0.2)  # let the event loop send the last windows
    cpu = (time.process_time() - cpu0) / frames
    mean = statistics.fmean(times)
    return {
        "frame_ms": mean * 1e3,
        "p95_ms": float(np.percentile(times, 95)) * 1e3,
        "hz": 1.0 / mean,
        "cpu_ms": cpu * 1e3,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--fps", type=float, default=60.0, help="offered frame rate (the scene runs at 30)")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="end with one line of JSON")
    ap.add_argument("--no-browser", action="store_true", help="skip the headless-chromium frame rate")
    ap.add_argument("--seconds", type=float, default=5.0, help="requestAnimationFrame counting window")
    ap.add_argument("--scenarios", default="crossing,warehouse-100", help="small,large shipped scenarios")
    args = ap.parse_args()

    scen = make_scenario(args.robots, args.width, args.seed)
    trajs = trajectories(scen)
    horizon = max(t.arrival_time for t in trajs)
    radii = np.array([t.radius for t in trajs])
    colors = geo.robot_colors(len(trajs))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    drain = Drain(server.get_port())
    try:
        bundle = TrajectoryBundle.from_trajectories(trajs)
        layer = RobotLayer(server.scene)
        layer.draw(radii, colors, np.column_stack([bundle.positions(0.0), np.zeros(len(trajs))]))
        z = np.zeros((len(trajs), 1))

        def batched(t: float) -> None:
            xyz = np.hstack([bundle.positions(t), z])
            with server.atomic():
                layer.update(xyz, bundle.states(t))

        naive_layer = NaiveRobots(server.scene, radii, colors)

        def naive(t: float) -> None:
            pos = [tr.position_at(t) for tr in trajs]
            st = [naive_state(tr, t) for tr in trajs]
            with server.atomic():
                naive_layer.update(pos, st)

        np.testing.assert_allclose(bundle.positions(1.7), [tr.position_at(1.7) for tr in trajs])
        assert [naive_state(tr, 1.7) for tr in trajs] == bundle.states(1.7).tolist()
        run(batched, 30, args.fps, horizon)  # warm-up
        run(naive, 30, args.fps, horizon)
        b = run(batched, args.frames, args.fps, horizon)
        n = run(naive, args.frames, args.fps, horizon)
        server.scene.reset()
        sc = run_scene(server, scen, args.frames)
    finally:
        drain.close()
        server.stop()

    speedup = n["frame_ms"] / b["frame_ms"]
    print(f"{args.robots} robots, {args.frames} frames offered at {args.fps:g} Hz (the scene: 30 Hz), client connected")
    for name, r in (("batched", b), ("naive", n), ("scene", sc)):
        print(
            f"{name:>8}: {r['frame_ms']:6.3f} ms/frame (p95 {r['p95_ms']:6.3f})  => {r['hz']:7.0f} Hz   "
            f"all-thread CPU {r['cpu_ms']:6.3f} ms/frame"
        )
    print(f"speed-up of the batched update over one node per robot: {speedup:.1f}x")
    result = {"robots": args.robots, "speedup": round(speedup, 2)}
    for name, r in (("batched", b), ("naive", n), ("scene", sc)):
        result.update({f"{name}_{k}": round(v, 4) for k, v in r.items()})
    if not args.no_browser:
        small, large = args.scenarios.split(",")
        fps = browser_fps([small, large], args.seconds)
        ratio = fps[large] / fps[small]
        print(
            f" browser: {small} {fps[small]:.2f} frames/s, {large} {fps[large]:.2f} frames/s "
            f"(headless chromium, SwiftShader): ratio {ratio:.2f} (target >= 0.80)"
        )
        result.update({f"fps_{k}": round(v, 3) for k, v in fps.items()})
        result["fps_ratio"] = round(ratio, 3)
    if args.json:
        print(json.dumps(result))


def run_scene(server: viser.ViserServer, scen: Scenario, frames: int) -> dict:
    """The real scene's frame (``SceneView.step``) on a plan from a real planning service."""
    with PlanningService(Settings(workers=1)) as service:
        session = Session(service, scen).start()
        try:
            if not session.wait_idle(60) or not session.state().timeline.current.result.solved:
                raise SystemExit("the benchmark scenario did not plan")
            library = ScenarioLibrary(MapCatalog(catalog_dirs()), ScenarioStore(":memory:"))
            view = SceneView(server, session, library, fps=0).start()
            end = session.state().timeline.end
            return run(lambda t: view.step(), frames, 30.0, end)
        finally:
            session.close()


RAF_JS = """(ms) => new Promise((done) => {
  let n = 0;
  const t0 = performance.now();
  const tick = () => {
    n += 1;
    const dt = performance.now() - t0;
    if (dt < ms) requestAnimationFrame(tick); else done(1000 * n / dt);
  };
  requestAnimationFrame(tick);
})"""


def browser_fps(names: list[str], seconds: float, rounds: int = 3, warm_s: float = 8.0) -> dict[str, float]:
    """requestAnimationFrame callbacks per second in headless chromium: one scene per scenario (planned, robots
    driving in a loop), measured in alternating rounds (a fresh page each time, one page open at a time) so that
    a change in the machine's load hits both alike; the median round per scenario."""
    from playwright.sync_api import sync_playwright

    from app.viz.headless import CHROMIUM, CHROMIUM_ARGS

    samples: dict[str, list[float]] = {name: [] for name in names}
    tmp = Path(tempfile.mkdtemp())
    settings = Settings(viz_port=0, workers=1, db_path=tmp / "s.sqlite3", recordings_dir=tmp / "rec")
    with PlanningService(settings) as service, sync_playwright() as p:
        service.wait_ready(300)
        handles = {name: start_scene(service, settings.model_copy(update={"default_scenario": name})) for name in names}
        try:
            for h in handles.values():
                h.session.wait_idle(120)
                h.session.set_loop(True)
                h.session.play(True)
            ctx = p.chromium.launch_persistent_context(
                str(tmp / "chromium"),
                executable_path=str(CHROMIUM),
                headless=True,
                args=CHROMIUM_ARGS,
                viewport={"width": 1280, "height": 800},
            )
            for _ in range(rounds):
                for name, h in handles.items():
                    page = ctx.new_page()
                    page.goto(h.url)
                    page.get_by_role("button", name="Replan", exact=True).wait_for(timeout=60_000)
                    time.sleep(warm_s)  # the scene arrives and the first frames compile their shaders
                    samples[name].append(float(page.evaluate(RAF_JS, 1000.0 * seconds)))
                    page.close()
            ctx.close()
        finally:
            for h in handles.values():
                h.close()
    return {name: statistics.median(v) for name, v in samples.items()}


if __name__ == "__main__":
    main()
