"""The fleetplan CLI per ../shared/interfaces.md: outputs and exit codes (0 solved, 1 bad input,
2 infeasible or timeout)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT / "static_maps" / "movingai"


def _scenario(tmp_path: Path, robots, rows=("......", "......", "......")) -> Path:
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"name": "t", "map": {"rows": list(rows)}, "robots": robots}))
    return p


def test_methods_lists_the_registry(capsys):
    assert main(["methods"]) == 0
    names = capsys.readouterr().out.split()
    assert "independent" in names


def test_plan_writes_the_plan_json_and_validate_accepts_it(tmp_path, capsys):
    s = _scenario(tmp_path, [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}])
    out = tmp_path / "plan.json"
    assert main(["plan", str(s), "--method", "independent", "--out", str(out)]) == 0
    plan = json.loads(out.read_text())
    assert plan["status"] == "solved" and plan["method"] == "independent" and plan["reason"] is None
    assert set(plan["metrics"]) == {
        "performance_index",
        "makespan",
        "sum_of_costs",
        "total_idle_time",
        "planning_time_s",
    }
    r = plan["robots"][0]
    assert r["id"] == "a" and r["trajectory"][0] == [0.0, 0.5, 0.5] and r["trajectory"][-1][1:] == [5.5, 0.5]
    capsys.readouterr()
    assert main(["validate", str(s), str(out)]) == 0
    # tamper: twice as fast as the robot can drive
    plan["robots"][0]["trajectory"] = [[t / 2, x, y] for t, x, y in plan["robots"][0]["trajectory"]]
    out.write_text(json.dumps(plan))
    assert main(["validate", str(s), str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "too fast" in err[0] and "a" in err[0]


def test_plan_prints_json_to_stdout_without_out(tmp_path, capsys):
    s = _scenario(tmp_path, [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}])
    assert main(["plan", str(s), "--method", "independent"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "solved"


def test_infeasible_exits_2_with_the_reason_on_stderr(tmp_path, capsys):
    s = _scenario(
        tmp_path,
        [
            {"id": "a", "start": [0.5, 1.5], "goal": [5.5, 1.5]},
            {"id": "b", "start": [5.5, 1.5], "goal": [0.5, 1.5]},
        ],
    )
    assert main(["plan", str(s), "--method", "independent"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fleetplan: unsolved:") and "collide" in err


@pytest.mark.parametrize(
    "argv, words",
    [
        (["plan", "missing.json"], "cannot read scenario"),
        (["plan"], "give a scenario file"),
        (["plan", "--map", "x.map"], "go together"),
        (["plan", "X", "--method", "nope"], "invalid choice"),
        (["plan", "X", "--time-limit", "abc"], "invalid float"),
        (["bogus"], "invalid choice"),
        (["validate", "only-one.json"], "required"),
    ],
)
def test_bad_input_is_one_line_on_stderr_and_exit_1(argv, words, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse exits through _Parser.error
        code = exc.code
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and words in err[-1]


def test_scenario_errors_name_the_robot(tmp_path, capsys):
    s = _scenario(tmp_path, [{"id": "r7", "start": [9.5, 0.5], "goal": [5.5, 0.5]}])
    assert main(["plan", str(s)]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "robots[0].start" in err and "outside the map" in err


def test_movingai_flags_load_a_benchmark_instance(tmp_path, capsys):
    out = tmp_path / "p.json"
    code = main(
        [
            "plan", "--map", str(SHARED / "random-32-32-10.map"), "--scen",
            str(SHARED / "random-32-32-10-random-1.scen"), "--agents", "1", "--method", "independent",
            "--out", str(out),
        ]
    )  # fmt: skip
    assert code == 0
    assert json.loads(out.read_text())["robots"][0]["trajectory"][0] == [0.0, 11.5, 6.5]


def test_the_console_script_runs_as_a_process(tmp_path):
    s = _scenario(tmp_path, [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}])
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "plan", str(s), "--method", "independent"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["status"] == "solved"


def test_coordination_solves_a_crossing_and_the_plan_validates(tmp_path, capsys):
    s = _scenario(
        tmp_path,
        [
            {"id": "a", "start": [0.5, 1.5], "goal": [5.5, 1.5]},
            {"id": "b", "start": [1.5, 0.5], "goal": [1.5, 2.5]},  # both at (1.5, 1.5) at t = 1 on their own
        ],
    )
    out = tmp_path / "plan.json"
    assert main(["plan", str(s), "--method", "coordination", "--out", str(out), "--diagnostics"]) == 0
    plan = json.loads(out.read_text())
    assert plan["status"] == "solved" and plan["method"] == "coordination"
    assert plan["metrics"]["total_idle_time"] > 0  # one of them waits for the other
    assert plan["diagnostics"]["coordination"]["selected"] in ("a", "b")
    capsys.readouterr()
    assert main(["validate", str(s), str(out)]) == 0


def test_coordination_corridor_swap_exits_2_with_the_reason(tmp_path, capsys):
    s = _scenario(
        tmp_path,
        [
            {"id": "a", "start": [0.5, 1.5], "goal": [5.5, 1.5]},
            {"id": "b", "start": [5.5, 1.5], "goal": [0.5, 1.5]},
        ],
        rows=("@@@@@@", "......", "@@@@@@"),
    )
    assert main(["plan", str(s), "--method", "coordination"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fleetplan: unsolved: deadlock: robots 'a' and 'b'") and "near (3.00, 1.50)" in err


def test_methods_lists_coordination(capsys):
    assert main(["methods"]) == 0
    assert "coordination" in capsys.readouterr().out.split()


@pytest.mark.parametrize(
    "argv, words",
    [
        (
            ["serve", "--scenario", "atlantis"],
            "unknown scenario 'atlantis'; shipped: arena-9, arena, corridor-bay, crossing",
        ),
        (["serve", "--port", "70000"], "port: Input should be less than or equal to 65535"),
        (["serve", "--workers", "0"], "workers: Input should be greater than or equal to 1"),
    ],
)
def test_serve_refuses_bad_settings_with_one_line(argv, words, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_serve_on_a_public_address_demands_a_token(capsys, monkeypatch):
    monkeypatch.delenv("FLEETPLAN_TOKEN", raising=False)
    for host in ("0.0.0.0", "::", "192.0.2.1"):
        assert main(["serve", "--host", host, "--port", "0"]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "set FLEETPLAN_TOKEN" in err[0], err
    monkeypatch.setenv("FLEETPLAN_TOKEN", "short")
    assert main(["serve", "--host", "0.0.0.0", "--port", "0"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "token:" in err[0] and "at least 16" in err[0], err


def test_serve_refuses_a_port_in_use(capsys):
    import socket

    with socket.create_server(("127.0.0.1", 0)) as taken:
        assert main(["serve", "--port", str(taken.getsockname()[1])]) == 1
    assert "cannot listen on 127.0.0.1:" in capsys.readouterr().err


def _serve(tmp_path, *extra, viz: bool):
    env = {**os.environ, "FLEETPLAN_DB_PATH": str(tmp_path / "s.sqlite3"), "FLEETPLAN_VIZ": str(viz).lower()}
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", "0", "--workers", "1", "--scenario", "arena", *extra],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _banner_lines(proc, timeout=90.0) -> list[str]:
    """stdout lines up to and including the REST API's banner."""
    import threading

    lines: list[str] = []

    def read():
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("fleetplan: REST API on"):
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout=timeout)
    return lines


@pytest.mark.parametrize("viz", [False, True], ids=["api-only", "with-scene"])
def test_serve_runs_the_api_prints_its_url_and_stops_on_ctrl_c(tmp_path, viz):
    import signal

    import httpx

    proc = _serve(tmp_path, "--viz-port", "0", viz=viz)
    try:
        lines = _banner_lines(proc)
        assert lines and lines[-1].startswith("fleetplan: REST API on http://127.0.0.1:"), lines
        banner = lines[-1]
        assert "scenario 'arena'" in banner and "1 planning worker on local processes" in banner
        base = banner.split(" on ", 1)[1].split("/api", 1)[0]
        assert httpx.get(f"{base}/api/health", timeout=10).json()["status"] == "ok"
        body = {"map": {"rows": ["....."]}, "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [4.5, 0.5]}]}
        plan = httpx.post(f"{base}/api/plan", json={**body, "method": "independent"}, timeout=30)
        assert plan.status_code == 200 and plan.json()["status"] == "solved"
        home = httpx.get(f"{base}/", timeout=10, follow_redirects=False)
        assert home.status_code == 307
        if viz:
            scene = [ln for ln in lines if ln.startswith("fleetplan: 3D scene on ")]
            assert len(scene) == 1, lines
            url = scene[0].split(" on ", 1)[1].strip()
            assert home.headers["location"].rstrip("/") == url.rstrip("/")
            assert httpx.get(url, timeout=10).status_code == 200  # viser serves its page
        else:
            assert home.headers["location"].endswith("/docs")
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) in (0, 130)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_serve_exits_1_when_the_service_cannot_start(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FLEETPLAN_DB_PATH", str(tmp_path))  # a folder: SQLite cannot open it
    assert main(["serve", "--port", "0"]) == 1
    assert "the service did not start" in capsys.readouterr().err.strip().splitlines()[-1]


def test_the_listening_socket_gets_tcp_nodelay_connections():
    """asyncio sets TCP_NODELAY only on IPPROTO_TCP sockets; without it keep-alive answers wait ~40 ms."""
    import socket

    from app.api.serving import listen_socket

    with listen_socket("127.0.0.1", 0) as sock, socket.create_connection(sock.getsockname()) as peer:
        conn, _ = sock.accept()
        with conn:
            assert conn.proto == socket.IPPROTO_TCP and peer.proto == socket.IPPROTO_TCP


@pytest.mark.parametrize(
    "extra, words",
    [(["--seed", "-1"], "seed: must be an integer >= 0"), (["--out", "/proc/none/p.json"], "cannot write")],
)
def test_a_bad_seed_or_an_unwritable_output_is_bad_input(tmp_path, capsys, extra, words):
    s = _scenario(tmp_path, [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}])
    assert main(["plan", str(s), "--method", "independent", *extra]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_out_into_a_missing_folder_is_bad_input_and_creates_nothing(tmp_path, capsys):
    s = _scenario(tmp_path, [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}])
    out = tmp_path / "missing" / "plan.json"
    assert main(["plan", str(s), "--method", "independent", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"fleetplan: error: cannot write {out}: the folder {out.parent} does not exist"]
    assert not out.parent.exists()


def test_agents_zero_names_the_real_problem(capsys):
    argv = [
        "plan",
        "--map",
        str(SHARED / "random-32-32-10.map"),
        "--scen",
        str(SHARED / "random-32-32-10-random-1.scen"),
    ]
    assert main([*argv, "--agents", "0"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["fleetplan: error: --agents must be at least 1 (the first K agents of the .scen file), got 0"]


def test_coordination_over_its_robot_limit_exits_2_with_the_limit(tmp_path, capsys):
    robots = [{"id": f"r{i}", "start": [0.5 + i, 0.5], "goal": [0.5 + i, 2.5]} for i in range(12)]
    s = _scenario(tmp_path, robots, rows=("." * 12,) * 3)
    assert main(["plan", str(s), "--method", "coordination"]) == 2
    captured = capsys.readouterr()
    assert json.loads(captured.out)["status"] == "unsolved"
    assert captured.err.strip() == (
        "fleetplan: unsolved: not started: method 'coordination' takes at most 10 robots, the scenario has 12"
    )


def test_hill_climbing_knobs_from_the_command_line(tmp_path, capsys):
    argv = [
        "plan",
        "--map",
        str(SHARED / "random-32-32-10.map"),
        "--scen",
        str(SHARED / "random-32-32-10-random-1.scen"),
    ]
    argv += ["--agents", "64", "--method", "hill-climbing", "--diagnostics", "--time-limit", "30"]
    assert main([*argv, "--objective", "soc", "--max-cycles", "1", "--max-jumps", "3"]) == 0
    d = json.loads(capsys.readouterr().out)["diagnostics"]
    assert d["objective"] == "soc" and d["cycles"] == 1 and d["evaluations"] == 1 + 3
    assert main([*argv, "--max-jumps", "0"]) == 1
    assert "--max-jumps must be a positive integer, got 0" in capsys.readouterr().err


def test_methods_help_and_validate_import_no_compiled_planner(tmp_path):
    """The light commands never load numba (measured with python -X importtime in README)."""
    s = _scenario(tmp_path, [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}])
    plan = tmp_path / "p.json"
    assert main(["plan", str(s), "--method", "independent", "--out", str(plan)]) == 0
    code = (
        "import sys\nfrom app.cli import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
        "print('numba' in sys.modules, file=sys.stderr)"
    )
    for argv in (["methods"], ["validate", str(s), str(plan)], ["--help"], ["plan", "--help"]):
        proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT)
        assert proc.stderr.strip().splitlines()[-1] == "False", argv
