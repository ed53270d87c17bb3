"""The scene session: plans through the service, splices replans at the current time, edits, sensing."""

from __future__ import annotations

import numpy as np
import pytest

from app.viz.session import Session
from app.viz.timeline import MotionState
from planner import FleetplanError, Robot, Scenario, load_scenario, scenario_from_dict, scenario_to_dict, validate_plan
from tests.planner.helpers import ascii_grid, cell_xy


@pytest.fixture
def session_of(service):
    made = []

    def make(scen, method=None):
        s = Session(service, scen, method=method).start()
        made.append(s)
        assert s.wait_idle(30)
        return s

    yield make
    for s in made:
        s.close()


def _plan(session):
    seg = session.state().timeline.current
    assert seg.result is not None
    return seg


def _replan_scenario(base: Scenario, seg, session) -> Scenario:
    """The problem the spliced plan solved: robots from where they were at the splice time."""
    pos = session.state().timeline.segments[-2].bundle.positions(seg.t0 - session.state().timeline.segments[-2].t0)
    st = session.state()
    robots = tuple(
        Robot(r.id, tuple(p), tuple(g), r.radius, r.speed) for r, p, g in zip(base.robots, pos, st.goals, strict=True)
    )
    grid = base.grid.with_cells(np.array(sorted(st.added | set(st.discovered))).reshape(-1, 2), True)
    return base.replace(robots=robots, grid=grid, hidden_obstacles=())


def test_the_first_plan_comes_from_the_service_and_passes_the_validator(session_of, lanes):
    s = session_of(lanes)
    seg = _plan(s)
    assert seg.t0 == 0.0 and seg.result.solved and seg.result.method == "independent"
    validate_plan(lanes, seg.result)
    f = s.tick(0.0)
    np.testing.assert_allclose(f.positions, [[0.5, 1.5], [0.5, 4.5]])
    np.testing.assert_allclose(seg.paths["a"], [[0.5, 1.5], *[[x + 0.5, 1.5] for x in range(1, 10)]])
    assert s.plans_installed == 1


def test_the_method_defaults_to_the_scenarios_if_registered_else_the_first(service, lanes):
    assert Session(service, lanes).state().method == "independent"
    assert Session(service, lanes.replace(method="auto-not-registered")).state().method == service.registry.names()[0]
    assert Session(service, lanes, method="never").state().method == "never"


def test_an_added_obstacle_is_avoided_from_the_current_time_on(session_of, lanes):
    s = session_of(lanes)
    s.play(False)
    s.seek(2.0)
    before = s.tick(10.0).positions.copy()
    s.toggle_obstacle((1, 6))
    assert s.wait_idle(30)
    st = s.state()
    seg = st.timeline.current
    assert st.added == {(1, 6)} and seg.t0 == pytest.approx(2.0) and seg.result.solved
    np.testing.assert_allclose(seg.bundle.positions(0.0), before)  # the animation goes on from where it was
    cells = lanes.grid.world_to_cell(seg.paths["a"])
    assert not np.any(np.all(cells == [1, 6], axis=1))
    inflated = lanes.grid.with_cells([(1, 6)], True).inflated(lanes.clearance(lanes.robots[0]))
    assert not inflated[cells[1:-1, 0], cells[1:-1, 1]].any()  # cell centres stay clear of the inflated cell
    validate_plan(_replan_scenario(lanes, seg, s), seg.result)
    assert len(st.timeline.segments) == 2
    np.testing.assert_allclose(s.tick(10.1).positions, before)  # paused: nothing moves


def test_removing_an_added_obstacle_replans_again(session_of, lanes):
    s = session_of(lanes)
    s.toggle_obstacle((1, 6))
    assert s.wait_idle(30)
    s.toggle_obstacle((1, 6))
    assert s.wait_idle(30)
    st = s.state()
    assert st.added == frozenset() and s.plans_installed == 3
    cells = lanes.grid.world_to_cell(st.timeline.current.paths["a"])
    assert np.all(cells[:, 0] == 1)  # straight along its lane again


def test_an_obstacle_on_a_robot_is_refused_and_undone(session_of, lanes):
    s = session_of(lanes)
    s.toggle_obstacle((1, 0))  # robot a's start cell
    assert s.wait_idle(30)
    st = s.state()
    assert st.added == frozenset() and s.plans_installed == 1
    notes = s.notices()
    assert any("Cannot replan" in n.title and "robots[0].start" in n.body and "not added" in n.body for n in notes)


def test_map_obstacles_cannot_be_removed(session_of):
    scen = Scenario(
        "walls", ascii_grid("......", "..@...", "......"), (Robot("a", cell_xy(0, 0), cell_xy(5, 0), 0.35),)
    )
    s = session_of(scen, "independent")
    s.toggle_obstacle((1, 2))
    assert s.wait_idle(30)
    assert s.state().added == frozenset()
    assert any(n.title == "Map obstacle" for n in s.notices())


def test_moving_a_goal_snaps_it_to_the_cell_centre_and_the_path_follows(session_of, lanes):
    s = session_of(lanes)
    s.move_goal("b", (6.2, 2.9))
    assert s.wait_idle(30)
    st = s.state()
    np.testing.assert_allclose(st.goals[1], [6.5, 2.5])
    seg = st.timeline.current
    np.testing.assert_allclose(seg.paths["b"][-1], [6.5, 2.5])
    np.testing.assert_allclose(seg.paths["a"][-1], [9.5, 1.5])
    assert seg.result.solved


def test_a_goal_onto_another_robots_goal_is_undone(session_of, lanes):
    s = session_of(lanes)
    s.move_goal("b", (9.5, 1.5))
    assert s.wait_idle(30)
    np.testing.assert_allclose(s.state().goals[1], [9.5, 4.5])
    assert any("goal was not moved" in n.body for n in s.notices())


def test_an_unsolved_plan_halts_the_robots_and_says_why(session_of, lanes):
    s = session_of(lanes, "never")
    seg = _plan(s)
    assert not seg.result.solved and seg.result.reason == "this test planner never finds a plan"
    f = s.tick(0.0)
    assert list(f.states) == [MotionState.HALTED, MotionState.HALTED]
    assert any("never finds a plan" in n.body for n in s.notices())
    assert set(seg.paths) == {"a", "b"}  # the D* Lite paths are still drawn


def test_replan_with_another_method_and_weights(session_of, lanes):
    s = session_of(lanes)
    s.set_method("fake-coordination")
    s.replan()
    assert s.wait_idle(30)
    seg = _plan(s)
    assert seg.result.method == "fake-coordination" and seg.diagnostics is not None
    assert s.plans_installed == 2


def test_d_star_lite_instances_are_repaired_not_rebuilt(session_of, lanes):
    s = session_of(lanes)
    first = dict(s._dstar)
    s.toggle_obstacle((1, 6))
    assert s.wait_idle(30)
    assert all(s._dstar[k] is first[k] for k in first)
    assert s._dstar["a"].costs.occupancy[1, 6]


def test_sensing_discovers_a_hidden_obstacle_and_the_robots_replan(session_of):
    rows = ["." * 12] * 5
    scen = Scenario(
        "sense",
        ascii_grid(*rows),
        (Robot("a", cell_xy(0, 2), cell_xy(11, 2), 0.35),),
        hidden_obstacles=((2, 7),),
        sensor_range=1.5,
    )
    s = session_of(scen, "independent")
    path0 = s.state().timeline.current.paths["a"]
    assert np.all(scen.grid.world_to_cell(path0)[:, 0] == 2)  # planned straight through the unknown obstacle
    now = 0.0
    for _ in range(40):  # 40 frames of 0.25 s: the robot drives towards the obstacle
        now += 0.25
        s.tick(now)
        if s.state().discovered:
            break
    st = s.state()
    (td, who) = st.discovered[(2, 7)]
    assert who == "a" and 0 < td < 6.0
    assert s.wait_idle(30)
    seg = s.state().timeline.current
    assert seg.t0 == pytest.approx(td, abs=1e-9)
    cells = scen.grid.world_to_cell(seg.paths["a"])
    assert not np.any(np.all(cells == [2, 7], axis=1))
    assert any(n.title == "Obstacle discovered" for n in s.notices())
    f = s.tick(now + 0.1)
    assert (2, 7) in f.discovered


def test_the_edited_scenario_round_trips_through_json(session_of, lanes):
    s = session_of(lanes)
    s.toggle_obstacle((3, 5))
    s.move_goal("a", (8.5, 0.5))
    assert s.wait_idle(30)
    edited = s.edited_scenario("lanes-edited")
    again = scenario_from_dict(scenario_to_dict(edited))
    assert again.name == "lanes-edited" and again.grid.occupancy[3, 5] and again.grid.occupancy.sum() == 1
    assert again.robots[0].start == (0.5, 1.5) and again.robots[0].goal == (8.5, 0.5)


def test_loading_another_scenario_resets_the_session(session_of, lanes):
    s = session_of(lanes)
    s.toggle_obstacle((3, 5))
    assert s.wait_idle(30)
    arena = load_scenario("static_maps/arena.json")
    s.load(arena, "independent")
    assert s.wait_idle(30)
    st = s.state()
    assert st.scenario is arena and st.added == frozenset() and len(st.timeline.segments) == 1
    assert st.timeline.current.result.solved


def test_a_splice_where_two_robots_share_a_cell_waits_until_they_do_not(session_of):
    grid = ascii_grid(*["." * 8] * 5)
    robots = (Robot("a", (0.5, 2.5), (7.5, 2.5), 0.2), Robot("b", (2.5, 3.5), (2.5, 0.5), 0.2, 0.9))
    s = session_of(Scenario("share", grid, robots), "independent")
    s.play(False)
    s.seek(1.55)  # both robots are inside cell (2, 2), apart: not a valid pair of starts
    s.replan()
    assert s.wait_idle(30)
    seg = s.state().timeline.current
    assert seg.result.solved and seg.t0 == pytest.approx(1.75)  # 0.1 s steps until they are in two cells
    # paused, the clock moves on to the splice so that the new plan (paths, metrics) shows at once; it used to
    # stay at 1.55 and show the old plan until one pressed play
    f = s.tick(0.0)
    assert f.t == pytest.approx(1.75) and f.segment is seg
    s.play(True)
    s.seek(1.55)
    s.replan()  # playing, the clock waits at the splice time while the plan is made: not moved
    assert s.wait_idle(30)
    assert s.state().playback.t == pytest.approx(1.55)


def test_a_robot_spliced_mid_move_does_not_drive_back_to_its_cell_centre(session_of, lanes):
    s = session_of(lanes)
    s.play(False)
    s.seek(2.3)  # robot a at x = 2.8, past the centre 2.5 of its cell
    s.replan()
    assert s.wait_idle(30)
    path = s.state().timeline.current.paths["a"]
    np.testing.assert_allclose(path[:2], [[2.8, 1.5], [3.5, 1.5]])
    assert np.all(np.diff(path[:, 0]) > 0)  # forward all the way
    validate_plan(_replan_scenario(lanes, s.state().timeline.current, s), s.state().timeline.current.result)


def test_a_robot_cut_off_by_a_discovery_waits_and_the_others_go_on(session_of):
    grid = ascii_grid("..........", "@@@@.@@@@@", "..........", "..........", "..........")
    robots = (Robot("a", (0.5, 0.5), (9.5, 2.5), 0.35), Robot("b", (0.5, 4.5), (9.5, 4.5), 0.35))
    scen = Scenario("gap", grid, robots, hidden_obstacles=((1, 4),), sensor_range=1.2)
    s = session_of(scen, "independent")
    now = 0.0
    while not s.state().discovered and now < 20:  # a drives to the gap, which is closed
        now += 0.25
        s.tick(now)
    assert s.wait_idle(30)
    st = s.state()
    seg = st.timeline.current
    assert seg.result.solved and seg.t0 > 0
    np.testing.assert_allclose(seg.paths["a"], [seg.bundle.positions(0.0)[0]])  # a waits where it is ...
    np.testing.assert_allclose(seg.paths["b"][-1], [9.5, 4.5])  # ... b goes on to its goal
    np.testing.assert_allclose(st.goals[0], [9.5, 2.5])  # a's goal is still its goal
    s.seek(1e9)  # the end of the plan
    f = s.tick(now + 0.1)
    assert list(f.states) == [MotionState.HALTED, MotionState.ARRIVED]  # a has not arrived
    assert any(n.title == "No way to the goal" and "a" in n.body for n in s.notices())


def test_replan_from_t0_plans_the_whole_run_again(session_of, lanes):
    s = session_of(lanes)
    s.play(False)
    s.seek(3.0)
    s.toggle_obstacle((1, 6))  # spliced in at t = 3
    assert s.wait_idle(30)
    assert _plan(s).t0 == pytest.approx(3.0)
    s.set_method("fake-coordination")
    s.replan(from_start=True)
    assert s.wait_idle(30)
    st = s.state()
    seg = _plan(s)
    assert len(st.timeline.segments) == 1 and seg.t0 == 0.0 and st.playback.t == 0.0
    assert seg.result.method == "fake-coordination"
    edited = lanes.replace(grid=lanes.grid.with_cells([(1, 6)], True))
    validate_plan(edited, seg.result)  # from the original starts, around the obstacle


def test_an_edit_after_the_run_ended_replans_from_t0(session_of, lanes):
    """Removing the last obstacle once every robot has arrived used to show a plan of nothing (Γ 0, makespan 0)."""
    s = session_of(lanes)
    s.play(False)
    s.toggle_obstacle((1, 6))
    assert s.wait_idle(30)
    s.seek(1e9)  # the end of the run
    s.toggle_obstacle((1, 6))  # removed again
    assert s.wait_idle(30)
    seg = _plan(s)
    assert seg.t0 == 0.0 and seg.result.metrics.makespan > 5.0
    validate_plan(lanes, seg.result)


def test_a_plan_from_the_api_opens_by_job_id_or_as_the_latest(session_of, service, lanes, crossing):
    s = session_of(lanes)
    with pytest.raises(FleetplanError):
        s.find_plan("no-such-job")
    job = service.solve(crossing, "independent")
    view, scen = s.find_plan()  # the latest job that is not the scene's own
    assert view.id == job.id and scen.name == crossing.name
    assert s.find_plan(job.id)[0].id == job.id
    s.show_plan(scen, view.result, view.method)
    assert s.wait_idle(30)
    st = s.state()
    assert st.scenario is scen and st.method == "independent"
    seg = _plan(s)
    assert seg.result is view.result and seg.t0 == 0.0
    np.testing.assert_allclose(seg.paths["a"], view.result.trajectories[0].xy)
