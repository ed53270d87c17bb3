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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import imageio.v3 as iio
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
from .layers import DiagramLayer, MapLayer, MarkerLayer, PathLayer, RobotLayer, diagram_box, scene_scale
from .library import ScenarioLibrary
from .options import LABELS_MAX_ROBOTS, ColourBy, RecordFormat, ViewAction, ViewOptions
from .panels import Panels, RecordRequest
from .session import Frame, SceneState, Session

__all__ = ["SceneHandle", "SceneView", "camera_pose", "render_frame", "start_scene"]

log = logging.getLogger(__name__)

PANEL_SHARE = 0.26  # the GUI panel covers about this share of the window's width, on the right
PANEL_EVERY_S = 0.2  # clock, robot table, progress and diagram marker: 5 Hz is plenty for text


@dataclass
class _Pick:
    grid: GridMap
    occupied: npt.NDArray[np.bool_]
    height: float
    corners: npt.NDArray[np.float64]


class SceneView:
    """Everything the browser shows, for one :class:`Session`; ``fps=0`` draws only on :meth:`step` (tests).

    ``recordings`` is the folder *Record* and *PNG snapshot* write to (each file is also sent to the browser
    that asked, as a download).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        session: Session,
        library: ScenarioLibrary,
        *,
        fps: float = 30.0,
        recordings: Path | None = None,
    ) -> None:
        self.server = server
        self.session = session
        self.fps = fps
        self.recordings = Path(recordings) if recordings is not None else Path("var/recordings")
        server.scene.set_up_direction("+z")
        # the default environment map washes colours out; keep it for soft fill light only
        server.scene.configure_environment_map("warehouse", environment_intensity=0.35)
        scene = server.scene
        self.map = MapLayer(scene)
        self.paths = PathLayer(scene)
        self.markers = MarkerLayer(scene)
        self.robots = RobotLayer(scene)
        self.robots.on_pick = self._on_pick
        self.diagram3d = DiagramLayer(scene)
        self._lock = threading.Lock()
        self._opts_version = 0
        self._drag: dict[int, npt.NDArray[np.float64]] = {}
        self.panels = Panels(
            server, session, library, on_options=self._on_options, on_action=self.act, on_record=self._on_record
        )
        self._opts = self.panels.options
        self._scenario: Scenario | None = None
        self._drawn = (-1, -1)
        self._segment: Any = None
        self._discovered: frozenset | None = None
        self._colors = np.zeros((0, 3), np.uint8)
        self._corners = np.zeros((1, 1))
        self._pick: _Pick | None = None
        self._diagram: Diagram | None = None
        self._fit_with_diagram = False
        self._pair: PairImage | None = None
        self._panel_at = 0.0
        self._marked_t: float | None = None
        self._colour_by: ColourBy | None = None
        self._obstacle_mode = False
        self._recording = threading.Lock()
        self.last_recording: Path | None = None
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

    # ------------------------------------------------------------------ options and actions (GUI callbacks)
    @property
    def options(self) -> ViewOptions:
        with self._lock:
            return self._opts

    def _on_options(self, options: ViewOptions) -> None:
        with self._lock:
            self._opts = options
            self._opts_version += 1
        self.set_obstacle_mode(options.obstacle_mode)

    def set_options(self, **changes: Any) -> None:
        """Change view options as the panel would (scripts and tests)."""
        self.panels.options = self.panels.options.replace(**changes)
        self._on_options(self.panels.options)

    def set_obstacle_mode(self, on: bool) -> None:
        if on == self._obstacle_mode:
            return
        self._obstacle_mode = on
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

    def _on_pick(self, index: int) -> None:
        """A robot was clicked: select it (its info in the panel, a ring around it)."""
        s = self._scenario
        if s is not None and index < s.n_robots:
            self.panels.run(lambda: self.panels.select(s.robots[index].id))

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

    def act(self, action: ViewAction, client: viser.ClientHandle | None) -> None:
        """A one-shot panel action for ``client`` (None: every client)."""
        clients = [client] if client is not None else list(self.server.get_clients().values())
        if action in (ViewAction.FIT, ViewAction.TOP_DOWN):
            diagram = self.diagram3d.diagram is not None and self.options.diagram_3d
            self._frame(clients, diagram=diagram, top_down=action is ViewAction.TOP_DOWN)
        elif action is ViewAction.SNAPSHOT:
            for c in clients:
                threading.Thread(target=self._snapshot, args=(c,), name="fleetplan-snapshot", daemon=True).start()

    def _frame(self, clients: list[viser.ClientHandle], *, diagram: bool, top_down: bool = False) -> None:
        """Point each client's camera at the map (and the 3D diagram), for its own window's aspect."""
        s = self._scenario
        if s is None:
            return
        for c in clients:
            cam = c.camera
            aspect = cam.image_width / cam.image_height if cam.image_height else 1.6
            position, look_at = camera_pose(s.grid, diagram=diagram, top_down=top_down, fov=cam.fov, aspect=aspect)
            cam.position, cam.look_at = position, look_at  # in this order (viser moves look_at with position)

    def _on_record(self, request: RecordRequest, client: viser.ClientHandle | None) -> None:
        if client is None:
            return
        threading.Thread(target=self.record, args=(client, request), name="fleetplan-record", daemon=True).start()

    def _snapshot(self, client: viser.ClientHandle) -> Path | None:
        try:
            img = render_frame(client)
        except (TimeoutError, RuntimeError) as exc:
            self.panels.tell(client, "No snapshot", f"the browser sent no image: {exc}", "red")
            return None
        out = _next_name(self.recordings, "snapshot", "png")
        part = out.with_name(out.name + ".part")
        iio.imwrite(part, img, extension=".png")
        part.replace(out)  # whole or not at all, for whoever watches the folder
        self._deliver(client, out)
        return out

    def record(self, client: viser.ClientHandle, request: RecordRequest) -> Path | None:
        """Render the animation frame by frame in ``client`` (its camera) and write an MP4 or GIF with imageio:
        ``request.seconds`` from the current time (from t = 0 when the run is over).

        The clock is paused and moved to each frame's time in turn; after the scene has drawn that instant the
        browser renders it (``client.get_render``). Returns the file, or None when a recording is running or
        the browser sends no image."""
        if not self._recording.acquire(blocking=False):
            self.panels.tell(client, "Recording", "a recording is already running", "yellow")
            return None
        try:
            return self._record(client, request)
        finally:
            self._recording.release()

    def _record(self, client: viser.ClientHandle, request: RecordRequest) -> Path | None:
        state = self.session.state()
        t0 = state.playback.t
        if state.timeline.end - t0 < 1.0 / request.fps:  # at the end of the run: record it from the start
            t0 = 0.0
        end = min(state.timeline.end, t0 + request.seconds)
        n = max(2, round((end - t0) * request.fps) + 1)
        was_playing = state.playback.playing
        self.session.play(False)
        frames = []
        note = self.panels.record_note
        try:
            for k in range(n):
                t = t0 + (end - t0) * k / (n - 1)
                self.session.seek(t)
                drawn = self.frames
                if self.fps > 0:
                    _wait_for(lambda drawn=drawn: self.frames >= drawn + 2, 2.0)
                else:
                    self.step()
                frames.append(render_frame(client))
                note.content = f"recording: frame {k + 1} of {n} (t = {t:.2f} s)"
        except (TimeoutError, RuntimeError) as exc:
            log.warning("recording stopped: %s", exc)
            note.content = ""
            self.panels.tell(client, "Recording stopped", f"the browser sent no image: {exc}", "red")
            return None
        finally:
            self.session.play(was_playing)
        out = _next_name(self.recordings, "recording", request.format.value)
        if request.format is RecordFormat.GIF:
            iio.imwrite(out, frames, duration=1000.0 / request.fps, loop=0)
        else:
            iio.imwrite(out, frames, fps=request.fps, codec="libx264", macro_block_size=8)
        note.content = f"{len(frames)} frames ({t0:.1f}–{end:.1f} s) → `{out}`"
        self.last_recording = out
        self._deliver(client, out)
        return out

    def _deliver(self, client: viser.ClientHandle, path: Path) -> None:
        try:
            # straight into the browser's downloads (without save_immediately viser only shows a link)
            client.send_file_download(path.name, path.read_bytes(), save_immediately=True)
        except Exception:  # a client that just left keeps the file on disk only
            log.debug("download to a departed client dropped", exc_info=True)
        self.panels.tell(client, "Saved", f"{path} (and in your browser's downloads)", "green")

    # ------------------------------------------------------------------ frames
    def step(self) -> Frame:
        """Draw one frame (what the animation thread does 30 times a second)."""
        frame = self.session.tick()
        with self._lock:
            opts_version = self._opts_version
            drags = dict(self._drag)
            self._drag.clear()
        state: SceneState | None = None
        stale = False
        if (frame.version, opts_version) != self._drawn:
            state = self.session.state()
            # the session worker may change the scene (a switch, a plan) between the two reads: then this frame
            # belongs to the old scene (its robots, its segment), so the redraw waits for the next frame
            stale = state.version != frame.version
            if not stale:
                self._redraw(state, frame, opts_version)
        elif frame.segment is not self._segment:
            state = self.session.state()
            stale = state.version != frame.version
            if not stale:
                self._draw_segment(state, frame)
        if frame.discovered != self._discovered and not stale:
            state = state or self.session.state()
            if state.version == frame.version:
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
            self._show_panels(frame, xyz)
        for n in self.session.notices():
            color = {"error": "red", "warning": "yellow"}.get(n.level, "blue")
            self.panels.tell(None, n.title, n.body, color)
        self.frames += 1
        return frame

    def _show_panels(self, frame: Frame, xyz: npt.NDArray[np.float64]) -> None:
        state = self.session.state()
        ids = [r.id for r in state.scenario.robots]
        if len(ids) != len(frame.positions):
            return  # a scenario was loaded after this frame was taken: the next frame shows it
        self.panels.run(lambda: self.panels.show_clock(frame, ids))
        self.panels.run(lambda: self.panels.show_progress(state))
        self.panels.run(lambda: self.panels.show_robot(state, frame))
        self.panels.run(self.panels.refresh_library)
        if frame.segment.result is None:
            self.panels.run(lambda: self.panels.show_plan(state, frame))  # the cold-start progress
        opts = self.options
        if opts.follow and opts.selected in ids:
            self._follow(xyz[ids.index(opts.selected)])
        if self._pair is not None and self._diagram is not None and frame.t != self._marked_t:
            self._marked_t = frame.t
            p = self._diagram.point_at(frame.t - frame.segment.t0)
            img = self._pair.with_marker((p[self._pair.i], p[self._pair.j]))
            self.panels.run(lambda: setattr(self.panels.diagram_image, "image", img))

    def _follow(self, at: npt.NDArray[np.float64]) -> None:
        """Keep every camera's view direction and distance, its target on the robot."""
        for client in self.server.get_clients().values():
            cam = client.camera
            offset = np.asarray(cam.position) - np.asarray(cam.look_at)
            # viser moves look_at along with a new position (the view direction is kept), so the position goes
            # first; setting look_at first made the camera drift off the robot and turn a little every update
            cam.position = at + offset
            cam.look_at = at

    def _redraw(self, state: SceneState, frame: Frame, opts_version: int) -> None:
        s = state.scenario
        if s is not self._scenario:
            opts = self.panels.show_scenario(s, state)  # the new fleet's view defaults
            with self._lock:
                self._opts = opts
        opts = self.options
        if s is not self._scenario or opts.colour_by != self._colour_by:
            self._colour_by = opts.colour_by
            self._draw_scenario(s, state, frame, new=s is not self._scenario)
        ids = [r.id for r in s.robots]
        shown = opts.shown(ids)
        self.markers.draw(
            s,
            state.goals,
            self._colors,
            self._corners,
            labels=opts.robot_labels,
            on_goal=self._on_goal if opts.handles else None,
            shown=shown,
        )
        index = ids.index(opts.selected) if opts.selected in ids else None
        labelled = [i for i in range(len(ids)) if shown[i]][:LABELS_MAX_ROBOTS] if opts.robot_labels else []
        if index is not None and index not in labelled:
            labelled.append(index)
        self.robots.set_labels(ids, labelled)
        if index != self.robots.selected:
            self.robots.select(index)
        self._draw_changes(state, frame)
        self._draw_segment(state, frame)
        self._drawn = (frame.version, opts_version)

    def _draw_scenario(self, s: Scenario, state: SceneState, frame: Frame, *, new: bool) -> None:
        self.map.draw_map(s.grid, self._colour_by or ColourBy.HEIGHT)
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
        self._set_camera(s.grid)
        self._fit_with_diagram = True  # the first plan may bring a 3D diagram: the camera is framed again for it
        self._segment = None

    def _set_camera(self, grid: GridMap, *, diagram: bool = False) -> None:
        position, look_at = camera_pose(grid, diagram=diagram)
        cam = self.server.initial_camera
        cam.position = tuple(position)
        cam.look_at = tuple(look_at)
        self._frame(list(self.server.get_clients().values()), diagram=diagram)  # each for its own window size

    def _draw_changes(self, state: SceneState, frame: Frame) -> None:
        show_hidden = self.options.hidden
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
        opts = self.options
        paths = [np.asarray(seg.paths.get(i, np.zeros((0, 2)))) for i in ids]
        diagram, note = _read_diagram(seg)
        conflicts = [diagram.conflict_intervals.get(i, ()) for i in ids] if diagram else None
        cpaths = [diagram.paths.get(i) for i in ids] if diagram else None
        faded = seg.result is None or not seg.result.solved
        trails = state.timeline.trails(seg)
        self.paths.draw(
            s.grid,
            self._corners,
            paths,
            self._colors,
            self.map.sizes,
            conflicts,
            cpaths,
            faded=faded,
            trails=trails,
            shown=opts.shown(ids),
            style=opts.path_style,
            selected=ids.index(opts.selected) if opts.selected in ids else None,
        )
        self._draw_diagram(diagram, note, s)
        if seg.result is not None:
            self._fit_with_diagram = False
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
        opts = self.options
        chosen, show_3d = opts.pair, opts.diagram_3d
        i, j = pairs[labels.index(chosen)] if chosen in labels else pairs[0]
        self._pair = pair_image(diagram, i, j)
        index = {r.id: k for k, r in enumerate(s.robots)}
        cols = np.array([self._colors[index[rid]] if rid in index else (90, 90, 90) for rid in diagram.robot_ids])
        if diagram.n == 3:
            self.diagram3d.draw(diagram, s.grid, cols.astype(np.uint8), show_3d)
            if self._fit_with_diagram and show_3d:  # the scenario's first plan: frame the map and the diagram
                self._set_camera(s.grid, diagram=True)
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


def camera_pose(
    grid: GridMap,
    *,
    diagram: bool = False,
    top_down: bool = False,
    fov: float = np.deg2rad(75.0),
    aspect: float = 1.6,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """A camera ``(position, look_at)`` that frames the whole map (and, with ``diagram``, the 3D coordination
    diagram behind it) in the part of the window left of the panel, or looks straight down (``top_down``).

    ``fov`` is the vertical field of view (rad, viser's default) and ``aspect`` the window's width / height;
    the panel covers the right ~26 % of it. Grid maps are seen from 72° above the horizon, steep enough that
    1 m walls do not hide the 1 m lanes between them (corridor-bay); terrain from 50°, to show its relief."""
    (x0, y0), (x1, y1) = grid.extent
    diagram = diagram and not top_down
    tan_half = np.tan(0.5 * fov)
    el = 89.5 if top_down else 55.0 if diagram else 50.0 if grid.heightmap is not None else 72.0
    elevation = np.deg2rad(el)
    top = scene_scale(grid)["obstacle_height"] if grid.heightmap is None else float(np.max(grid.heightmap))
    box = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (0.0, top)])
    if diagram:  # frame the 3D coordination diagram behind the map too
        box = np.vstack([box, diagram_box(grid)])
    lo, hi = box.min(axis=0), box.max(axis=0)
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    back = np.array([0.0, -np.cos(elevation), np.sin(elevation)])  # from the target towards the camera
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(right, -back)
    dist = 0.5 * max(x1 - x0, y1 - y0) / tan_half
    for _ in range(200):  # back off until the map's box is inside the free part of the window, with a margin
        aim = centre + np.array([PANEL_SHARE * dist * tan_half * aspect, 0.0, 0.0])
        rel = box - (aim + dist * back)
        depth = -(rel @ back)
        u = (rel @ right) / depth / (tan_half * aspect)
        v = (rel @ up) / depth / tan_half
        if (
            np.all(depth > 0)
            and np.all(np.abs(v) <= 0.92)
            and np.all(u >= -0.95)
            and np.all(u <= 0.95 - 2 * PANEL_SHARE)
        ):
            break
        dist *= 1.04
    return aim + dist * back, aim


def render_frame(
    client: viser.ClientHandle, timeout: float = 120.0, *, crop_panel: bool = True
) -> npt.NDArray[np.uint8]:
    """The client's view as an ``(H, W, 3)`` uint8 image, rendered by its browser at its canvas size, without
    the right :data:`PANEL_SHARE` of it that the panel covers on screen (``crop_panel``: the camera presets
    frame the map left of the panel, so a recording would otherwise end in an empty strip). Sides are even, as
    video codecs want."""
    cam = client.camera
    h, w = int(cam.image_height), int(cam.image_width)
    h, w = max(2, h - h % 2), max(2, w - w % 2)
    img = client.get_render(h, w, transport_format="jpeg", timeout=timeout)
    keep = img.shape[1]
    if crop_panel:
        keep = max(2, round(keep * (1.0 - PANEL_SHARE)))
        keep -= keep % 2
    return np.ascontiguousarray(img[:, :keep, :3])


def _wait_for(cond: Callable[[], bool], timeout: float) -> None:
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)


def _next_name(folder: Path, stem: str, ext: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = folder / f"{stem}-{stamp}.{ext}"
    k = 1
    while out.exists():
        k += 1
        out = folder / f"{stem}-{stamp}-{k}.{ext}"
    return out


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
        view = SceneView(server, session, library, fps=fps, recordings=settings.recordings_dir).start()
    except BaseException:
        server.stop()
        if own is not None:
            own.close()
        raise
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::", "") else settings.host
    url = f"http://{host}:{server.get_port()}"
    log.info("3D scene at %s", url)
    return SceneHandle(url, server, session, view, own)
