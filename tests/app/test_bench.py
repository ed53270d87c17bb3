"""fleetplan bench: a tiny sweep writes the CSV, the Markdown table and the plots; resumes; reports bugs."""

from __future__ import annotations

import csv

import pytest

from app import bench
from app.cli import main
from planner import PlanResult, Status


def _rows(path):
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_a_tiny_sweep_writes_csv_table_and_plots(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["bench", "--methods", "independent,prioritized", "--maps", "arena", "--robots", "2,3", "--seeds", "0,1",
            "--time-limit", "5", "--out", str(out), "--workers", "1", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    rows = _rows(out / "results.csv")
    assert [(r["map"], r["robots"], r["method"], r["seed"]) for r in rows] == [
        ("arena", str(k), m, str(s)) for k in (2, 3) for m in ("independent", "prioritized") for s in (0, 1)
    ]
    for r in rows:
        assert r["status"] in ("solved", "unsolved") and r["validation_error"] == ""
        assert float(r["lb_sum_of_costs"]) > 0
        if r["status"] == "solved":
            assert float(r["soc_ratio"]) >= 1.0 - 1e-9  # never below the lower bound
            if r["method"] == "independent":  # independent paths at full speed are the lower bound itself
                assert float(r["soc_ratio"]) == pytest.approx(1.0)
    assert all(r["status"] == "solved" for r in rows if r["method"] == "prioritized")
    table = (out / "results.md").read_text().splitlines()
    assert table[0].startswith("| map | robots | method | solved")
    assert (
        len(table) == 2 + 4 and "| arena | 2 | independent |" in table[2] and "| arena | 3 | prioritized |" in table[5]
    )
    png = out / "bench-arena.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Resumable: a second run plans nothing new and gives the same file.
    before = (out / "results.csv").read_text()
    calls = []
    orig = bench.run_one
    bench.run_one = lambda spec: calls.append(spec) or orig(spec)
    try:
        assert main(argv) == 0
    finally:
        bench.run_one = orig
    assert calls == [] and (out / "results.csv").read_text() == before


def test_the_instances_are_deterministic_in_the_seed():
    src = bench.resolve_maps(["warehouse"], bench.DEFAULT_MOVINGAI)[0]
    a = bench.build_scenario(bench.RunSpec(src, 5, "independent", 3, 1.0))
    b = bench.build_scenario(bench.RunSpec(src, 5, "independent", 3, 1.0))
    c = bench.build_scenario(bench.RunSpec(src, 5, "independent", 4, 1.0))
    assert [r.start for r in a.robots] == [r.start for r in b.robots] != [r.start for r in c.robots]
    mai = bench.resolve_maps(["random-32-32-10"], bench.DEFAULT_MOVINGAI)[0]
    assert bench.build_scenario(bench.RunSpec(mai, 4, "independent", 0, 1.0)).connectivity == 4


def test_an_unsafe_plan_is_reported_loudly(tmp_path, monkeypatch, capsys):
    def unsafe(scenario, **kw):
        return PlanResult.failure(
            Status.UNSOLVED, "independent", "internal error", diagnostics={"validation_error": "a and b overlap"}
        )

    monkeypatch.setattr(bench, "solve", unsafe)
    argv = ["bench", "--methods", "independent", "--maps", "arena", "--robots", "2", "--seeds", "0",
            "--out", str(tmp_path), "--workers", "1", "--no-progress"]  # fmt: skip
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "BUG" in err and "a and b overlap" in err
    assert "BUG: unsafe plan" in (tmp_path / "results.md").read_text()


def test_a_crashing_planner_is_a_bug_and_the_sweep_goes_on(tmp_path, monkeypatch, capsys):
    def crash(scenario, **kw):
        raise ZeroDivisionError("planner bug")

    monkeypatch.setattr(bench, "solve", crash)
    argv = ["bench", "--methods", "independent", "--maps", "arena", "--robots", "2,3", "--seeds", "0",
            "--out", str(tmp_path), "--workers", "1", "--no-progress"]  # fmt: skip
    assert main(argv) == 3
    assert capsys.readouterr().err.count("crashed: internal error: ZeroDivisionError") == 2
    assert [r["status"] for r in _rows(tmp_path / "results.csv")] == ["crash", "crash"]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--methods", "nope"], "unknown method"),
        (["--maps", "atlantis"], "unknown map"),
        (["--robots", "0"], "positive"),
        (["--robots", "x"], "integers"),
    ],
)
def test_bad_bench_arguments_exit_1(tmp_path, extra, words, capsys):
    argv = ["bench", "--out", str(tmp_path), "--no-progress", "--workers", "1", "--methods", "independent", *extra]
    assert main(argv) == 1
    assert words in capsys.readouterr().err


def test_the_sweep_runs_on_a_dask_cluster_with_the_same_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    base = ["bench", "--methods", "independent", "--maps", "arena", "--robots", "2", "--seeds", "0,1",
            "--no-progress"]  # fmt: skip
    assert main([*base, "--out", str(tmp_path / "local"), "--workers", "1"]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        assert main([*base, "--out", str(tmp_path / "dask"), "--dask-scheduler", c.scheduler_address]) == 0
    strip = lambda rows: [{k: v for k, v in r.items() if k != "planning_time_s"} for r in rows]  # noqa: E731
    assert strip(_rows(tmp_path / "dask" / "results.csv")) == strip(_rows(tmp_path / "local" / "results.csv"))
