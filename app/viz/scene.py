"""The viser scene: the layers and panels driven by one animation thread, and :func:`start_scene`.

The animation thread is the only writer of scene nodes: each frame it ticks the session's clock, redraws
what changed (the map and markers when the session's version moves, the paths and the diagram when another
plan comes into force, the edited cells when a discovery becomes visible), then moves the robots with one
batched update inside ``server.atomic()``. GUI callbacks only post to the session or set view options.
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import viser

from app.catalog import MapCatalog, catalog_dirs
from app.service import PlanningService
from app.settings import Settings
from app.store import ScenarioStore
from planner import GridMap, Scenario

from . import geometry as geo
from .diagram import Diagram, DiagramFormatError, PairImage, pair_image
from .guard import SceneGuard, guarded_viser_server
from .layers import DiagramLayer, MapLayer, MarkerLayer, PathLayer, RobotLayer, scene_scale
from .library import ScenarioLibrary
from .panels import Panels
from .session import Frame, SceneState, Session

__all__ = ["SceneHandle", "SceneView", "start_scene"]

log = logging.getLogger(__name__)

PANEL_EVERY_S = 0.2  # clock, robot table, progress and diagram marker: 5 Hz is plenty for text


@dataclass
class _Pick:
    grid: GridMap
    occupied: npt.NDArray[np.bool_]
    height: float
    corners: npt.NDArray[np.float64]


class SceneView:
    """Everything the browser shows, for one :class:`Session`; ``fps=0`` draws only on :meth:`step` (tests)."""

    def __init__(
        self, server: viser.ViserServer, session: Session, library: ScenarioLibrary, *, fps: float = 30.0
    ) -> None:
        self.server = server
        self.session = session
        self.fps = fps
        server.scene.set_up_direction("+z")
        # the default environment map washes colours out; keep it for soft fill light only
        server.scene.configure_environment_map("warehouse", environment_intensity=0.35)
        scene = server.scene
        self.map = MapLayer(scene)
        self.paths = PathLayer(scene)
        self.markers = MarkerLayer(scene)
        self.robots = RobotLayer(scene)
        self.diagram3d = DiagramLayer(scene)
        self._lock = threading.Lock()
        self._opts: dict[str, Any] = {"handles": True, "hidden": True, "colour_by": "height", "pair": None}
        self._opts["diagram_3d"] = True
        self._opts_version = 0
        self._drag: dict[int, npt.NDArray[np.float64]] = {}
        self.panels = Panels(server, session, library, self)
        self._opts["handles"] = bool(self.panels.handles.value)
        self._scenario: Scenario | None = None
        self._drawn = (-1, -1)
        self._segment: Any = None
        self._discovered: frozenset | None = None
        self._colors = np.zeros((0, 3), np.uint8)
        self._corners = np.zeros((1, 1))
        self._pick: _Pick | None = None
        self._diagram: Diagram | None = None
        self._pair: PairImage | None = None
        self._panel_at = 0.0
        self._marked_t: float | None = None
        self._colour_by: str | None = None
        self.frames = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ life
    def start(self) -> SceneView:
        self.step()
        if self.fps > 0 and self._thread is None:
            self._thread = threading.Thread(target=self._run, name="fleetplan-scene-animation", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def _run(self) -> None:
        period = 1.0 / self.fps
        due = time.monotonic()
        while not self._stop.is_set():
            try:
                self.step()
            except Exception:  # one bad frame must not end the animation
                log.exception("scene frame failed")
            due += period
            delay = due - time.monotonic()
            if delay < 0:
                due = time.monotonic()
            else:
                self._stop.wait(delay)

    # ------------------------------------------------------------------ options (GUI callbacks)
    def set_option(self, key: str, value: Any) -> None:
        with self._lock:
            self._opts[key] = value
            self._opts_version += 1

    def set_obstacle_mode(self, on: bool) -> None:
        scene = self.server.scene
        scene.remove_click_callback(self._on_click)
        if on:
            scene.on_click()(self._on_click)

    def _on_click(self, event: viser.SceneClickEvent) -> None:
        with self._lock:
            pick = self._pick
        if pick is None:
            return
        hit = geo.pick_cell(pick.grid, event.ray_origin, event.ray_direction, pick.occupied, pick.height, pick.corners)
        if hit is not None:
            self.session.toggle_obstacle(hit.cell)

    def _on_goal(self, k: int, phase: str, xy: npt.NDArray[np.float64]) -> None:
        if phase == "update":
            with self._lock:
                self._drag[k] = xy
            return
        with self._lock:
            self._drag.pop(k, None)
            scenario = self._scenario
        if scenario is not None and k < scenario.n_robots:
            self.session.move_goal(scenario.robots[k].id, (float(xy[0]), float(xy[1])))

    # ------------------------------------------------------------------ frames
    def step(self) -> Frame:
        """Draw one frame (what the animation thread does 30 times a second)."""
        frame = self.session.tick()
        with self._lock:
            opts_version = self._opts_version
            drags = dict(self._drag)
            self._drag.clear()
        state: SceneState | None = None
        if (frame.version, opts_version) != self._drawn:
            state = self.session.state()
            self._redraw(state, frame, opts_version)
        elif frame.segment is not self._segment:
            state = self.session.state()
            self._draw_segment(state, frame)
        if frame.discovered != self._discovered:
            state = state or self.session.state()
            self._draw_changes(state, frame)
        for k, xy in drags.items():
            self.markers.move_goal_marker(k, xy)
        grid = self._scenario.grid if self._scenario is not None else None
        z = geo.ground_height(grid, frame.positions, self._corners) if grid is not None else 0.0
        xyz = np.column_stack([frame.positions, np.broadcast_to(z, (len(frame.positions),))])
        with self.server.atomic():
            self.robots.update(xyz, frame.states)
            self.diagram3d.mark(frame.t - frame.segment.t0)
        now = time.monotonic()
        if now - self._panel_at >= PANEL_EVERY_S:
            self._panel_at = now
            self._show_panels(frame)
        for n in self.session.notices():
            color = {"error": "red", "warning": "yellow"}.get(n.level, "blue")
            self.panels.tell(None, n.title, n.body, color)
        self.frames += 1
        return frame

    def _show_panels(self, frame: Frame) -> None:
        state = self.session.state()
        ids = [r.id for r in state.scenario.robots]
        self.panels.run(lambda: self.panels.show_clock(frame, ids))
        self.panels.run(lambda: self.panels.show_progress(state))
        if self._pair is not None and self._diagram is not None and frame.t != self._marked_t:
            self._marked_t = frame.t
            p = self._diagram.point_at(frame.t - frame.segment.t0)
            img = self._pair.with_marker((p[self._pair.i], p[self._pair.j]))
            self.panels.run(lambda: setattr(self.panels.diagram_image, "image", img))

    def _redraw(self, state: SceneState, frame: Frame, opts_version: int) -> None:
        with self._lock:
            opts = dict(self._opts)
        s = state.scenario
        if s is not self._scenario or opts["colour_by"] != self._colour_by:
            self._colour_by = opts["colour_by"]
            self._draw_scenario(s, state, frame, new=s is not self._scenario)
        self.markers.draw(
            s,
            state.goals,
            self._colors,
            self._corners,
            labels=s.n_robots <= 24,
            on_goal=self._on_goal if opts["handles"] else None,
        )
        self._draw_changes(state, frame)
        self._draw_segment(state, frame)
        self._drawn = (frame.version, opts_version)

    def _draw_scenario(self, s: Scenario, state: SceneState, frame: Frame, *, new: bool) -> None:
        self.map.draw_map(s.grid, self._colour_by)
        self._corners = self.map.corners if self.map.corners is not None else np.zeros((1, 1))
        if not new:
            return
        self._scenario = s
        self._colors = geo.robot_colors(s.n_robots)
        radii = np.array([r.radius for r in s.robots])
        xy = frame.positions
        xyz = np.column_stack([xy, geo.ground_height(s.grid, xy, self._corners)])
        self.robots.draw(radii, self._colors, xyz)
        if s.hidden_obstacles:
            self.robots.draw_sensors(s.sensor_range, xyz)
        self._set_camera(s.grid, s.n_robots)
        self.panels.run(lambda: self.panels.show_scenario(s, state))
        self._segment = None

    def _set_camera(self, grid: GridMap, n_robots: int) -> None:
        (x0, y0), (x1, y1) = grid.extent
        span = max(x1 - x0, y1 - y0)
        if n_robots == 3:  # frame the 3D coordination diagram behind the map too
            y1 += 0.8 * span
            span = max(x1 - x0, y1 - y0)
        # look a little right of the map's centre: the panel covers the right of the window
        centre = np.array([(x0 + x1) / 2 + 0.12 * span, (y0 + y1) / 2, 0.0])
        position = centre + np.array([0.0, -0.62 * span, 0.72 * span])
        cam = self.server.initial_camera
        cam.position = tuple(position)
        cam.look_at = tuple(centre)
        for client in self.server.get_clients().values():
            client.camera.position = position
            client.camera.look_at = centre

    def _draw_changes(self, state: SceneState, frame: Frame) -> None:
        with self._lock:
            show_hidden = bool(self._opts["hidden"])
        s = state.scenario
        known = sorted(frame.discovered)
        hidden = [c for c in s.hidden_obstacles if c not in frame.discovered and c not in state.added]
        self.map.draw_changes(sorted(state.added), known, hidden, show_hidden)
        occ = np.array(s.grid.occupancy, copy=True)
        for c in [*state.added, *known]:
            occ[c] = True
        with self._lock:
            self._pick = _Pick(s.grid, occ, scene_scale(s.grid)["obstacle_height"], self._corners)
        self._discovered = frame.discovered

    def _draw_segment(self, state: SceneState, frame: Frame) -> None:
        s = state.scenario
        seg = frame.segment
        ids = [r.id for r in s.robots]
        paths = [np.asarray(seg.paths.get(i, np.zeros((0, 2)))) for i in ids]
        diagram, note = _read_diagram(seg)
        conflicts = [diagram.conflict_intervals.get(i, ()) for i in ids] if diagram else None
        cpaths = [diagram.paths.get(i) for i in ids] if diagram else None
        faded = seg.result is None or not seg.result.solved
        trails = state.timeline.trails(seg)
        self.paths.draw(
            s.grid, self._corners, paths, self._colors, self.map.sizes, conflicts, cpaths, faded=faded, trails=trails
        )
        self._draw_diagram(diagram, note, s)
        self.panels.run(lambda: self.panels.show_plan(state, frame))
        self._segment = seg

    def _draw_diagram(self, diagram: Diagram | None, note: str, s: Scenario) -> None:
        self._diagram, self._pair, self._marked_t = diagram, None, None
        if diagram is None:
            self.diagram3d.clear()
            self.panels.run(lambda: self.panels.show_diagram_note(note, None, None))
            return
        pairs = diagram.pairs()
        labels = [f"{diagram.robot_ids[i]} × {diagram.robot_ids[j]}" for i, j in pairs]
        with self._lock:
            chosen = self._opts.get("pair")
            show_3d = bool(self._opts["diagram_3d"])
        i, j = pairs[labels.index(chosen)] if chosen in labels else pairs[0]
        self._pair = pair_image(diagram, i, j)
        index = {r.id: k for k, r in enumerate(s.robots)}
        cols = np.array([self._colors[index[rid]] if rid in index else (90, 90, 90) for rid in diagram.robot_ids])
        if diagram.n == 3:
            self.diagram3d.draw(diagram, s.grid, cols.astype(np.uint8), show_3d)
        else:
            self.diagram3d.clear()
        text = (
            f"{len(diagram.regions)} collision region(s) over {diagram.n} robots, Δt = {diagram.dt:g} s; "
            f"the blue curve is the chosen schedule"
            + (f" (candidate {diagram.selected})" if diagram.selected else "")
            + (" — and the 3D diagram stands beside the map." if diagram.n == 3 else ".")
        )
        image = self._pair.image

        def show() -> None:
            self.panels.show_diagram_note(text, labels, show_3d if diagram.n == 3 else None)
            self.panels.diagram_image.image = image

        self.panels.run(show)


def _read_diagram(seg: Any) -> tuple[Diagram | None, str]:
    """The segment's coordination diagram, or why there is none (for the diagram panel)."""
    r = seg.result
    if r is None:
        return None, "*waiting for a plan…*"
    if seg.diagnostics is None:
        return None, (
            f"No coordination diagram: method **{r.method}** ran. Only the coordination planner records one "
            "(its regions, schedule and conflict stretches)."
        )
    try:
        return Diagram.from_diagnostics(seg.diagnostics), ""
    except DiagramFormatError as exc:
        return None, f"The coordination diagnostics could not be read: {exc}"


@dataclass
class SceneHandle:
    """A running scene: ``url`` to open, :meth:`close` to stop it (the service is the caller's)."""

    url: str
    server: viser.ViserServer
    session: Session
    view: SceneView
    owned_store: ScenarioStore | None = None

    def close(self) -> None:
        self.view.close()
        self.session.close()
        self.server.stop()
        if self.owned_store is not None:
            self.owned_store.close()


def start_scene(
    service: PlanningService,
    settings: Settings,
    *,
    scenario: Scenario | None = None,
    store: ScenarioStore | None = None,
    fps: float = 30.0,
) -> SceneHandle:
    """Start the viser scene on ``settings.viz_port`` beside a started planning service.

    Loads ``scenario`` (default: ``settings.default_scenario``, a shipped name, a saved id or a JSON path),
    plans it through ``service`` and starts the animation thread. Saved scenarios go to ``store`` (default: the
    SQLite store at ``settings.db_path``, the one the REST API serves). Raises InputError for an unknown
    scenario.
    """
    own = ScenarioStore(settings.db_path) if store is None else None
    library = ScenarioLibrary(MapCatalog(catalog_dirs(settings.map_dirs)), store or own)
    try:
        scen = scenario if scenario is not None else library.resolve(settings.default_scenario)
        # viser 1.1.1 prints a banner on stdout whatever `verbose` says; keep `fleetplan serve`'s stdout clean
        with contextlib.redirect_stdout(io.StringIO()):
            server = guarded_viser_server(
                SceneGuard.from_settings(settings), host=settings.host, port=settings.viz_port, verbose=False
            )
    except BaseException:
        if own is not None:
            own.close()
        raise
    try:
        session = Session(service, scen).start()
        view = SceneView(server, session, library, fps=fps).start()
    except BaseException:
        server.stop()
        if own is not None:
            own.close()
        raise
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::", "") else settings.host
    url = f"http://{host}:{server.get_port()}"
    log.info("3D scene at %s", url)
    return SceneHandle(url, server, session, view, own)
