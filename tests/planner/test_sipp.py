"""SIPP in MAPF mode: the earliest arrival around reservations, goal holding, the swap rule, the same answer as
the space-time A*, and LNS refining with it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from planner import _spacetime_core as core
from planner import lacam, lns, load_movingai_scenario, validate_plan
from planner.errors import NoPathError
from planner.grid import padded_cell, padded_index
from planner.prioritized import OrderResult, PrioritizedPlanner, warm_up
from planner.sipp import SafeIntervalTable

from .helpers import scenario
from .test_lns import SHARED, _bad_plan
from .test_prioritized import MAPF


@pytest.fixture(autouse=True, scope="module")
def _compiled():
    warm_up()


def _setup(rows, start, goal):
    """The planner of one robot from ``start`` to ``goal`` ((col, row)) and an empty table."""
    s = scenario(rows, [("me", start, goal)], **MAPF)
    p = PrioritizedPlanner(s)
    return p, SafeIntervalTable(p._ncp, p._wp)


def _cells(p, timed):
    """Padded cells of (col, row) positions, one per step."""
    return np.array([padded_index(r, c, p._wp) for c, r in timed], dtype=np.int64)


def _search(p, table, max_arrival=int(core.INF_STEPS)):
    r = p._lattice_robot(0)
    return table.search(
        p._kind(r.clearance), p._dirs, r.start_cell, r.goal_cell, p._heuristic(0),
        max_expansions=p.max_expansions, max_arrival=max_arrival,
    )  # fmt: skip


def _timed(p, found):
    """(step, (col, row)) at every step of a found path."""
    nodes, steps = found
    out = []
    for a in range(len(nodes)):
        r, c = padded_cell(int(nodes[a]), p._wp)
        end = int(steps[a + 1]) if a + 1 < len(nodes) else int(steps[a]) + 1
        out += [(k, (int(c), int(r))) for k in range(int(steps[a]), end)]
    return out


def test_alone_it_drives_its_shortest_path():
    p, t = _setup(["....."], (0, 0), (4, 0))
    nodes, steps = _search(p, t)
    assert list(steps) == [0, 1, 2, 3, 4] and nodes[-1] == padded_index(0, 4, p._wp)


def test_it_waits_exactly_as_long_as_a_crossing_robot_needs():
    # A corridor with a crossing column at col 2: j drives down the column through (2, 1) at steps 0..4;
    # the robot (row 1, col 0 -> col 4) must not enter (2, 1) while j is there nor meet it.
    rows = ["@@.@@", ".....", "@@.@@", "@@.@@"]
    p, t = _setup(rows, (0, 1), (4, 1))
    t.occupy(1, _cells(p, [(2, 0), (2, 0), (2, 1), (2, 2), (2, 3)]))  # in the corridor at step 2 only
    found = _search(p, t)
    # Earliest: (2, 1) at step 2 is held, at step 3 free (j is at (2, 2)); the swap (2,1)<->(2,2) never arises.
    assert found is not None and int(found[1][-1]) == 5
    timed = dict(_timed(p, found))
    assert timed[2] != (2, 1) and timed[3] == (2, 1)
    assert _search(p, t, max_arrival=4) is None  # the bound is exact
    assert _search(p, t, max_arrival=5) is not None


def test_goal_holding_it_finishes_only_after_the_last_robot_passes_its_goal():
    p, t = _setup(["......"], (0, 0), (2, 0))
    # j passes through our goal (2, 0) at step 6 coming from the right, going back right (a U-turn there).
    t.occupy(1, _cells(p, [(5, 0), (5, 0), (5, 0), (5, 0), (4, 0), (3, 0), (2, 0), (3, 0), (4, 0), (5, 0)]))
    found = _search(p, t)
    assert found is not None
    assert int(found[1][-1]) == 7  # alone 2, but j passes at step 6: it follows j out of the goal at step 7
    assert (6, (2, 0)) not in _timed(p, found)
    # Somebody resting at the goal for good: never.
    t.occupy(2, _cells(p, [(2, 0)]))
    assert _search(p, t) is None


def test_the_swap_rule_forbids_exchanging_cells():
    # j moves (1, 0) -> (0, 0) during step 0 -> 1 and rests there; we start at (0, 0) for (2, 0). The direct move
    # (0, 0) -> (1, 0) at step 0 -> 1 is a swap (no vertex conflict): we must dodge through the lower row.
    p, t = _setup(["...", "..."], (0, 0), (2, 0))
    t.occupy(1, _cells(p, [(1, 0), (0, 0)]))
    found = _search(p, t)
    assert found is not None and int(found[1][-1]) == 4
    assert _timed(p, found)[1][1] == (0, 1)
    t.vacate(1, _cells(p, [(1, 0), (0, 0)]))  # vacate is exact: alone again
    assert int(_search(p, t)[1][-1]) == 2


@st.composite
def crowded(draw):
    """A small map with 4-9 robots: each robot's earliest arrival against the others' prioritized paths."""
    h, w = draw(st.integers(3, 6)), draw(st.integers(4, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    occ = rng.random((h, w)) < draw(st.sampled_from([0.0, 0.1, 0.2]))
    free = [(c, r) for r in range(h) for c in range(w) if not occ[r, c]]
    n = min(draw(st.integers(4, 9)), len(free) // 2)
    cells = [free[i] for i in rng.permutation(len(free))[: 2 * n]]
    rows = ["".join("@" if occ[r, c] else "." for c in range(w)) for r in range(h)]
    return scenario(rows, [(f"r{i}", cells[2 * i], cells[2 * i + 1]) for i in range(n)], **MAPF)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(crowded())
def test_property_sipp_finds_the_same_earliest_arrival_as_the_space_time_astar(s):
    try:
        p = PrioritizedPlanner(s)
    except NoPathError:
        p = None
    assume(p is not None and s.n_robots >= 2)
    res = p.plan_order(p.longest_first())
    assume(res.feasible)
    search = lns.LNSSearch(p, seed=0, sipp=False)
    search.load(list(res.paths))
    st_ = search.store
    for i in range(s.n_robots):
        others = search._others(np.array([i]))
        search.hard.build(st_, others)
        astar = search._hard(i, int(core.INF_STEPS))
        table = SafeIntervalTable(p._ncp, p._wp, int(st_.tK.max()) + 1)
        table.occupy_all(st_.cells, st_.toff, st_.tK, others)
        search.sipp = table
        found = search._hard(i, int(core.INF_STEPS))
        search.sipp = None
        assert (astar is None) == (found is None)
        if found is None:
            continue
        assert found.arrival == astar.arrival <= res.paths[i].arrival
        search.sipp = table
        assert search._hard(i, found.arrival - 1) is None  # exact: nothing earlier
        search.sipp = None
        # and the path it found collides with nobody: the others keep theirs, robot i drives it
        trial = list(res.paths)
        trial[i] = found
        validate_plan(s, p.to_plan(OrderResult(res.order, tuple(trial), (), 0), "prioritized"))


def test_lns_refines_with_sipp_in_mapf_mode_and_strictly_improves_a_bad_plan():
    s = scenario(["......", "......", "......"], [("a", (0, 0), (5, 0)), ("b", (0, 2), (5, 2))], **MAPF)
    p, bad = _bad_plan(s, waits=4)
    assert lns.LNSSearch(p).sipp is not None  # MAPF mode replans with SIPP
    out = lns.refine(s, bad, time_limit_s=10.0, seed=0, objective="soc", max_iterations=20)
    validate_plan(s, out)
    d = out.diagnostics["lns"]
    assert d["best_objective"] == 10.0 < d["initial_objective"] == 14.0 and d["accepted_moves"] >= 1


def test_lns_with_sipp_on_a_movingai_instance_is_valid_and_reproducible():
    s = load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", 96)
    first = lacam.solve(s, time_limit_s=20.0, seed=0, anytime=False)  # its first plan, then 150 iterations
    runs = [lns.refine(s, first, time_limit_s=60.0, seed=3, objective="soc", max_iterations=150) for _ in range(2)]
    for r in runs:
        validate_plan(s, r)
    a, b = (r.diagnostics["lns"] for r in runs)
    assert a["best_objective"] == b["best_objective"] <= a["initial_objective"]
    assert [t.samples.tolist() for t in runs[0].trajectories] == [t.samples.tolist() for t in runs[1].trajectories]


@pytest.mark.parametrize(
    ("name", "scen", "k"), [("random-32-32-10", "random-1", 256), ("room-32-32-4", "random-1", 128)]
)
def test_sipp_equals_the_space_time_astar_on_a_crowded_movingai_plan(name, scen, k):
    """Every robot against everybody else's paths in LaCAM's first plan (long waits under goal holding)."""
    s = load_movingai_scenario(SHARED / f"{name}.map", SHARED / f"{name}-{scen}.scen", k)
    p = PrioritizedPlanner(s)
    first = lacam.solve(s, time_limit_s=30.0, seed=0, anytime=False)
    search = lns.LNSSearch(p, seed=0, sipp=False)
    search.load(lns.lattice_paths(p, first))
    st_ = search.store
    table = SafeIntervalTable(p._ncp, p._wp, int(st_.tK.max()) + 1)
    table.occupy_all(st_.cells, st_.toff, st_.tK, np.arange(k, dtype=np.int64))
    for i in range(k):
        search.hard.build(st_, search._others(np.array([i])))
        table.vacate(i, search._cells(i))
        astar = search._hard(i, int(core.INF_STEPS))
        r = p._lattice_robot(i)
        found = table.search(
            p._kind(r.clearance), p._dirs, r.start_cell, r.goal_cell, p._heuristic(i),
            max_expansions=p.max_expansions,
        )  # fmt: skip
        table.occupy(i, search._cells(i))
        assert (found is None) == (astar is None) and (found is None or found[1][-1] == astar.arrival), i


def _first_plan_search(k=96, **kw):
    s = load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", k)
    p = PrioritizedPlanner(s)
    first = lacam.solve(s, time_limit_s=20.0, seed=0, anytime=False)
    search = lns.LNSSearch(p, objective="soc", **kw)
    search.load(lns.lattice_paths(p, first))
    return s, p, search


def _fresh_table(p, store):
    table = SafeIntervalTable(p._ncp, p._wp, int(store.tK.max()) + 1)
    table.occupy_all(store.cells, store.toff, store.tK, np.arange(len(store.tK), dtype=np.int64))
    return table


def _same_table(a, b):
    h = min(a.horizon, b.horizon)
    w = h // 64
    return (
        np.array_equal(a.code[:, :h], b.code[:, :h]) and not a.code[:, h:].any() and not b.code[:, h:].any()
        and np.array_equal(a.bits[:, :w], b.bits[:, :w]) and not a.bits[:, w:].any() and not b.bits[:, w:].any()
        and np.array_equal(a.rest_from, b.rest_from) and np.array_equal(a.rest_robot, b.rest_robot)
    )  # fmt: skip


def test_a_group_replanned_in_one_call_is_the_same_as_robot_by_robot():
    """The compiled neighbourhood replan (parallel LNS's unit of work) against SIPP's searches one by one, with
    the same order and the same sum-of-costs bounds: the same paths, and the same table afterwards."""
    _, p, search = _first_plan_search(seed=0)
    st_ = search.store
    rng = np.random.default_rng(5)
    reused = 0
    for _ in range(6):
        nbhd = np.sort(rng.choice(len(st_.tK), size=8, replace=False))
        table = _fresh_table(p, st_)
        copy = table.copy()
        group = search._group(nbhd, None)
        copy.replan_group(group, max_expansions=20_000)
        for i in group.order:
            table.vacate(int(i), search._cells(int(i)))
        lb = p.lower_bounds
        rest, used = int(lb[group.order].sum()), 0
        for a, i in enumerate(group.order):
            r = p._lattice_robot(int(i))
            rest -= int(lb[i])
            limit = min(group.budget - used - rest, table.horizon - 1)
            found = None
            if limit >= lb[i]:
                found = table.search(p._kind(r.clearance), p._dirs, r.start_cell, r.goal_cell, p._heuristic(int(i)),
                                     max_expansions=20_000, max_arrival=limit)  # fmt: skip
            if found is None:
                assert group.done == a
                break
            cells = [*np.repeat(found[0][:-1], np.diff(found[1])).tolist(), int(found[0][-1])]
            mine = group.cells[group.cell_off[a] : group.cell_off[a + 1]]
            if group.reused[a]:  # its old path, still free, and as early as SIPP's
                reused += 1
                assert mine.tolist() == search._cells(int(i)).tolist() and mine.size == len(cells)
                cells = mine
            else:
                nodes = group.nodes[group.node_off[a] : group.node_off[a + 1]]
                steps = group.steps[group.node_off[a] : group.node_off[a + 1]]
                assert np.array_equal(nodes, found[0]) and np.array_equal(steps, found[1])
                assert mine.tolist() == cells
            table.occupy(int(i), np.array(cells, dtype=np.int64))
            used += int(found[1][-1])
        else:
            assert group.complete
        assert _same_table(table, copy)
        again = _fresh_table(p, st_)  # with restore, the same replan leaves the table as it was
        assert again.replan_group(dataclasses.replace(group), max_expansions=20_000, restore=True).done == group.done
        assert _same_table(again, _fresh_table(p, st_))
    assert reused > 0  # (LaCAM's first plan: many robots already arrive as early as they can)


def test_groups_collide_on_vertex_swap_and_a_goal_held_for_good_only():
    def collide(a, b):
        ca, cb = np.array(a, dtype=np.int64), np.array(b, dtype=np.int64)
        off = lambda c: np.array([0, c.size], dtype=np.int64)  # noqa: E731
        return core_groups_collide(ca, off(ca), cb, off(cb))

    from planner._sipp_core import groups_collide as core_groups_collide

    assert collide([1, 2, 3], [4, 2, 9])  # the same cell at step 1
    assert collide([1, 2], [2, 1])  # a swap
    assert collide([5, 5], [7, 6, 5, 4])  # passes the first robot's goal after it arrived
    assert not collide([1, 2], [2, 3])  # following into the cell the other leaves
    assert not collide([1, 2], [10, 11]) and not collide([5, 6], [7, 5, 4])  # passing before it arrives


@pytest.mark.parametrize("workers", [1, 2])
def test_parallel_lns_keeps_every_table_in_step_and_is_reproducible(workers):
    """LNS with SIPP replans ``workers`` disjoint neighbourhoods a round, each in its own copy of the table: after
    refinement every copy equals the table built afresh from the kept plan, the plan is valid, the iterations
    are counted exactly, and the same seed gives the same plan."""
    runs = []
    for _ in range(2):
        s, p, search = _first_plan_search(seed=3, workers=workers, max_iterations=121)
        before = search.value()
        search.refine()
        assert len(search._tables) == workers and search.stats.iterations == 121
        assert search.value() < before and search.stats.accepted > 0
        fresh = _fresh_table(p, search.store)
        assert all(_same_table(t, fresh) for t in search._tables)
        plan = p.to_plan(search.result(), "lns")
        validate_plan(s, plan)
        runs.append([t.samples.tolist() for t in plan.trajectories])
    assert runs[0] == runs[1]


def test_lns_uses_the_context_executors_workers():
    from planner.base import SolveContext
    from planner.executor import SerialExecutor

    s = scenario(["......", "......"], [("a", (0, 0), (5, 0)), ("b", (0, 1), (5, 1))], **MAPF)
    p = PrioritizedPlanner(s)
    assert lns.LNSSearch(p, context=SolveContext(executor=SerialExecutor())).workers == 1  # e.g. inside auto
    assert lns.LNSSearch(p, workers=2).workers == 2
    assert lns.LNSSearch(p, workers=2, sipp=False).workers == 1  # the A* replanner has one table
    with pytest.raises(ValueError, match="workers"):
        lns.LNSSearch(p, workers=0)


def test_reserving_a_horizon_grows_the_table_to_just_that():
    table = SafeIntervalTable(25, 5, 64)
    table.reserve_horizon(130)  # LNS's tables: one per worker, n_cells bytes a step each
    assert table.horizon == 192 and table.bits.shape == (25, 3)
    table.occupy(0, np.arange(200, dtype=np.int64) % 25)  # a path longer than that grows it (amortised)
    assert table.horizon >= 384


def test_lns_threads_never_outnumber_this_machines_cores():
    import os

    from planner.base import SolveContext

    class Cluster:  # e.g. a Dask cluster of many workers elsewhere: the LNS threads still run here
        workers = 64

    s = scenario(["......", "......"], [("a", (0, 0), (5, 0)), ("b", (0, 1), (5, 1))], **MAPF)
    w = lns.LNSSearch(PrioritizedPlanner(s), context=SolveContext(executor=Cluster())).workers  # type: ignore[arg-type]
    assert w == min(4, os.cpu_count() or 1)
