"""The viser scene nodes, grouped in layers; each layer turns pure geometry (``app.viz.geometry``) into nodes.

Batched wherever there are many of a kind: all map obstacles are one batched mesh, every path is one
line-segment call, all robots are one batched cylinder mesh whose ``batched_positions`` is the only thing
updated per frame (plus a batched status light per robot). Node names (what the scene-building tests look
for)::

    /map/ground /map/grid /map/obstacles /map/edits /map/hidden
    /paths/<i> /conflicts/<i> /trails/<i>     (i = robot index)
    /markers/starts /markers/goals /markers/labels/<id> /goal_handles/<id>
    /robots/body /robots/light /robots/sensor (scenarios with hidden obstacles)
    /diagram/regions/<k> /diagram/curve /diagram/marker /diagram/axes /diagram/labels/<k>
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import viser

from planner import GridMap, Scenario

from . import geometry as geo
from .diagram import Diagram, region_prism_mesh, schedule_points_3d
from .options import ColourBy, PathStyle
from .timeline import MotionState

__all__ = [
    "DiagramLayer",
    "MapLayer",
    "MarkerLayer",
    "PathLayer",
    "RobotLayer",
    "StateColors",
    "diagram_box",
    "diagram_placement",
    "scene_scale",
]


OBSTACLE_RGB = (96, 102, 116)
ADDED_RGB = (255, 115, 0)
DISCOVERED_RGB = (215, 15, 25)
HIDDEN_RGB = (150, 60, 200)
CONFLICT_RGB = (230, 30, 30)
CURVE_RGB = (30, 90, 200)
SELECTED_RGB = (255, 210, 0)
GOAL_LABEL_SCALE = 0.8  # goal labels are smaller than the robots' own
LARGE_FLEET = 24  # above this many robots: thin paths, small goal markers, low-poly robots

#: Status-light colour per :class:`MotionState` (moving, halted, arrived).
StateColors = np.array([[40, 200, 70], [250, 170, 20], [70, 120, 255]], dtype=np.uint8)

_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _wxyz(n: int) -> npt.NDArray[np.float64]:
    return np.tile(_IDENTITY, (n, 1))


def scene_scale(grid: GridMap) -> dict[str, float]:
    """Sizes of scene furniture for a map: obstacle height, line lift and thickness (m)."""
    res = grid.resolution
    (x0, y0), (x1, y1) = grid.extent
    span = max(x1 - x0, y1 - y0)
    return {
        "obstacle_height": max(0.3, res),
        "lift": 0.03 + 0.02 * res,
        "thickness": max(0.04, min(0.12, 0.12 * res)),
        "span": span,
    }


def _batched_boxes(
    scene: viser.SceneApi,
    name: str,
    positions: npt.NDArray[np.float64],
    scales: npt.NDArray[np.float64],
    colors: npt.ArrayLike,
    *,
    opacity: float | None = None,
) -> viser.BatchedMeshHandle:
    verts, faces = geo.unit_box()
    n = len(positions)
    # one colour per instance: the client ignores a single shared colour for batched meshes
    cols = np.broadcast_to(np.asarray(colors, dtype=np.uint8).reshape(-1, 3), (n, 3))
    return scene.add_batched_meshes_simple(
        name,
        verts,
        faces,
        batched_wxyzs=_wxyz(n),
        batched_positions=positions,
        batched_scales=scales,
        batched_colors=np.ascontiguousarray(cols),
        opacity=opacity,
        lod="off",
        visible=n > 0,
    )


class MapLayer:
    """Ground (terrain mesh or floor + grid), map obstacles, and the cells that change: added obstacles,
    discovered hidden ones, and the hidden ones the robots do not know yet (translucent)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.grid: GridMap | None = None
        self.corners: npt.NDArray[np.float64] | None = None
        self.sizes: dict[str, float] = {}

    def draw_map(self, grid: GridMap, colour_by: ColourBy = ColourBy.HEIGHT) -> None:
        self.grid = grid
        self.corners = geo.corner_heights(grid)
        self.sizes = scene_scale(grid)
        self.scene.add_mesh_trimesh("/map/ground", geo.terrain_mesh(grid, colour_by), cast_shadow=False)
        (x0, y0), (x1, y1) = grid.extent
        self.scene.add_grid(
            "/map/grid",
            width=x1 - x0,
            height=y1 - y0,
            cell_size=grid.resolution,
            section_size=grid.resolution * 10,
            position=((x0 + x1) / 2, (y0 + y1) / 2, 0.002),
            visible=grid.heightmap is None,
        )
        if grid.heightmap is None:  # flat: neighbouring cells as one box (far fewer faces to draw)
            pos, scl = geo.obstacle_blocks(grid, grid.occupancy, self.sizes["obstacle_height"])
        else:  # each cell's box stands on its own ground height
            cells = np.argwhere(grid.occupancy)
            pos, scl = geo.obstacle_instances(grid, cells, self.sizes["obstacle_height"], self.corners)
        _batched_boxes(self.scene, "/map/obstacles", pos, scl, OBSTACLE_RGB)

    def draw_changes(
        self,
        added: Sequence[tuple[int, int]],
        discovered: Sequence[tuple[int, int]],
        hidden: Sequence[tuple[int, int]],
        show_hidden: bool,
    ) -> None:
        """Added (orange) and discovered (red) obstacles as solid boxes; still-hidden ones as ghosts."""
        grid = self.grid
        if grid is None:
            return
        h = self.sizes["obstacle_height"]
        cells = [*added, *discovered]
        pos, scl = geo.obstacle_instances(grid, np.array(cells, dtype=np.int64).reshape(-1, 2), h, self.corners)
        colors = np.array([ADDED_RGB] * len(added) + [DISCOVERED_RGB] * len(discovered), dtype=np.uint8)
        _batched_boxes(self.scene, "/map/edits", pos, scl, colors.reshape(-1, 3))
        ghost = np.array(hidden, dtype=np.int64).reshape(-1, 2)
        gpos, gscl = geo.obstacle_instances(grid, ghost, 0.98 * h, self.corners)
        node = _batched_boxes(self.scene, "/map/hidden", gpos, gscl, HIDDEN_RGB, opacity=0.28)
        node.visible = bool(show_hidden and len(ghost))


class PathLayer:
    """Every robot's path in one line-segment node (per-segment colours), the stretches inside collision regions
    in a second and the routes already driven in a third: three draw calls whatever the fleet size (one node
    per robot made a 100-robot scene render at half the frame rate of a 3-robot one)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene

    def draw(
        self,
        grid: GridMap,
        corners: npt.NDArray[np.float64],
        paths: Sequence[npt.NDArray[np.float64]],
        colors: npt.NDArray[np.uint8],
        sizes: Mapping[str, float],
        conflicts: Sequence[Sequence[Sequence[float]]] | None = None,
        conflict_paths: Sequence[npt.NDArray[np.float64] | None] | None = None,
        *,
        faded: bool = False,
        trails: Sequence[npt.NDArray[np.float64]] | None = None,
        shown: Sequence[bool] | None = None,
        style: PathStyle = PathStyle.FULL,
        selected: int | None = None,
    ) -> None:
        """``paths[i]`` ``(M, 2)`` per robot; ``conflicts[i]`` arc-length intervals along ``conflict_paths[i]``
        (the coordination planner's paths) or None. ``faded`` draws thinner lines (paths without a plan);
        ``trails[i]`` is the route already driven before the current plan (thin, pale). Only robots with
        ``shown[i]`` are drawn; ``style`` thin draws pale hairlines (large fleets), except the ``selected``
        robot's path, which is always drawn full."""
        n = len(paths)
        shown = [True] * n if shown is None else list(shown)
        lift, thick = sizes["lift"], sizes["thickness"] * (0.5 if faded else 1.0)
        thin = style is PathStyle.THIN
        lines, line_cols, hot, trail, trail_cols = [], [], [], [], []
        for i, pts in enumerate(paths):
            if not shown[i] or (style is PathStyle.NONE and i != selected):
                continue
            seg = geo.path_segments(pts, grid, lift, corners)
            light = thin and i != selected
            col = (0.5 * colors[i] + 0.5 * 255).astype(np.uint8) if light else colors[i]
            lines.append(seg)
            line_cols.append(np.broadcast_to(col, (len(seg), 2, 3)))
            ivs = conflicts[i] if conflicts is not None else None
            base = conflict_paths[i] if conflict_paths is not None and conflict_paths[i] is not None else pts
            if ivs:
                hot.append(geo.interval_segments(base, ivs, grid, 1.6 * lift, corners))
            if trails is not None:
                tr = geo.path_segments(trails[i], grid, 0.5 * lift, corners)
                trail.append(tr)
                pale = (0.45 * colors[i] + 0.55 * 255).astype(np.uint8)
                trail_cols.append(np.broadcast_to(pale, (len(tr), 2, 3)))
        scale = 0.35 if thin else 1.0
        self._lines("/paths/lines", lines, line_cols, scale * thick)
        red = np.array(CONFLICT_RGB, np.uint8)
        self._lines("/paths/conflicts", hot, [np.broadcast_to(red, (len(h), 2, 3)) for h in hot], 1.8 * scale * thick)
        self._lines("/paths/trails", trail, trail_cols, 0.6 * scale * thick)
        if selected is not None and thin and shown[selected]:
            seg = geo.path_segments(paths[selected], grid, 1.2 * lift, corners)
            self._lines("/paths/selected", [seg], [np.broadcast_to(colors[selected], (len(seg), 2, 3))], 1.4 * thick)
        else:
            self._lines("/paths/selected", [], [], thick)

    def _lines(self, name: str, segs: list, cols: list, thickness: float) -> None:
        segs = [s for s in segs if len(s)]
        cols = [c for c in cols if len(c)]
        pts = np.concatenate(segs) if segs else np.zeros((1, 2, 3))
        rgb = np.ascontiguousarray(np.concatenate(cols)) if cols else np.zeros((1, 2, 3), np.uint8)
        self.scene.add_line_segments(name, pts, rgb, thickness=thickness).visible = bool(segs)


class MarkerLayer:
    """Start discs, goal cones, goal labels and (optionally) goal drag handles."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.handles: dict[str, viser.TransformControlsHandle] = {}
        self.labels: dict[str, viser.LabelHandle] = {}
        self._index = np.zeros(0, dtype=np.int64)
        self._goals: viser.BatchedMeshHandle | None = None
        self._z: npt.NDArray[np.float64] = np.zeros(0)

    def draw(
        self,
        scenario: Scenario,
        goals: npt.NDArray[np.float64],
        colors: npt.NDArray[np.uint8],
        corners: npt.NDArray[np.float64],
        *,
        labels: bool,
        on_goal: Callable[[int, str, npt.NDArray[np.float64]], None] | None,
        shown: Sequence[bool] | None = None,
    ) -> None:
        """``on_goal(index, phase, xy)`` is called while a goal handle is dragged ("update") and at its end.
        Goals (and their labels) are drawn for the robots with ``shown[i]``; a large fleet gets small flat goal
        markers instead of cones."""
        grid = scenario.grid
        n = scenario.n_robots
        shown_arr = np.ones(n, dtype=bool) if shown is None else np.asarray(shown, dtype=bool)
        radii = np.array([r.radius for r in scenario.robots])
        starts = np.array([r.start for r in scenario.robots])
        cyl_v, cyl_f = geo.cylinder_mesh(32)
        zs = geo.ground_height(grid, starts, corners)
        small = n > LARGE_FLEET
        self.scene.add_batched_meshes_simple(
            "/markers/starts",
            cyl_v,
            cyl_f,
            batched_wxyzs=_wxyz(n),
            batched_positions=np.column_stack([starts, zs + 0.005]),
            batched_scales=np.column_stack([radii, radii, np.full(n, 0.02)]),
            batched_colors=colors,
            opacity=0.55,
            lod="off",
            visible=not small,
        )
        self._z = geo.ground_height(grid, goals, corners)
        cone = _cone(8 if small else 24)
        k = np.flatnonzero(shown_arr)
        height = (0.3 if small else 2.2) * radii[k]
        width = (0.45 if small else 1.0) * radii[k]
        self._index = np.full(n, -1)
        self._index[k] = np.arange(len(k))
        self._goals = self.scene.add_batched_meshes_simple(
            "/markers/goals",
            cone[0],
            cone[1],
            batched_wxyzs=_wxyz(max(len(k), 1)),
            batched_positions=np.column_stack([goals[k], self._z[k]]) if len(k) else np.zeros((1, 3)),
            batched_scales=np.column_stack([width, width, height]) if len(k) else np.ones((1, 3)),
            batched_colors=colors[k] if len(k) else np.zeros((1, 3), np.uint8),
            lod="off",
            visible=len(k) > 0,
        )
        wanted = {r.id for i, r in enumerate(scenario.robots) if labels and shown_arr[i]}
        for rid in [rid for rid in self.labels if rid not in wanted]:  # another scenario's, or filtered out
            self.labels.pop(rid).remove()
        for i, r in enumerate(scenario.robots):
            if r.id in wanted:
                # hanging below the goal, a little smaller: a robot's own label stands above it, so the two do
                # not cover each other when the robot reaches its goal
                self.labels[r.id] = self.scene.add_label(
                    f"/markers/labels/{r.id}",
                    r.id,
                    position=(goals[i, 0], goals[i, 1], self._z[i]),
                    anchor="top-center",
                    font_screen_scale=GOAL_LABEL_SCALE,
                )
        self._draw_handles(scenario, goals, on_goal)

    def _draw_handles(
        self,
        scenario: Scenario,
        goals: npt.NDArray[np.float64],
        on_goal: Callable[[int, str, npt.NDArray[np.float64]], None] | None,
    ) -> None:
        ids = [r.id for r in scenario.robots]
        if on_goal is not None and list(self.handles) == ids:
            # keep the gizmos (one may be in a user's hand); move only those whose goal moved
            for k, rid in enumerate(ids):
                h = self.handles[rid]
                if not np.allclose(h.position[:2], goals[k], atol=1e-9):
                    h.position = (goals[k, 0], goals[k, 1], self._z[k] + 0.05)
            return
        for h in self.handles.values():
            h.remove()
        self.handles = {}
        if on_goal is None:
            return
        span = scene_scale(scenario.grid)["span"]
        for k, r in enumerate(scenario.robots):
            h = self.scene.add_transform_controls(
                f"/goal_handles/{r.id}",
                scale=max(0.6, 0.06 * span),
                disable_rotations=True,
                active_axes=(True, True, False),
                depth_test=False,
                position=(goals[k, 0], goals[k, 1], self._z[k] + 0.05),
            )

            def cb(event: viser.TransformControlsEvent, k: int = k) -> None:
                if event.client is not None and event.phase in ("update", "end"):
                    on_goal(k, event.phase, np.asarray(event.target.position[:2], dtype=np.float64))

            h.on_update(cb)
            self.handles[r.id] = h

    def move_goal_marker(self, k: int, xy: npt.NDArray[np.float64]) -> None:
        """Follow a goal handle while it is dragged (one batched update)."""
        if self._goals is None or k >= len(self._index) or self._index[k] < 0:
            return
        pos = np.array(self._goals.batched_positions, dtype=np.float64)
        pos[self._index[k], :2] = xy
        self._goals.batched_positions = pos

    def show_handles(self, visible: bool) -> None:
        for h in self.handles.values():
            h.visible = visible


def _cone(sections: int = 24) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    import trimesh

    m = trimesh.creation.cone(radius=1.0, height=1.0, sections=sections)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


class RobotLayer:
    """All robots as one batched cylinder mesh of their real radii plus one batched status light each.

    :meth:`update` is the per-frame cost: two ``batched_positions`` assignments (and colours when a state
    changed), whatever the number of robots.
    """

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.body: viser.BatchedMeshHandle | None = None
        self.light: viser.BatchedMeshHandle | None = None
        self._states: npt.NDArray[np.int8] | None = None
        self.sensor: viser.BatchedMeshHandle | None = None
        self.labels: dict[int, viser.LabelHandle] = {}
        self.ring: viser.MeshHandle | None = None
        self.selected: int | None = None
        self.on_pick: Callable[[int], None] | None = None  # a click on robot i (in any client)
        self._height = np.zeros(0)
        self._light_z = np.zeros(0)
        self._radii = np.zeros(0)

    def draw(
        self, radii: npt.NDArray[np.float64], colors: npt.NDArray[np.uint8], positions: npt.NDArray[np.float64]
    ) -> None:
        """``radii`` ``(N,)``, ``colors`` ``(N, 3)``, ``positions`` ``(N, 3)`` (x, y, ground z)."""
        n = len(radii)
        if self.sensor is not None:
            self.sensor.remove()
            self.sensor = None
        self.set_labels([], [])
        self.select(None)
        self._radii = np.asarray(radii, dtype=np.float64)
        # a large fleet: fewer triangles and no shadow pass for the robots (software renderers are fill-bound)
        large = n > LARGE_FLEET
        self._height = np.maximum(0.12, 0.6 * radii)
        cyl_v, cyl_f = geo.cylinder_mesh(12 if large else 32)
        self.body = self.scene.add_batched_meshes_simple(
            "/robots/body",
            cyl_v,
            cyl_f,
            batched_wxyzs=_wxyz(n),
            batched_positions=positions,
            batched_scales=np.column_stack([radii, radii, self._height]),
            batched_colors=colors,
            lod="off",
            cast_shadow=not large,
        )

        @self.body.on_click
        def _(event: viser.SceneNodePointerEvent) -> None:
            if event.instance_index is not None and self.on_pick is not None:
                self.on_pick(int(event.instance_index))

        ball = _sphere(0 if large else 2)
        self._light_z = self._height + 0.3 * radii
        self.light = self.scene.add_batched_meshes_simple(
            "/robots/light",
            ball[0],
            ball[1],
            batched_wxyzs=_wxyz(n),
            batched_positions=positions + np.column_stack([np.zeros((n, 2)), self._light_z]),
            batched_scales=0.3 * radii,
            batched_colors=np.tile(StateColors[MotionState.HALTED], (n, 1)),
            lod="off",
            cast_shadow=False,
        )
        self._states = None

    def draw_sensors(self, sensor_range: float, positions: npt.NDArray[np.float64]) -> None:
        """Translucent discs of the sensor range around every robot (scenarios with hidden obstacles)."""
        n = len(positions)
        cyl_v, cyl_f = geo.cylinder_mesh(48)
        self.sensor = self.scene.add_batched_meshes_simple(
            "/robots/sensor",
            cyl_v,
            cyl_f,
            batched_wxyzs=_wxyz(n),
            batched_positions=positions,
            batched_scales=np.tile([sensor_range, sensor_range, 0.01], (n, 1)),
            batched_colors=np.tile(np.array(HIDDEN_RGB, dtype=np.uint8), (n, 1)),
            opacity=0.12,
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
        )

    def update(self, positions: npt.NDArray[np.float64], states: npt.NDArray[np.int8]) -> None:
        """Move every robot (``positions`` ``(N, 3)``) and recolour the lights whose ``states`` ``(N,)``
        changed."""
        if self.body is None or self.light is None:
            return
        self.body.batched_positions = positions
        if self.sensor is not None:
            self.sensor.batched_positions = positions
        lights = positions.copy()
        lights[:, 2] += self._light_z
        self.light.batched_positions = lights
        if self._states is None or not np.array_equal(states, self._states):
            self.light.batched_colors = StateColors[states]
            self._states = states.copy()
        for i, label in self.labels.items():
            label.position = (positions[i, 0], positions[i, 1], positions[i, 2] + 2.2 * self._light_z[i])
        if self.ring is not None and self.selected is not None:
            self.ring.position = tuple(positions[self.selected] + np.array([0.0, 0.0, 0.01]))

    def set_labels(self, ids: Sequence[str], which: Sequence[int]) -> None:
        """Name labels above the robots ``which`` (indices into ``ids``); they follow the robots."""
        keep = set(which)
        for i in [i for i in self.labels if i not in keep]:
            self.labels.pop(i).remove()
        for i in which:
            if i not in self.labels:
                self.labels[i] = self.scene.add_label(f"/robots/labels/{ids[i]}", ids[i], anchor="bottom-center")

    def select(self, index: int | None) -> None:
        """A bright ring around robot ``index`` (None: none)."""
        self.selected = index
        if index is None or index >= len(self._radii):
            if self.ring is not None:
                self.ring.remove()
                self.ring = None
            self.selected = None
            return
        import trimesh

        r = float(self._radii[index])
        ring = trimesh.creation.annulus(r_min=1.25 * r, r_max=1.6 * r, height=0.02, sections=48)
        self.ring = self.scene.add_mesh_simple(
            "/robots/selected", ring.vertices, ring.faces, color=SELECTED_RGB, cast_shadow=False
        )


def _sphere(subdivisions: int = 2) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def diagram_placement(grid: GridMap) -> tuple[npt.NDArray[np.float64], float]:
    """Where the 3D coordination diagram stands: its cube's corner ``origin`` and ``side`` (m), behind the map as
    the default camera sees it (from -y), so both are in view."""
    (x0, _), (x1, y1) = grid.extent
    span = scene_scale(grid)["span"]
    side = 0.6 * span
    return np.array([0.5 * (x0 + x1) - 0.5 * side, y1 + 0.2 * span, 0.0]), side


def diagram_box(grid: GridMap) -> npt.NDArray[np.float64]:
    """``(8, 3)`` corners of a box round the 3D diagram and its labels (the camera frames it)."""
    origin, side = diagram_placement(grid)
    lo, hi = origin, origin + np.array([1.0, 1.15, 1.15]) * side  # the axis labels and the title stick out
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


class DiagramLayer:
    """The 3D coordination diagram of three robots, behind the map: region prisms, the schedule curve, and
    a marker at the current lattice point."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.origin = np.zeros(3)
        self.side = 1.0
        self.axes: tuple[int, int, int] = (0, 1, 2)
        self.diagram: Diagram | None = None
        self._marker: Any = None

    def clear(self) -> None:
        self.diagram = None
        handle = self.scene.get_handle_by_name("/diagram")
        if handle is not None:
            handle.remove()
        self._marker = None

    def draw(self, diagram: Diagram, grid: GridMap, colors: npt.NDArray[np.uint8], visible: bool) -> None:
        self.clear()
        self.diagram = diagram
        self.origin, self.side = diagram_placement(grid)
        self.scene.add_frame("/diagram", show_axes=False, position=tuple(self.origin), visible=visible)
        for k, r in enumerate(diagram.regions):
            verts, faces = region_prism_mesh(diagram, k, self.axes, self.side)
            if len(faces):
                # a region's colour is its two robots' colours mixed, so one sees which pair collides where
                rgb = tuple(int(v) for v in (colors[r.i].astype(float) + colors[r.j]) / 2)
                self.scene.add_mesh_simple(
                    f"/diagram/regions/{k}", verts, faces, color=rgb, opacity=0.45, side="double", flat_shading=True
                )
        curve = schedule_points_3d(diagram, self.axes, self.side)
        if len(curve) > 1:
            self.scene.add_line_segments(
                "/diagram/curve", np.stack([curve[:-1], curve[1:]], 1), CURVE_RGB, thickness=0.01 * self.side
            )
        s = self.side
        axes_pts = np.array([[[0, 0, 0], [s, 0, 0]], [[0, 0, 0], [0, s, 0]], [[0, 0, 0], [0, 0, s]]], dtype=float)
        axis_cols = np.repeat(colors[list(self.axes)][:, None, :], 2, axis=1)
        self.scene.add_line_segments("/diagram/axes", axes_pts, axis_cols, thickness=0.012 * s)
        for k, a in enumerate(self.axes):
            end = axes_pts[k, 1] * 1.06
            self.scene.add_label(f"/diagram/labels/{k}", f"{diagram.robot_ids[a]} steps", position=tuple(end))
        self.scene.add_label("/diagram/labels/title", "coordination diagram", position=(0, s * 1.1, s * 1.05))
        self._marker = self.scene.add_icosphere(
            "/diagram/marker", radius=0.04 * s, color=(255, 200, 0), position=(0.0, 0.0, 0.0)
        )

    def set_visible(self, visible: bool) -> None:
        handle = self.scene.get_handle_by_name("/diagram")
        if handle is not None:
            handle.visible = visible

    def mark(self, t: float) -> None:
        """Put the marker at the schedule's point at plan time ``t``."""
        if self.diagram is None or self._marker is None:
            return
        p = schedule_points_3d(self.diagram, self.axes, self.side, self.diagram.point_at(t))
        if len(p):
            self._marker.position = p[0]
