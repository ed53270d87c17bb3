"""The scene's GUI panels (shared by every browser client): scenario picker and saving, method and weights,
Replan with a progress bar and the metrics, playback, edit modes, and the coordination-diagram view.

Callbacks only post to the :class:`~app.viz.session.Session` or flag the view; they never wait for planning.
Values the animation thread writes back (the time slider, the method after a scenario switch) arrive with
``event.client is None`` and are ignored, so the server never reacts to its own updates.
"""

from __future__ import annotations

import logging
import sqlite3
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from planner import FleetplanError, Scenario, ScenarioError, Weights
from planner.auto import AutoDiagnostics

from .library import Entry, ScenarioLibrary
from .session import Frame, SceneState, Session
from .timeline import MotionState

if TYPE_CHECKING:
    from .scene import SceneView

__all__ = ["Panels"]

log = logging.getLogger(__name__)

HELP = (
    "**Drag** a goal's arrows to move it; the robot replans when you let go.  \n"
    "**Add obstacle mode**: click the floor to drop an obstacle (each robot's D\\* Lite repairs its path, the "
    "fleet re-coordinates, the animation goes on from now); click an orange obstacle to remove it.  \n"
    "**Legend**: grey boxes are the map, orange ones yours, red ones discovered; purple ghosts are **hidden "
    "obstacles** the robots do not know until one comes within sensor range (purple disc). Red stretches of a path "
    "lie in a collision region; pale lines are the routes already driven. Lights on the robots: green moving, "
    "amber halted, blue arrived."
)
STATE_NAMES = {MotionState.MOVING: "moving", MotionState.HALTED: "halted", MotionState.ARRIVED: "arrived"}
TABLE_ROWS = 12
SEEK_QUIET_S = 0.6  # after a user moves the time slider, the server leaves it alone this long
SYNC_QUIET_S = 1.0  # likewise for the playback widgets the server keeps in step with the clock


def _blank(size: int = 300) -> np.ndarray:
    return np.full((size // 3, size, 3), 255, dtype=np.uint8)


class Panels:
    """Builds the GUI and keeps it in step with the session."""

    def __init__(self, server: viser.ViserServer, session: Session, library: ScenarioLibrary, view: SceneView):
        self.server = server
        self.session = session
        self.library = library
        self.view = view
        self._entries: list[Entry] = library.entries()
        self._last_seek = 0.0
        gui = server.gui
        gui.configure_theme(control_width="medium", show_share_button=False, show_logo=False)
        gui.set_panel_label("fleetplan")
        state = session.state()
        self._build_scenario(gui, state)
        self._build_planning(gui, state)
        self._build_playback(gui)
        self._build_edit(gui, state)
        self._build_diagram(gui)

    # ------------------------------------------------------------------ building
    def _build_scenario(self, gui: viser.GuiApi, state: SceneState) -> None:
        with gui.add_folder("Scenario"):
            labels = [e.label for e in self._entries]
            current = state.scenario.name if state.scenario.name in labels else None
            self.scenario = gui.add_dropdown(
                "Scenario", [*labels] if current else [state.scenario.name, *labels], initial_value=current
            )
            self.save_name = gui.add_text("Save as", f"{state.scenario.name}-edited")
            self.save = gui.add_button("Save scenario", icon=viser.Icon.DEVICE_FLOPPY)
        self.scenario.on_update(self._on_scenario)
        self.save.on_click(self._on_save)

    def _build_planning(self, gui: viser.GuiApi, state: SceneState) -> None:
        w = state.weights
        with gui.add_folder("Planning"):
            self.method = gui.add_dropdown("Method", self.session.service.registry.names(), initial_value=state.method)
            self.alpha = gui.add_vector3("α (d, slope, turn)", w.alpha, min=(0, 0, 0), step=0.1)
            self.beta = gui.add_vector3("β (d, idle, yield)", w.beta, min=(0, 0, 0), step=0.1)
            self.gamma = gui.add_vector2("γ (makespan, idle)", w.gamma, min=(0, 0), step=0.1)
            self.replan = gui.add_button("Replan", icon=viser.Icon.ROUTE, color="blue")
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.metrics = gui.add_markdown("")
        self.method.on_update(self._on_method)
        for h in (self.alpha, self.beta, self.gamma):
            h.on_update(self._on_weights)
        self.replan.on_click(lambda _: self.session.replan())

    def _build_playback(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Playback"):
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

    def _build_edit(self, gui: viser.GuiApi, state: SceneState) -> None:
        with gui.add_folder("Edit"):
            self.obstacle_mode = gui.add_checkbox(
                "Add obstacle mode", False, hint="click the floor to add an obstacle, an orange one to remove it"
            )
            self.handles = gui.add_checkbox("Goal handles", state.scenario.n_robots <= 12)
            self.hidden = gui.add_checkbox("Show hidden obstacles", True)
            self.colouring = gui.add_dropdown(
                "Terrain colours", ("height", "slope"), visible=state.scenario.grid.heightmap is not None
            )
        self.obstacle_mode.on_update(lambda e: self.view.set_obstacle_mode(bool(e.target.value)))
        self.handles.on_update(lambda e: self.view.set_option("handles", bool(e.target.value)))
        self.hidden.on_update(lambda e: self.view.set_option("hidden", bool(e.target.value)))
        self.colouring.on_update(lambda e: self.view.set_option("colour_by", str(e.target.value)))

    def _build_diagram(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Coordination diagram"):
            self.diagram_note = gui.add_markdown("")
            self.pair = gui.add_dropdown("Pair", ("—",), visible=False)
            self.diagram_image = gui.add_image(_blank(), format="png", visible=False)
            self.diagram_3d = gui.add_checkbox("3D diagram in the scene", True, visible=False)
        with gui.add_folder("Help", expand_by_default=False):
            gui.add_markdown(HELP)
        self.pair.on_update(lambda e: self.view.set_option("pair", str(e.target.value)))
        self.diagram_3d.on_update(lambda e: self.view.set_option("diagram_3d", bool(e.target.value)))

    # ------------------------------------------------------------------ callbacks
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

    def _on_save(self, event: viser.GuiEvent) -> None:
        name = str(self.save_name.value).strip()
        try:
            sid = self.library.save(self.session.edited_scenario(name))
        except (FleetplanError, OSError, sqlite3.Error) as exc:
            self.tell(event.client, "Not saved", str(exc), "red")
            return
        self._entries = self.library.entries()
        self.scenario.options = [e.label for e in self._entries]
        body = f"saved as {sid!r}: in the picker, and under /api/scenarios"
        self.tell(event.client, "Scenario saved", body, "green")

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
    def show_scenario(self, scenario: Scenario, state: SceneState) -> None:
        """A scenario was (re)loaded: reflect its method, weights and terrain options."""
        labels = [e.label for e in self._entries]
        if scenario.name in labels:
            self.scenario.value = scenario.name
        self.method.value = state.method
        self.alpha.value = state.weights.alpha
        self.beta.value = state.weights.beta
        self.gamma.value = state.weights.gamma
        self.colouring.visible = scenario.grid.heightmap is not None

    def show_plan(self, state: SceneState, frame: Frame) -> None:
        seg = frame.segment
        r = seg.result
        if r is None:
            text = f"*{_escape(state.status)}*" if state.status.startswith("planning") else "*planning…*"
        elif r.solved and r.metrics is not None:
            m = r.metrics
            text = (
                f"**{r.method}** solved  \nΓ **{m.performance_index:.2f}** · makespan {m.makespan:.2f} s  \n"
                f"idle {m.total_idle_time:.2f} s · planning {m.planning_time_s * 1e3:.0f} ms"
            )
            if seg.t0 > 0:
                text += f"  \nspliced in at t = {seg.t0:.2f} s"
            auto = r.diagnostics.get("auto") if r.diagnostics else None
            if isinstance(auto, AutoDiagnostics):
                text += f"  \n*auto chose {auto.ran or r.method}: {_escape(auto.why)}*"
        else:
            text = f"**{r.method}**: {r.status.value}  \n{_escape(r.reason or '')}"
        self.metrics.content = text
        self.time.max = max(round(frame.end + 0.05, 2), 0.1)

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
        hold = " · *waiting for the new plan*" if frame.holding else ""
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
