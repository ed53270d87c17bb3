"""Scene building without a browser: which nodes exist, their counts and positions for a known plan."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import viser

from app.catalog import MapCatalog, catalog_dirs
from app.store import ScenarioStore
from app.viz import geometry as geo
from app.viz.layers import ADDED_RGB, StateColors, diagram_box
from app.viz.library import ScenarioLibrary
from app.viz.options import PathStyle
from app.viz.scene import SceneView
from app.viz.session import Session
from app.viz.timeline import MotionState
from planner import GridMap, Robot, Scenario, grid_from_rows


@pytest.fixture(scope="module")
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


@pytest.fixture
def view_of(server, service, tmp_path):
    made = []

    def make(scen, method=None):
        server.scene.reset()
        session = Session(service, scen, method=method)
        session.play(False)  # the tests move the clock themselves
        session.start()
        assert session.wait_idle(30)
        library = ScenarioLibrary(MapCatalog(catalog_dirs()), ScenarioStore(":memory:"))
        view = SceneView(server, session, library, fps=0).start()
        made.append((view, session))
        return view, session

    yield make
    for view, session in made:
        view.close()
        session.close()
    server.gui.reset()


def node(server, name):
    h = server.scene.get_handle_by_name(name)
    assert h is not None, f"no scene node {name}"
    return h


def test_the_scene_of_a_known_plan(server, view_of, lanes):
    walls = lanes.replace(grid=lanes.grid.with_cells([(3, 3), (3, 4), (0, 9)], True))
    view, _ = view_of(walls)
    frame = view.step()
    assert frame.segment.result.solved
    obstacles = node(server, "/map/obstacles")
    # cells (3, 3) and (3, 4) side by side: one box two cells wide
    np.testing.assert_allclose(obstacles.batched_positions, [[9.5, 0.5, 0.5], [4.0, 3.5, 0.5]])
    np.testing.assert_allclose(obstacles.batched_scales, [[1, 1, 1], [2, 1, 1]])
    assert node(server, "/map/ground") is not None and node(server, "/map/grid").visible
    body = node(server, "/robots/body")
    np.testing.assert_allclose(body.batched_positions, [[0.5, 1.5, 0.0], [0.5, 4.5, 0.0]], atol=1e-6)
    np.testing.assert_allclose(body.batched_scales[:, :2], [[0.35, 0.35], [0.35, 0.35]], rtol=1e-6)
    lines = node(server, "/paths/lines")  # every robot's path in one node, robot by robot, as straight runs
    plan_a, plan_b = frame.segment.paths["a"], frame.segment.paths["b"]
    runs_a, runs_b = geo.straight_runs(plan_a), geo.straight_runs(plan_b)
    assert len(lines.points) == len(runs_a) - 1 + len(runs_b) - 1
    path_a = lines.points[: len(runs_a) - 1]
    np.testing.assert_allclose(path_a[:, 0, :2], runs_a[:-1], rtol=1e-6)
    np.testing.assert_allclose(path_a[:, 1, :2], runs_a[1:], rtol=1e-6)
    np.testing.assert_allclose(path_a[[0, -1], [0, 1], :2], [plan_a[0], plan_a[-1]], rtol=1e-6)
    np.testing.assert_array_equal(lines.colors[0, 0], view._colors[0])
    np.testing.assert_array_equal(lines.colors[-1, 0], view._colors[1])
    assert not node(server, "/paths/conflicts").visible  # independent ran: no collision regions to show
    np.testing.assert_allclose(node(server, "/markers/goals").batched_positions[:, :2], [[9.5, 1.5], [9.5, 4.5]])
    assert node(server, "/markers/labels/b").text == "b"
    np.testing.assert_allclose(node(server, "/goal_handles/a").position[:2], [9.5, 1.5])
    assert "No coordination diagram" in view.panels.diagram_note.content
    assert "**independent** solved" in view.panels.metrics.content
    assert server.scene.get_handle_by_name("/diagram") is None


def test_robots_move_with_the_clock_in_one_batched_node(server, view_of, lanes):
    view, session = view_of(lanes)
    session.play(False)
    session.seek(3.25)
    frame = view.step()
    np.testing.assert_allclose(frame.positions, [[3.75, 1.5], [3.75, 4.5]])
    np.testing.assert_allclose(node(server, "/robots/body").batched_positions[:, :2], frame.positions, rtol=1e-6)
    lights = node(server, "/robots/light")
    np.testing.assert_array_equal(lights.batched_colors, StateColors[[MotionState.MOVING] * 2])
    session.seek(100.0)
    view.step()
    np.testing.assert_array_equal(lights.batched_colors, StateColors[[MotionState.ARRIVED] * 2])


def test_collision_regions_and_the_2d_diagram_come_from_the_diagnostics(server, view_of, crossing):
    view, _ = view_of(crossing)
    frame = view.step()
    diag = frame.segment.diagnostics
    assert diag is not None and diag.regions
    hot = node(server, "/paths/conflicts")
    assert hot.visible
    ((s0, s1),) = diag.conflict_intervals["a"]
    # robot a drives along y = 2.5 from x = 0.5: the highlighted stretch is exactly [0.5 + s0, 0.5 + s1]
    pts = hot.points
    mine = np.all(np.abs(pts[..., 1] - 2.5) < 1e-6, axis=1) & (np.abs(pts[:, 0, 0] - pts[:, 1, 0]) > 1e-9)
    a_hot = pts[mine]  # robot a's stretches come first and run along x; robot b's along y
    np.testing.assert_allclose(a_hot[[0, -1], [0, 1], 0], [0.5 + s0, 0.5 + s1], rtol=1e-6)
    assert mine[: len(a_hot)].all()
    assert view.panels.diagram_image.visible and view.panels.diagram_image.image.shape[2] == 3
    assert "1 collision region(s) over 2 robots" in view.panels.diagram_note.content
    assert server.scene.get_handle_by_name("/diagram") is None  # 2 robots: the diagram is the 2D panel


def test_three_robots_get_a_3d_diagram_beside_the_map(server, view_of, three):
    view, _ = view_of(three)
    view.step()
    diagram = view.diagram3d.diagram
    assert diagram is not None and len(diagram.regions) == 2  # a x b and b x c cross
    for k in range(len(diagram.regions)):
        assert len(node(server, f"/diagram/regions/{k}").vertices) > 0
    assert node(server, "/diagram/curve").points.shape[1:] == (2, 3)
    assert node(server, "/diagram").position[1] > three.grid.extent[1, 1]  # behind the map
    assert view.panels.pair.visible and len(view.panels.pair.options) == 3


def test_a_click_in_obstacle_mode_adds_an_obstacle_and_the_paths_avoid_it(server, view_of, lanes):
    view, session = view_of(lanes)
    view.set_obstacle_mode(True)
    view._on_click(SimpleNamespace(ray_origin=(6.5, 1.5, 20.0), ray_direction=(0.0, 0.0, -1.0)))
    assert session.wait_idle(30)
    frame = view.step()
    edits = node(server, "/map/edits")
    np.testing.assert_allclose(edits.batched_positions, [[6.5, 1.5, 0.5]])
    np.testing.assert_array_equal(edits.batched_colors, [ADDED_RGB])
    cells = lanes.grid.world_to_cell(frame.segment.paths["a"])
    assert not np.any(np.all(cells == [1, 6], axis=1))
    n_a = len(geo.straight_runs(frame.segment.paths["a"])) - 1
    np.testing.assert_allclose(node(server, "/paths/lines").points[n_a - 1, 1, :2], [9.5, 1.5], rtol=1e-6)
    # clicking the orange box's top removes it again
    view._on_click(SimpleNamespace(ray_origin=(6.5, 1.5, 20.0), ray_direction=(0.0, 0.0, -1.0)))
    assert session.wait_idle(30)
    view.step()
    assert not node(server, "/map/edits").visible
    view.set_obstacle_mode(False)


def test_dragging_a_goal_handle_moves_the_marker_then_replans(server, view_of, lanes):
    view, session = view_of(lanes)
    view._on_goal(1, "update", np.array([6.0, 2.2]))
    view.step()
    np.testing.assert_allclose(node(server, "/markers/goals").batched_positions[1, :2], [6.0, 2.2], rtol=1e-6)
    view._on_goal(1, "end", np.array([6.2, 2.2]))
    assert session.wait_idle(30)
    frame = view.step()
    np.testing.assert_allclose(frame.segment.paths["b"][-1], [6.5, 2.5])
    np.testing.assert_allclose(node(server, "/goal_handles/b").position[:2], [6.5, 2.5])


def test_hidden_obstacles_are_ghosts_until_discovered(server, view_of):
    scen = Scenario(
        "ghost",
        grid_from_rows(["." * 12] * 5),
        (Robot("a", (0.5, 2.5), (11.5, 2.5), 0.35),),
        hidden_obstacles=((2, 8),),
        sensor_range=1.5,
    )
    view, session = view_of(scen, "independent")
    view.step()
    ghost = node(server, "/map/hidden")
    assert ghost.visible
    np.testing.assert_allclose(ghost.batched_positions[:, :2], [[8.5, 2.5]])
    assert not node(server, "/map/edits").visible
    session.seek(7.0)  # within sensor range of the hidden cell
    view.step()
    assert session.wait_idle(30)
    view.step()
    assert not node(server, "/map/hidden").visible
    np.testing.assert_allclose(node(server, "/map/edits").batched_positions[:, :2], [[8.5, 2.5]])
    assert session.state().timeline.current.t0 > 0


def test_terrain_maps_get_a_coloured_ground_and_robots_on_it(server, view_of):
    hm = np.tile(np.linspace(0.0, 2.0, 8), (4, 1))
    grid = GridMap(np.zeros((4, 8), dtype=bool), 1.0, np.zeros(2), hm)
    scen = Scenario("slope", grid, (Robot("a", (0.5, 1.5), (7.5, 1.5), 0.35),))
    view, _ = view_of(scen, "independent")
    frame = view.step()
    assert not node(server, "/map/grid").visible
    z = node(server, "/robots/body").batched_positions[0, 2]
    assert z == pytest.approx(hm[1, 0] * 0.75 + hm[1, 1] * 0.25, abs=1e-6)  # corner-lattice ground height
    assert frame.segment.result.solved


def test_the_coordination_planners_own_diagnostics_are_drawn(server, view_of, crossing):
    view, _ = view_of(crossing, "coordination")
    frame = view.step()
    seg = frame.segment
    assert seg.result.solved and seg.result.method == "coordination"
    diag = seg.diagnostics
    assert diag is not None and diag.regions
    assert diag.conflict_intervals["a"]
    (s0, _), *_ = diag.conflict_intervals["a"]
    hot = node(server, "/paths/conflicts").points
    np.testing.assert_allclose(hot[0, 0, :2], [0.5 + s0, 2.5], atol=1e-6)  # robot a drives along y = 2.5 from x = 0.5
    assert "collision region(s) over 2 robots" in view.panels.diagram_note.content
    assert view.panels.diagram_image.visible


def _labels(server):
    return sorted(name for name, h in server.scene._handle_from_node_name.items() if isinstance(h, viser.LabelHandle))


def test_switching_scenarios_leaves_nothing_of_the_old_one(server, view_of, three, lanes):
    view, session = view_of(three)
    view.step()
    before = _labels(server)
    assert "/markers/labels/c" in before and "/robots/labels/c" in before
    assert any(n.startswith("/diagram/labels/") for n in before)
    view.set_options(selected="c", robot_filter="c")
    session.load(lanes)
    assert session.wait_idle(30)
    view.step()
    assert _labels(server) == ["/markers/labels/a", "/markers/labels/b", "/robots/labels/a", "/robots/labels/b"]
    assert server.scene.get_handle_by_name("/diagram") is None
    assert view.options.selected is None and view.options.robot_filter == ""  # no selection carried over
    assert view.robots.ring is None
    assert sorted(view.markers.handles) == ["a", "b"]


def test_save_as_follows_a_switch_but_keeps_a_typed_name_through_edits(server, view_of, three, lanes):
    view, session = view_of(three)
    view.step()
    assert view.panels.save_name.value == "three-edited"
    session.load(lanes)
    assert session.wait_idle(30)
    view.step()
    assert view.panels.save_name.value == "lanes-edited"  # another scenario: its own name
    view.panels.save_name.value = "my-lanes"
    view.set_obstacle_mode(True)
    view._on_click(SimpleNamespace(ray_origin=(6.5, 1.5, 20.0), ray_direction=(0.0, 0.0, -1.0)))
    assert session.wait_idle(30)
    view.step()
    assert view.panels.save_name.value == "my-lanes"  # an edit of the same scenario keeps what the user typed
    view.set_obstacle_mode(False)


def test_large_fleets_get_no_gizmos_and_thin_paths_and_handles_do_not_carry_over(server, view_of, lanes):
    rows = ["." * 20] * 16
    robots = tuple(Robot(f"r{i}", (0.5, i + 0.5), (19.5, i + 0.5), 0.35) for i in range(0, 16, 2))
    fleet = Scenario("fleet", grid_from_rows(rows), robots, method="independent")
    view, session = view_of(lanes)
    assert view.options.handles and view.panels.handles.value
    session.load(fleet)
    assert session.wait_idle(30)
    view.step()
    assert not view.options.handles and not view.panels.handles.value
    assert view.markers.handles == {}
    view.set_options(handles=True)
    view.step()
    assert len(view.markers.handles) == 8
    session.load(lanes)  # a small fleet again: its own default (on), whatever was ticked before
    assert session.wait_idle(30)
    view.step()
    assert view.options.handles and sorted(view.markers.handles) == ["a", "b"]
    session.load(fleet)
    assert session.wait_idle(30)
    view.step()
    assert view.markers.handles == {}


def test_a_filter_or_the_selection_limits_the_drawn_paths(server, view_of, three):
    view, _ = view_of(three)
    frame = view.step()
    n_seg = {rid: len(geo.straight_runs(frame.segment.paths[rid])) - 1 for rid in "abc"}
    assert len(node(server, "/paths/lines").points) == sum(n_seg.values())
    view.set_options(robot_filter="b, c")
    view.step()
    assert len(node(server, "/paths/lines").points) == n_seg["b"] + n_seg["c"]
    assert len(node(server, "/markers/goals").batched_positions) == 2
    assert _labels(server).count("/markers/labels/a") == 0
    view.set_options(robot_filter="", selected="a", only_selected=True)
    view.step()
    assert len(node(server, "/paths/lines").points) == n_seg["a"]


def test_clicking_a_robot_selects_it_and_the_panel_tells_its_arrival_and_method(server, view_of, lanes):
    view, _ = view_of(lanes)
    frame = view.step()
    view.robots.on_pick(1)
    view.step()
    view._show_panels(frame, np.zeros((2, 3)))
    assert view.options.selected == "b" and view.panels.robot.value == "b"
    assert view.robots.ring is not None and view.robots.selected == 1
    traj = frame.segment.result.trajectories[1]
    info = view.panels.robot_info.content
    assert f"arrives at t = {traj.arrival_time:.2f} s" in info and "**independent**" in info
    assert "idle 0.00 s" in info  # a free lane: no waiting


def _window_uv(position, look_at, points, aspect=1.6, fov_deg=75.0):
    """Where ``points`` appear in a window looking from ``position`` at ``look_at``: depth, u and v (-1..1)."""
    pos, look = np.asarray(position, dtype=float), np.asarray(look_at, dtype=float)
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = np.asarray(points, dtype=float) - pos
    depth = rel @ fwd
    t = np.tan(np.deg2rad(fov_deg / 2))
    return depth, (rel @ right) / depth / t / aspect, (rel @ up) / depth / t


def _elevation(position, look_at) -> float:
    d = np.asarray(position, dtype=float) - np.asarray(look_at, dtype=float)
    return float(np.degrees(np.arcsin(d[2] / np.linalg.norm(d))))


def test_the_camera_frames_the_3d_diagram_only_when_one_is_drawn(server, view_of, three):
    """crossing's 3 robots planned by hill climbing (auto's choice) have no 3D diagram: the camera used to leave
    room for one anyway, and the map filled half the window."""
    view, session = view_of(three, method="independent")
    view.step()
    assert view.diagram3d.diagram is None
    cam = server.initial_camera
    assert _elevation(cam.position, cam.look_at) == pytest.approx(72.0, abs=0.5)  # the map alone
    session.load(three.replace(name="three-again"))  # fake-coordination: a 3D diagram with its first plan
    assert session.wait_idle(30)
    view.step()
    assert view.diagram3d.diagram is not None
    assert _elevation(cam.position, cam.look_at) == pytest.approx(55.0, abs=0.5)
    depth, u, v = _window_uv(cam.position, cam.look_at, diagram_box(three.grid))  # the whole diagram in view
    assert np.all(depth > 0) and np.all(np.abs(v) <= 1.0) and np.all(u >= -1.0) and np.all(u <= 1.0 - 2 * 0.26)
    moved = (cam.position, cam.look_at)
    session.replan()  # later plans leave the camera alone
    assert session.wait_idle(30)
    view.step()
    np.testing.assert_allclose(cam.position, moved[0])


def test_the_camera_frames_every_shipped_map(server):
    from app.viz.scene import camera_pose

    catalog = MapCatalog(catalog_dirs())
    for name in catalog.scenario_names():
        scen = ScenarioLibrary(catalog, ScenarioStore(":memory:")).resolve(name)
        pos, look = camera_pose(scen.grid)
        (x0, y0), (x1, y1) = scen.grid.extent
        corners = np.array([[x, y, 0.0] for x in (x0, x1) for y in (y0, y1)])
        depth, u, v = _window_uv(pos, look, corners)
        assert np.all(depth > 0), name
        assert np.all(np.abs(v) <= 1.0) and np.all(u >= -1.0) and np.all(u <= 1.0 - 2 * 0.26 + 1e-6), name
        if scen.grid.heightmap is None:
            assert _elevation(pos, look) >= 70.0, name  # 1 m walls do not hide 1 m lanes
        pos, look = camera_pose(scen.grid, diagram=True)  # and with a 3D diagram: all of it (crossing's top was cut)
        depth, u, v = _window_uv(pos, look, np.vstack([corners, diagram_box(scen.grid)]))
        assert np.all(depth > 0) and np.all(np.abs(v) <= 1.0), name
        assert np.all(u >= -1.0) and np.all(u <= 1.0 - 2 * 0.26 + 1e-6), name
    top, look = camera_pose(scen.grid, top_down=True)
    assert np.degrees(np.arcsin((top - look)[2] / np.linalg.norm(top - look))) > 89.0


def test_goal_labels_hang_below_the_goals_and_robot_labels_stand_above_the_robots(server, view_of, lanes):
    """arena-9's robots meet at their goals in the middle: a robot's label and its goal's label sat at the same
    height there and covered each other."""
    view, session = view_of(lanes)
    session.seek(1e9)  # every robot at its goal
    view.step()
    goal, robot = node(server, "/markers/labels/a"), node(server, "/robots/labels/a")
    assert goal.anchor == "top-center" and goal.position[2] == pytest.approx(0.0)
    assert robot.anchor == "bottom-center" and robot.position[2] > 0.3
    assert goal.font_screen_scale < robot.font_screen_scale
    np.testing.assert_allclose(goal.position[:2], robot.position[:2])


def test_a_filter_of_a_few_robots_of_a_large_fleet_draws_their_paths_full_and_names_them(server, view_of):
    rows = ["." * 40] * 30
    robots = tuple(Robot(f"r{i}", (0.5, i + 0.5), (39.5, i + 0.5), 0.35) for i in range(30))
    fleet = Scenario("fleet30", grid_from_rows(rows), robots, method="independent")
    view, _ = view_of(fleet)
    view.step()
    assert view.options.path_style is PathStyle.THIN and not view.options.robot_labels
    assert _labels(server) == []
    view.panels._filter("r1*")  # r1, r10 ... r19: 11 robots
    view.step()
    assert view.options.path_style is PathStyle.FULL and view.options.robot_labels
    assert view.panels.path_style.value == "full" and view.panels.robot_labels.value
    want = {"r1", *(f"r1{k}" for k in range(10))}
    assert set(_labels(server)) == {f"/markers/labels/{i}" for i in want} | {f"/robots/labels/{i}" for i in want}
    assert len(node(server, "/paths/lines").points) == 11  # one straight run each, drawn at full thickness
    assert node(server, "/paths/lines").thickness == pytest.approx(view.map.sizes["thickness"])
    view.panels._filter("")
    view.step()
    assert view.options.path_style is PathStyle.THIN and _labels(server) == []


def test_a_plan_opened_from_the_api_is_named_in_the_picker(server, view_of, service, lanes, crossing):
    view, session = view_of(lanes)
    view.step()
    assert view.panels.scenario.value == "lanes"
    job = service.solve(crossing, "independent")
    view.panels.job_id.value = job.id
    view.panels._on_open_plan(SimpleNamespace(client=None))
    assert session.wait_idle(30)
    view.step()
    label = f"plan {job.id}: cross"
    assert view.panels.scenario.value == label and label in view.panels.scenario.options  # not "lanes" any more
    view.panels.refresh_library(force=True)
    assert view.panels.scenario.value == label


def test_a_cold_start_says_the_planners_are_loading_and_for_how_long(server, view_of, lanes, monkeypatch):
    from app.service import PlanningService
    from app.viz.session import Frame
    from app.viz.timeline import Segment, TrajectoryBundle

    view, session = view_of(lanes)
    starts = np.array([r.start for r in lanes.robots])
    seg = Segment(0.0, TrajectoryBundle.static(starts, starts))  # no plan yet
    frame = Frame(0.0, 0.0, starts, np.ones(2, np.int8), seg, frozenset(), True, 0)
    warm = {"running": 0, "queued": 1, "workers": 2, "ready": 1}
    monkeypatch.setattr(PlanningService, "load", property(lambda self: warm))
    view.panels._started -= 75.0
    view.panels.show_plan(session.state(), frame)
    view.panels.show_clock(frame, ["a", "b"])
    assert "loading the planners: 1 of 2 worker(s) ready after 1 min 15 s" in view.panels.metrics.content
    assert "first start only" in view.panels.metrics.content
    assert "loading the planners" in view.panels.clock.content  # at the top of the panel too
    warm["ready"] = 2
    view.panels.show_plan(session.state(), frame)
    view.panels.show_clock(frame, ["a", "b"])
    assert "planning with" in view.panels.metrics.content and "loading" not in view.panels.clock.content


def test_the_panels_do_not_import_the_scene():
    import ast
    from pathlib import Path

    import app.viz.panels as panels

    tree = ast.parse(Path(panels.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert "scene" not in imported and "app.viz.scene" not in imported
