"""The scene's GUI panels (shared by every browser client): an always-visible hint line and legend, playback and
demo controls (reset, step, hotkeys), the scenario picker (shipped, saved, and plans opened from the API),
method and weights with Replan / Replan from t = 0, the robots (info, selection, filter), camera presets,
recording, edit modes, and the coordination-diagram view.

Callbacks only post to the :class:`~app.viz.session.Session` or hand the scene a new
:class:`~app.viz.options.ViewOptions` (or a one-shot :class:`~app.viz.options.ViewAction`) through the callbacks
it passed in; they never wait for planning.
Values the animation thread writes back (the time slider, the method after a scenario switch) arrive with
``event.client is None`` and are ignored, so the server never reacts to its own updates.
"""

from __future__ import annotations

import logging
import sqlite3
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from planner import FleetplanError, Scenario, ScenarioError, Weights
from planner.auto import AutoDiagnostics

from .layers import ADDED_RGB, CONFLICT_RGB, CURVE_RGB, DISCOVERED_RGB, HIDDEN_RGB, OBSTACLE_RGB, StateColors
from .library import Entry, ScenarioLibrary
from .options import ColourBy, PathStyle, RecordFormat, ViewAction, ViewOptions
from .session import Frame, SceneState, Session
from .timeline import MotionState

__all__ = ["HINT", "Panels", "RecordRequest", "legend_html"]

log = logging.getLogger(__name__)

HINT = (
    "**Space** play/pause · **←/→** step · **R** reset to t = 0 · click a robot for its info · tick *Add "
    "obstacle mode* and click the floor"
)
HELP = (
    "**Drag** a goal's arrows to move it (*Goal handles*); the robot replans when you let go.  \n"
    "**Add obstacle mode**: click the floor to drop an obstacle (each robot's D\\* Lite repairs its path, the "
    "fleet re-coordinates, the animation goes on from now); click an orange obstacle to remove it.  \n"
    "**Replan from t = 0** plans the whole run again with the chosen method and weights (compare methods); "
    "**Replan** plans from the current time.  \n"
    "**Open plan** shows a plan computed through the REST API (`POST /api/plans`): its job id, or the latest."
)
COLD_START = (
    "The first start compiles them (a few minutes on 2 cores, first start only); later starts load them from "
    "the cache in seconds. The plan follows at once."
)
STATE_NAMES = {MotionState.MOVING: "moving", MotionState.HALTED: "halted", MotionState.ARRIVED: "arrived"}
TABLE_ROWS = 12
STEP_S = 0.5  # one step forward/back
SEEK_QUIET_S = 0.6  # after a user moves the time slider, the server leaves it alone this long
SYNC_QUIET_S = 1.0  # likewise for the playback widgets the server keeps in step with the clock
LIBRARY_EVERY_S = 2.0  # how often the picker looks for scenarios saved through the API
NO_ROBOT = "—"


def _swatch(rgb: Any, shape: str = "square") -> str:
    r, g, b = (int(v) for v in rgb)
    radius = "50%" if shape == "dot" else "2px"
    height = "3px" if shape == "line" else "10px"
    return (
        f'<span style="display:inline-block;width:12px;height:{height};border-radius:{radius};'
        f'background:rgb({r},{g},{b});margin:0 3px 1px 8px;vertical-align:middle"></span>'
    )


def legend_html(hidden: bool, diagram: bool) -> str:
    """The legend under the hint line: what each colour in the scene means (ghosts and diagram when shown)."""
    items = [
        (_swatch(StateColors[0], "dot"), "moving"),
        (_swatch(StateColors[1], "dot"), "halted"),
        (_swatch(StateColors[2], "dot"), "arrived"),
        (_swatch(CONFLICT_RGB, "line"), "collision stretch"),
        (_swatch(OBSTACLE_RGB), "map"),
        (_swatch(ADDED_RGB), "yours"),
        (_swatch(DISCOVERED_RGB), "discovered"),
    ]
    if hidden:
        items.append((_swatch(HIDDEN_RGB), "hidden (ghost; the disc is a sensor)"))
    if diagram:
        items.append((_swatch(CURVE_RGB, "line"), "schedule in the diagram (regions: both robots' colours)"))
    body = "".join(f'<span style="white-space:nowrap">{sw}{text}</span> ' for sw, text in items)
    return (
        '<div style="font-size:0.8em;line-height:1.6">Robot bodies: one colour per robot, status light on top;'
        f"{body}</div>"
    )


def _blank(size: int = 300) -> np.ndarray:
    return np.full((size // 3, size, 3), 255, dtype=np.uint8)


@dataclass(frozen=True)
class RecordRequest:
    """A recording asked for in the panel: ``seconds`` of animation time from the current time (to the plan's
    end at most), ``fps`` frames per animation second, written as ``format``."""

    format: RecordFormat
    fps: float
    seconds: float


class Panels:
    """Builds the GUI and keeps it in step with the session.

    ``on_options(ViewOptions)`` is called with the new options whenever a view widget changes;
    ``on_action(ViewAction, client)`` for a one-shot button (camera presets, snapshot);
    ``on_record(RecordRequest, client)`` for *Record*.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        session: Session,
        library: ScenarioLibrary,
        *,
        on_options: Callable[[ViewOptions], None],
        on_action: Callable[[ViewAction, viser.ClientHandle | None], None],
        on_record: Callable[[RecordRequest, viser.ClientHandle | None], None],
    ):
        self.server = server
        self.session = session
        self.library = library
        self._on_options = on_options
        self._on_action = on_action
        self._on_record = on_record
        self._entries: list[Entry] = library.entries()
        self._library_at = time.monotonic()
        self._started = time.monotonic()  # for the cold start's "loading the planners … after 1 min 20 s"
        self._opened: tuple[Scenario, str] | None = None  # a plan opened from the API and its picker label
        self._last_seek = 0.0
        state = session.state()
        self.options = ViewOptions.for_fleet(state.scenario.n_robots)
        gui = server.gui
        gui.configure_theme(control_width="medium", show_share_button=False, show_logo=False)
        gui.set_panel_label("fleetplan")
        self.hint = gui.add_markdown(HINT)
        self.legend = gui.add_html(legend_html(bool(state.scenario.hidden_obstacles), False))
        self._build_playback(gui)
        self._build_scenario(gui, state)
        self._build_planning(gui, state)
        self._build_robots(gui, state)
        self._build_camera_and_record(gui)
        self._build_edit(gui, state)
        self._build_diagram(gui)
        self._build_hotkeys(gui)

    # ------------------------------------------------------------------ building
    def _build_scenario(self, gui: viser.GuiApi, state: SceneState) -> None:
        with gui.add_folder("Scenario"):
            labels = [e.label for e in self._entries]
            current = state.scenario.name if state.scenario.name in labels else None
            self.scenario = gui.add_dropdown(
                "Scenario", [*labels] if current else [state.scenario.name, *labels], initial_value=current
            )
            self.job_id = gui.add_text("Plan job id", "", hint="a job id of POST /api/plans; blank: the latest")
            self.open_plan = gui.add_button("Open plan from the API", icon=viser.Icon.DOWNLOAD)
            self.save_name = gui.add_text("Save as", f"{state.scenario.name}-edited")
            self.save = gui.add_button("Save scenario", icon=viser.Icon.DEVICE_FLOPPY)
        self.scenario.on_update(self._on_scenario)
        self.save.on_click(self._on_save)
        self.open_plan.on_click(self._on_open_plan)

    def _build_planning(self, gui: viser.GuiApi, state: SceneState) -> None:
        w = state.weights
        with gui.add_folder("Planning"):
            self.method = gui.add_dropdown("Method", self.session.service.registry.names(), initial_value=state.method)
            self.alpha = gui.add_vector3("α (d, slope, turn)", w.alpha, min=(0, 0, 0), step=0.1)
            self.beta = gui.add_vector3("β (d, idle, yield)", w.beta, min=(0, 0, 0), step=0.1)
            self.gamma = gui.add_vector2("γ (makespan, idle)", w.gamma, min=(0, 0), step=0.1)
            self.replan0 = gui.add_button("Replan from t = 0", icon=viser.Icon.PLAYER_SKIP_BACK, color="blue")
            self.replan = gui.add_button("Replan", icon=viser.Icon.ROUTE)
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.metrics = gui.add_markdown("")
        self.method.on_update(self._on_method)
        for h in (self.alpha, self.beta, self.gamma):
            h.on_update(self._on_weights)
        self.replan.on_click(lambda _: self.session.replan())
        self.replan0.on_click(lambda _: self.session.replan(from_start=True))

    def _build_playback(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Playback"):
            self.demo = gui.add_button_group("Demo", ("Reset t = 0", "◀ step", "▶ step"))
            self.play = gui.add_checkbox("Play", True)
            self.loop = gui.add_checkbox("Loop", False)
            self.time = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.05, initial_value=0.0)
            self.speed = gui.add_slider("Speed (×)", min=0.25, max=4.0, step=0.25, initial_value=1.0)
            self.clock = gui.add_markdown("")
            self.table = gui.add_markdown("")
        self.play.on_update(lambda e: e.client is not None and self.session.play(e.target.value))
        self.loop.on_update(lambda e: e.client is not None and self.session.set_loop(e.target.value))
        self.speed.on_update(lambda e: e.client is not None and self.session.set_speed(e.target.value))
        self.time.on_update(self._on_seek)
        self.demo.on_click(lambda e: self._demo(str(e.target.value)))

    def _build_robots(self, gui: viser.GuiApi, state: SceneState) -> None:
        ids = [r.id for r in state.scenario.robots]
        o = self.options
        with gui.add_folder("Robots"):
            self.robot = gui.add_dropdown("Robot", (NO_ROBOT, *ids), hint="or click a robot in the scene")
            self.robot_info = gui.add_markdown("*click a robot, or pick one above*")
            self.only_selected = gui.add_checkbox("Only this robot's path", False)
            self.robot_filter = gui.add_text("Show robots", "", hint="ids or patterns, e.g. r1*, r42 (blank: all)")
            self.path_style = gui.add_dropdown("Paths", [p.value for p in PathStyle], initial_value=o.path_style.value)
            self.robot_labels = gui.add_checkbox("Name labels", o.robot_labels)
        self.robot.on_update(lambda e: self._set(selected=None if e.target.value == NO_ROBOT else str(e.target.value)))
        self.only_selected.on_update(lambda e: self._set(only_selected=bool(e.target.value)))
        self.robot_filter.on_update(lambda e: self._filter(str(e.target.value)))
        self.path_style.on_update(lambda e: self._set(path_style=PathStyle(str(e.target.value))))
        self.robot_labels.on_update(lambda e: self._set(robot_labels=bool(e.target.value)))

    def _build_camera_and_record(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Camera"):
            self.camera = gui.add_button_group("View", (ViewAction.FIT.value, ViewAction.TOP_DOWN.value))
            self.follow = gui.add_checkbox("Follow the selected robot", False)
        with gui.add_folder("Record"):
            self.record_format = gui.add_dropdown("Format", [f.value for f in RecordFormat])
            self.record_seconds = gui.add_slider("Seconds", min=1.0, max=120.0, step=1.0, initial_value=10.0)
            self.record_fps = gui.add_slider("Frames / s", min=2.0, max=30.0, step=1.0, initial_value=10.0)
            self.record = gui.add_button("Record", icon=viser.Icon.VIDEO)
            self.snapshot = gui.add_button("PNG snapshot", icon=viser.Icon.CAMERA)
            self.record_note = gui.add_markdown("")
        self.camera.on_click(lambda e: self._on_action(ViewAction(str(e.target.value)), e.client))
        self.follow.on_update(lambda e: self._set(follow=bool(e.target.value)))
        self.snapshot.on_click(lambda e: self._on_action(ViewAction.SNAPSHOT, e.client))
        self.record.on_click(self._on_record_click)

    def _build_edit(self, gui: viser.GuiApi, state: SceneState) -> None:
        o = self.options
        with gui.add_folder("Edit"):
            self.obstacle_mode = gui.add_checkbox(
                "Add obstacle mode", False, hint="click the floor to add an obstacle, an orange one to remove it"
            )
            self.handles = gui.add_checkbox("Goal handles", o.handles)
            self.hidden = gui.add_checkbox("Show hidden obstacles", True)
            self.colouring = gui.add_dropdown(
                "Terrain colours", [c.value for c in ColourBy], visible=state.scenario.grid.heightmap is not None
            )
        self.obstacle_mode.on_update(lambda e: self._set(obstacle_mode=bool(e.target.value)))
        self.handles.on_update(lambda e: self._set(handles=bool(e.target.value)))
        self.hidden.on_update(lambda e: self._set(hidden=bool(e.target.value)))
        self.colouring.on_update(lambda e: self._set(colour_by=ColourBy(str(e.target.value))))

    def _build_diagram(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Coordination diagram"):
            self.diagram_note = gui.add_markdown("")
            self.pair = gui.add_dropdown("Pair", ("—",), visible=False)
            self.diagram_image = gui.add_image(_blank(), format="png", visible=False)
            self.diagram_3d = gui.add_checkbox("3D diagram in the scene", True, visible=False)
        with gui.add_folder("Help", expand_by_default=False):
            gui.add_markdown(HELP)
        self.pair.on_update(lambda e: self._set(pair=str(e.target.value)))
        self.diagram_3d.on_update(lambda e: self._set(diagram_3d=bool(e.target.value)))

    def _build_hotkeys(self, gui: viser.GuiApi) -> None:
        """viser 1.1.1 sends no key events to Python, but its command palette binds hotkeys to commands."""
        keys = (
            ("Play / pause", "space", lambda: self.session.play(not self.session.state().playback.playing)),
            ("Step back", "arrowleft", lambda: self._demo("◀ step")),
            ("Step forward", "arrowright", lambda: self._demo("▶ step")),
            ("Reset to t = 0", "R", lambda: self._demo("Reset t = 0")),
        )
        self.commands = []
        for label, key, fn in keys:
            cmd = gui.add_command(label, hotkey=key)  # type: ignore[arg-type]
            cmd.on_trigger(lambda _e, fn=fn: fn())
            self.commands.append(cmd)

    # ------------------------------------------------------------------ callbacks
    def _set(self, **changes: Any) -> None:
        """A view widget changed: hand the scene the new options."""
        new = self.options.replace(**changes)
        if new != self.options:
            self.options = new
            self._on_options(new)

    def _filter(self, text: str) -> None:
        """A new robot filter: the paths and name labels of the robots it shows get the defaults of a fleet that
        size (a filter of 12 robots out of 100 draws their paths full and names them; an empty one goes back)."""
        ids = [r.id for r in self.session.state().scenario.robots]
        shown = ViewOptions(robot_filter=text).shown(ids)
        sized = ViewOptions.for_fleet(sum(shown))
        self._set(robot_filter=text, path_style=sized.path_style, robot_labels=sized.robot_labels)
        self.path_style.value = sized.path_style.value
        self.robot_labels.value = sized.robot_labels

    def select(self, robot_id: str | None) -> None:
        """A robot was clicked in the scene (or None)."""
        self.robot.value = NO_ROBOT if robot_id is None else robot_id
        self._set(selected=robot_id)

    def _demo(self, which: str) -> None:
        if which.startswith("Reset"):
            self.session.play(False)
            self.session.seek(0.0)
        else:
            t = self.session.state().playback.t
            self.session.play(False)
            self.session.seek(t + (STEP_S if which.startswith("▶") else -STEP_S))
        self._last_seek = 0.0  # the slider follows the clock at once

    def _on_record_click(self, event: viser.GuiEvent) -> None:
        req = RecordRequest(
            RecordFormat(str(self.record_format.value)), float(self.record_fps.value), float(self.record_seconds.value)
        )
        self._on_record(req, event.client)

    def _on_scenario(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        label = str(event.target.value)
        entry = next((e for e in self._entries if e.label == label), None)
        if entry is None:
            return
        try:
            scenario = self.library.load(entry)
        except FleetplanError as exc:
            self.tell(event.client, "Cannot load scenario", str(exc), "red")
            return
        self.session.load(scenario)  # its own method if registered, else the first
        self.save_name.value = f"{scenario.name}-edited"

    def _on_open_plan(self, event: viser.GuiEvent) -> None:
        job_id = str(self.job_id.value).strip() or None
        try:
            view, scenario = self.session.find_plan(job_id)
        except FleetplanError as exc:
            self.tell(event.client, "No plan to open", str(exc), "red")
            return
        self._opened = (scenario, f"plan {view.id}: {scenario.name}")
        self.session.show_plan(scenario, view.result, view.method)
        self.tell(event.client, "Plan opened", f"job {view.id}: {scenario.name}, {view.method}", "green")

    def _on_save(self, event: viser.GuiEvent) -> None:
        name = str(self.save_name.value).strip()
        try:
            sid = self.library.save(self.session.edited_scenario(name))
        except (FleetplanError, OSError, sqlite3.Error) as exc:
            self.tell(event.client, "Not saved", str(exc), "red")
            return
        self.refresh_library(force=True)
        body = f"saved as {sid!r}: in the picker, and under /api/scenarios"
        self.tell(event.client, "Scenario saved", body, "green")

    def refresh_library(self, *, force: bool = False) -> None:
        """Offer the scenarios saved since the last look (through the API too) in the picker."""
        now = time.monotonic()
        if not force and now - self._library_at < LIBRARY_EVERY_S:
            return
        self._library_at = now
        try:
            entries = self.library.entries()
        except sqlite3.Error:
            log.warning("the scenario store could not be read", exc_info=True)
            return
        if entries != self._entries:
            self._entries = entries
            labels = [e.label for e in entries]
            current = str(self.scenario.value)
            self.scenario.options = labels if current in labels else [current, *labels]
            self.scenario.value = current

    def _on_method(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self.session.set_method(str(event.target.value))

    def _on_weights(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        try:
            w = Weights(self.session.state().weights.rho, self.alpha.value, self.beta.value, self.gamma.value)
        except ScenarioError as exc:
            self.tell(event.client, "Bad weights", str(exc), "red")
            return
        self.session.set_weights(w)

    def _on_seek(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        self._last_seek = time.monotonic()
        self.session.seek(float(event.target.value))

    def tell(self, client: viser.ClientHandle | None, title: str, body: str, color: Any = None) -> None:
        """A notification for one client (or all, for None)."""
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            try:
                c.add_notification(title, body, auto_close_seconds=8.0, color=color)
            except Exception:  # a client that just left
                log.debug("notification to a departed client dropped", exc_info=True)

    # ------------------------------------------------------------------ showing state
    def show_scenario(self, scenario: Scenario, state: SceneState) -> ViewOptions:
        """A scenario was (re)loaded: reflect its method, weights and terrain options, and start from the view
        defaults for its fleet (nothing of the previous scenario's selection, filter or gizmos carries over).
        Returns the new options."""
        label = self._label_for(scenario)
        labels = [e.label for e in self._entries]
        self.scenario.options = labels if label in labels else [label, *labels]
        self.scenario.value = label
        self.method.value = state.method
        self.alpha.value = state.weights.alpha
        self.beta.value = state.weights.beta
        self.gamma.value = state.weights.gamma
        self.colouring.visible = scenario.grid.heightmap is not None
        self.save_name.value = f"{scenario.name}-edited"
        o = ViewOptions.for_fleet(
            scenario.n_robots,
            hidden=self.options.hidden,
            colour_by=self.options.colour_by,
            obstacle_mode=self.options.obstacle_mode,
            diagram_3d=self.options.diagram_3d,
        )
        self.options = o
        self.robot.options = [NO_ROBOT, *(r.id for r in scenario.robots)]
        self.robot.value = NO_ROBOT
        self.robot_info.content = "*click a robot, or pick one above*"
        self.only_selected.value = False
        self.robot_filter.value = ""
        self.path_style.value = o.path_style.value
        self.robot_labels.value = o.robot_labels
        self.handles.value = o.handles
        self.follow.value = False
        self.legend.content = legend_html(bool(scenario.hidden_obstacles), False)
        return o

    def _label_for(self, scenario: Scenario) -> str:
        """The picker's entry for a loaded scenario: the saved entry picked for it, its shipped name, or its own
        name (a plan opened from the API says which job it is), so the picker never names the previous one."""
        if self._opened is not None and self._opened[0] is scenario:
            return self._opened[1]
        current = str(self.scenario.value)
        entry = next((e for e in self._entries if e.label == current), None)
        if entry is not None and entry.kind == "saved" and current.startswith(f"saved: {scenario.name}"):
            return current
        return scenario.name

    def show_plan(self, state: SceneState, frame: Frame) -> None:
        seg = frame.segment
        r = seg.result
        if r is None:
            warming = self.warming()
            if warming is not None:
                text = f"**{warming}**  \n*{COLD_START}*"
            else:
                text = f"*planning with {state.method}…*"
        elif r.solved and r.metrics is not None:
            m = r.metrics
            text = (
                f"**{r.method}** solved  \nΓ **{m.performance_index:.2f}** · makespan {m.makespan:.2f} s  \n"
                f"idle {m.total_idle_time:.2f} s · planning {m.planning_time_s * 1e3:.0f} ms"
            )
            if seg.t0 > 0:
                text += (
                    f"  \nspliced in at t = {seg.t0:.2f} s (these figures are from there on; all arrived at "
                    f"t = {seg.t0 + m.makespan:.2f} s); *Replan from t = 0* for the whole run"
                )
            auto = r.diagnostics.get("auto") if r.diagnostics else None
            if isinstance(auto, AutoDiagnostics):
                text += f"  \n*auto chose {auto.ran or r.method}: {_escape(auto.why)}*"
        else:
            text = f"**{r.method}**: {r.status.value}  \n{_escape(r.reason or '')}"
        self.metrics.content = text
        self.time.max = max(round(frame.end + 0.05, 2), 0.1)
        self.legend.content = legend_html(bool(state.scenario.hidden_obstacles), seg.diagnostics is not None)

    def show_robot(self, state: SceneState, frame: Frame) -> None:
        """The selected robot's info: state, arrival, idle, the method of the plan it follows."""
        rid = self.options.selected
        ids = [r.id for r in state.scenario.robots]
        if rid is None or rid not in ids:
            return
        k = ids.index(rid)
        seg = frame.segment
        robot = state.scenario.robots[k]
        lines = [
            f"**{rid}**: {STATE_NAMES[MotionState(int(frame.states[k]))]} at ({frame.positions[k, 0]:.1f}, "
            f"{frame.positions[k, 1]:.1f}) · radius {robot.radius:g} m · speed {robot.speed:g} m/s"
        ]
        traj = None
        if seg.result is not None and seg.result.solved:
            traj = next((tr for tr in seg.result.trajectories if tr.robot_id == rid), None)
        if traj is not None and seg.result is not None:
            length = traj.length
            idle = traj.idle_time
            lines.append(
                f"arrives at t = {seg.t0 + traj.arrival_time:.2f} s · path {length:.1f} m · idle {idle:.2f} s · "
                f"plan by **{seg.result.method}**"
            )
        elif seg.result is not None:
            lines.append(f"no plan ({seg.result.status.value})")
        self.robot_info.content = "  \n".join(lines)

    def warming(self) -> str | None:
        """While the planning workers load (first start: compile) the planners: how far, and for how long."""
        load = self.session.service.load
        if load["ready"] >= load["workers"]:
            return None
        m, sec = divmod(int(time.monotonic() - self._started), 60)
        took = f"{m} min {sec:02d} s" if m else f"{sec} s"
        return f"loading the planners: {load['ready']} of {load['workers']} worker(s) ready after {took}"

    def show_progress(self, state: SceneState) -> None:
        """The job's progress, and playback widgets in step with the clock (another client may have moved it)."""
        pb = state.playback
        for handle, value in ((self.play, pb.playing), (self.loop, pb.loop), (self.speed, pb.speed)):
            if time.time() - handle.update_timestamp > SYNC_QUIET_S:  # never overwrite a click in flight
                handle.value = value
        self.progress.visible = state.planning
        if state.planning:
            self.progress.value = float(np.clip(100.0 * state.progress, 0.0, 100.0))

    def show_clock(self, frame: Frame, ids: list[str]) -> None:
        if time.monotonic() - self._last_seek > SEEK_QUIET_S:
            self.time.value = float(min(round(frame.t, 2), self.time.max))
        warming = self.warming() if frame.segment.result is None else None
        hold = f" · **{warming}**" if warming else " · *waiting for the new plan*" if frame.holding else ""
        self.clock.content = f"t = **{frame.t:.2f} s** of {frame.end:.2f} s{hold}"
        counts = np.bincount(frame.states.astype(np.int64), minlength=3)
        lines = [
            f"{counts[0]} moving · {counts[1]} halted · {counts[2]} arrived",
            "",
            "| robot | state |",
            "|---|---|",
        ]
        for rid, s in list(zip(ids, frame.states.tolist(), strict=True))[:TABLE_ROWS]:
            lines.append(f"| {rid} | {STATE_NAMES[MotionState(s)]} |")
        if len(ids) > TABLE_ROWS:
            lines.append(f"| … | {len(ids) - TABLE_ROWS} more |")
        self.table.content = "\n".join(lines)

    def show_diagram_note(self, text: str, pairs: list[str] | None, show_3d: bool | None) -> None:
        self.diagram_note.content = text
        self.pair.visible = bool(pairs) and len(pairs) > 1
        if pairs:
            self.pair.options = pairs
        self.diagram_image.visible = bool(pairs)
        self.diagram_3d.visible = show_3d is not None
        if show_3d is not None:
            self.diagram_3d.value = show_3d

    def run(self, fn: Callable[[], None]) -> None:
        """Run a GUI update, logging (not raising) if a client raced it."""
        try:
            fn()
        except Exception:
            log.exception("GUI update failed")


def _escape(text: str) -> str:
    return text.replace("*", "\\*").replace("_", "\\_")
