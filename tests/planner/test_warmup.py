"""The warm-up exercises every kernel a real plan uses, so that no plan's clock is spent compiling."""

from __future__ import annotations

from planner import Status, solve
from planner.lacam import LaCAM
from planner.prioritized import PrioritizedPlanner
from planner.warmup import tiny_cases, warm_up


def test_the_warm_up_cases_make_every_method_search():
    cases = tiny_cases()
    for s in cases:
        # the robots' own paths collide: coordination cannot take the independent shortcut, so its search runs
        assert solve(s, method="independent").status is Status.UNSOLVED, s.name
        r = solve(s, method="coordination")
        assert r.solved and not r.diagnostics["coordination"].independent, s.name
    assert {s.connectivity for s in cases} == {4, 8}
    assert any(PrioritizedPlanner(s).terrain_weighted for s in cases)  # the weighted space-time search too
    assert any(LaCAM(s).weighted for s in cases)  # and LaCAM*'s terrain costs


def test_warm_up_reports_its_time_and_takes_a_method_list():
    assert warm_up(methods=["independent"]) >= 0.0


_PROBE = """
import importlib, json, pkgutil, sys
import numpy as np
import planner
from numba.core.registry import CPUDispatcher

def loaded():
    out = set()
    for m in pkgutil.walk_packages(planner.__path__, "planner."):
        for name, obj in vars(importlib.import_module(m.name)).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == m.name and obj.signatures:
                out.add(m.name + "." + name)
    return out

from planner.warmup import warm_up
warm_up()
before = loaded()
from planner import lns, load_scenario, solve, validate_plan
from planner.events import BlockCells
from planner.replan import FleetState
from planner.warmup import repair_case

lns.solve(repair_case(), time_limit_s=10.0, seed=1, initial="prioritized")
hills = load_scenario(sys.argv[2])
solve(hills, method="lacam", time_limit_s=4.0)
s = load_scenario(sys.argv[1])
for method in ("lacam", "lns", "prioritized"):
    p = solve(s, method=method, time_limit_s=4.0)
    if p.solved:
        validate_plan(s, p)
        far = max(p.trajectories, key=lambda tr: tr.arrival_time)  # block a cell on its way, far from all
        x, y = far.xy[len(far.xy) * 3 // 4]
        cell = s.grid.world_to_cell(np.array([x, y]))
        fleet = FleetState(s, p)
        fleet.prepare()  # searches built before the event, as a simulation's or a service's: D* Lite repairs them
        fleet.repair(1.0, [BlockCells((tuple(int(c) for c in cell),))], time_limit_s=10.0)
print(json.dumps(sorted(loaded() - before)))
"""


def test_after_the_warm_up_real_work_loads_no_other_kernel():
    """A kernel the warm-up misses compiles inside the first real plan's time limit on a fresh install (a
    repair from prioritized once timed out so in CI). A fresh process: kernels loaded by earlier tests hide
    nothing. Kernels reached only through other compiled code load with their caller, so entry points count."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    maps = root / "static_maps"
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(maps / "warehouse-fleet.json"), str(maps / "hills.json")],
        cwd=root, capture_output=True, text=True, timeout=600, check=True,
    )  # fmt: skip
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_stale_kernels_are_dropped_when_a_compiled_source_changes(tmp_path):
    from planner.warmup import drop_stale_kernels

    (tmp_path / "_a_core.py").write_text("x = 1\n")
    (tmp_path / "grid.py").write_text("FREE = 0\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    (cache / "_a_core.f-1.py311.nbi").write_bytes(b"index")
    (cache / "_a_core.f-1.py311.1.nbc").write_bytes(b"code")
    (cache / "other.cpython-311.pyc").write_bytes(b"pyc")
    assert drop_stale_kernels(tmp_path)  # no digest yet: what is cached may be stale
    assert sorted(p.name for p in cache.iterdir()) == ["fleetplan-kernels.sha256", "other.cpython-311.pyc"]
    (cache / "_a_core.f-1.py311.nbi").write_bytes(b"index")
    assert not drop_stale_kernels(tmp_path) and (cache / "_a_core.f-1.py311.nbi").exists()  # same sources
    (tmp_path / "grid.py").write_text("FREE = 1\n")  # a constant the kernels freeze
    assert drop_stale_kernels(tmp_path) and not (cache / "_a_core.f-1.py311.nbi").exists()
