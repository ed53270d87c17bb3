"""Issue 22's command-line probes, run as a user would (a subprocess): each is exit 1 with one line on stderr,
no traceback and no path of the installation; and ``serve --debug`` writes no token into its logs."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

ROOT = str(Path(__file__).resolve().parents[2])


def _scenario(tmp_path: Path, **robot) -> Path:
    doc = {
        "map": {"rows": ["......", "......", "......"]},
        "robots": [
            {"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5], **robot},
            {"id": "b", "start": [5.5, 2.5], "goal": [0.5, 2.5]},
        ],
        "method": "lns",
    }
    path = tmp_path / f"s{len(list(tmp_path.iterdir()))}.json"
    path.write_text(json.dumps(doc))
    return path


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=300, cwd="/"
    )


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("plan", "{deep}"), "nested too deep"),  # was exit 3 "internal error: RecursionError"
        (("validate", "{ok}", "{deep}"), "nested too deep"),
        (("plan", "{fast}"), "robots[0].speed"),  # was exit 3, 12 lines and internal paths
        (("plan", "{ok}", "--time-limit", "inf"), "--time-limit"),  # lns and auto never returned
        (("plan", "{ok}", "--time-limit", "nan"), "--time-limit"),
        (("plan", "{ok}", "--time-limit", "1e6"), "at most 86400"),
        (("simulate", "{ok}", "--random-tasks", "3", "--duration", "1e308"), "--duration"),  # unbounded
        (("simulate", "{ok}", "--time-limit", "inf"), "--time-limit"),
    ],
)
def test_each_probe_is_exit_1_with_one_clean_line(tmp_path, args, says):
    files = {
        "deep": tmp_path / "deep.json",
        "ok": _scenario(tmp_path),
        "fast": _scenario(tmp_path, speed=1e300),
    }
    files["deep"].write_text("[" * 100_000 + "]" * 100_000)
    out = _run(*(a.format(**{k: str(v) for k, v in files.items()}) for a in args))
    assert out.returncode == 1, (out.returncode, out.stderr[-500:])
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], out.stderr[-500:]
    assert "Traceback" not in out.stderr and ROOT not in out.stderr.replace(str(tmp_path), "")


TOKEN = "debug-token-0123456789abc"


def test_serve_debug_writes_no_token_into_its_logs(tmp_path):
    """Issue 22 row 5: ``--debug`` logged the token (the access line, the scene's websocket request line, its
    cookie). Every request here carries it, right or as a guess; the log must hold neither."""
    import websockets.sync.client

    env = {
        **os.environ,
        "FLEETPLAN_TOKEN": TOKEN,
        "FLEETPLAN_VIZ_PORT": "0",
        "FLEETPLAN_WORKERS": "1",
        "FLEETPLAN_DB_PATH": str(tmp_path / "s.sqlite3"),
        "FLEETPLAN_RECORDINGS_DIR": str(tmp_path / "rec"),
    }
    cmd = [sys.executable, "-m", "app.cli", "--debug", "serve", "--host", "127.0.0.1", "--port", "0"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log: list[str] = []
    try:
        url = scene = None
        t0 = time.monotonic()
        while url is None and time.monotonic() - t0 < 180:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                raise AssertionError(f"serve exited: {''.join(log)[-2000:]}")
            log.append(line)
            if m := re.search(r"3D scene on http://127\.0\.0\.1:(\d+)", line):
                scene = int(m.group(1))
            if m := re.search(r"REST API on (http://127\.0\.0\.1:\d+)/api", line):
                url = m.group(1)
        assert url and scene
        reader = threading.Thread(target=lambda: log.extend(iter(proc.stdout.readline, "")), daemon=True)
        reader.start()
        bearer = {"Authorization": f"Bearer {TOKEN}"}
        assert httpx.get(f"{url}/api/plans", headers=bearer).status_code == 200
        assert httpx.get(f"{url}/api/plans", headers={"Authorization": "Bearer a-wrong-guess-123456"}).status_code
        httpx.get(f"{url}/?token={TOKEN}", follow_redirects=False)
        httpx.get(f"http://127.0.0.1:{scene}/?token={TOKEN}")
        with websockets.sync.client.connect(
            f"ws://127.0.0.1:{scene}/?token={TOKEN}",
            subprotocols=["viser-v1.1.1"],
            additional_headers={"Cookie": f"fleetplan_token={TOKEN}"},
            open_timeout=30,
        ):
            time.sleep(0.5)
        time.sleep(1.0)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
    text = "".join(log)
    assert "GET /api/plans" in text and "token=[redacted]" in text, text[-3000:]  # the lines are there...
    assert TOKEN not in text and "a-wrong-guess-123456" not in text  # ...without the secrets
