"""The probe set of the hardening issue against a real ``fleetplan serve`` in a subprocess (loopback, a free
port, a token): an unauthenticated request is a 401; a 200 MB body, declared or streamed, is a 413 and the
server's memory does not grow; an idle worker killed with SIGKILL does not fail the next ``POST /api/plan``;
200 concurrent clients each get their job's plan with no 404 and no 5xx.
"""

from __future__ import annotations

import asyncio
import os
import re
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil
import pytest

from .conftest import tiny

TOKEN = "probe-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
MB = 1024 * 1024
RSS_GROWTH_BOUND = 64 * MB  # what a refused 200 MB body may add to the server's resident memory
CLIENTS = 200


def rss(pid: int) -> int:
    return psutil.Process(pid).memory_info().rss


def record(line: str) -> None:
    """Append a measured figure to ``$FLEETPLAN_PROBE_LOG`` (README's reliability section quotes them)."""
    path = os.environ.get("FLEETPLAN_PROBE_LOG")
    if path:
        with Path(path).open("a") as f:
            f.write(line + "\n")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """``fleetplan serve`` on 127.0.0.1 with a token, 2 workers, no scene; yields (base URL, process)."""
    tmp = tmp_path_factory.mktemp("probe")
    env = {
        **os.environ,
        "FLEETPLAN_TOKEN": TOKEN,
        "FLEETPLAN_VIZ": "false",
        "FLEETPLAN_DB_PATH": str(tmp / "s.sqlite3"),
        "FLEETPLAN_WORKERS": "2",
        "FLEETPLAN_QUEUE_SIZE": "64",
        "FLEETPLAN_RETRY_AFTER_S": "1",
    }
    cmd = [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", "0"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url = None
        t0 = time.monotonic()
        while url is None and time.monotonic() - t0 < 120:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                raise AssertionError(f"serve exited with {proc.returncode}")
            m = re.search(r"REST API on (http://127\.0\.0\.1:\d+)/api", line)
            url = m.group(1) if m else None
        assert url, "serve printed no banner"
        t0 = time.monotonic()
        while time.monotonic() - t0 < 300:
            h = httpx.get(f"{url}/api/health").json()
            if h["ready"] == h["workers"]:
                break
            time.sleep(0.2)
        else:
            raise AssertionError("the workers did not warm up")
        yield url, proc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def _port(url: str) -> int:
    return int(url.rsplit(":", 1)[1])


def _send_big_body(url: str, total: int, *, chunked: bool) -> int:
    """POST ``total`` bytes of JSON-ish filler to /api/plans, 1 MiB at a time, stopping as soon as the server
    answers; the status code."""
    head = f"POST /api/plans HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {TOKEN}\r\n"
    head += "Content-Type: application/json\r\n"
    head += "Transfer-Encoding: chunked\r\n\r\n" if chunked else f"Content-Length: {total}\r\n\r\n"
    chunk = b'{"name":"' + b"x" * (MB - 9)
    with socket.create_connection(("127.0.0.1", _port(url)), timeout=30) as sock:
        sock.sendall(head.encode())
        answer = b""
        for _ in range(total // MB):
            readable, _, _ = select.select([sock], [], [], 0)
            if readable:
                break
            data = b"%x\r\n%s\r\n" % (len(chunk), chunk) if chunked else chunk
            try:
                sock.sendall(data)
            except (BrokenPipeError, ConnectionResetError):
                break
        sock.settimeout(30)
        try:
            while b"\r\n" not in answer:
                got = sock.recv(65536)
                if not got:
                    break
                answer += got
        except ConnectionResetError:
            pass
    m = re.match(rb"HTTP/1\.1 (\d{3})", answer)
    assert m, f"no HTTP answer: {answer[:200]!r}"
    return int(m.group(1))


def test_an_unauthenticated_request_is_a_401(server):
    url, _ = server
    assert httpx.get(f"{url}/api/plans").status_code == 401
    assert httpx.post(f"{url}/api/plan", json=tiny()).status_code == 401
    assert httpx.get(f"{url}/api/plans", headers=AUTH).status_code == 200
    record("unauthenticated GET /api/plans and POST /api/plan: 401, 401")


@pytest.mark.parametrize("chunked", [False, True], ids=["content-length", "chunked"])
def test_a_200_mb_body_is_a_413_and_the_server_does_not_grow(server, chunked):
    url, proc = server
    before = rss(proc.pid)
    t0 = time.monotonic()
    assert _send_big_body(url, 200 * MB, chunked=chunked) == 413
    after = rss(proc.pid)
    grown = after - before
    record(
        f"200 MB body ({'chunked' if chunked else 'content-length'}): 413 after {time.monotonic() - t0:.2f} s; "
        f"server RSS {before / MB:.0f} -> {after / MB:.0f} MiB"
    )
    assert grown < RSS_GROWTH_BOUND, f"the server grew by {grown / MB:.0f} MiB"
    assert httpx.get(f"{url}/api/health").status_code == 200


def _workers(pid: int) -> list[psutil.Process]:
    return [
        c
        for c in psutil.Process(pid).children()
        if "spawn_main" in " ".join(c.cmdline()) and "resource_tracker" not in " ".join(c.cmdline())
    ]


def _wait_dead(proc: psutil.Process, timeout: float = 10.0) -> None:
    """Until ``proc`` is gone or a zombie (its parent, the server, reaps it when it next looks)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            if proc.status() == psutil.STATUS_ZOMBIE:
                return
        except psutil.NoSuchProcess:
            return
        time.sleep(0.02)
    raise AssertionError(f"worker {proc.pid} did not die")


def test_killing_an_idle_worker_does_not_fail_the_next_plan(server):
    url, proc = server
    for _ in range(3):
        workers = _workers(proc.pid)
        assert len(workers) == 2
        victim = workers[0]
        victim.send_signal(signal.SIGKILL)
        _wait_dead(victim)
        r = httpx.post(f"{url}/api/plan", json=tiny(), headers=AUTH, timeout=60)
        assert r.status_code == 200, r.text
        assert r.json()["status"] == "solved"
        record(f"SIGKILL of idle worker {victim.pid}, then POST /api/plan: {r.status_code} {r.json()['status']}")
        t0 = time.monotonic()  # the replacement warms up before the next round
        while httpx.get(f"{url}/api/health").json()["ready"] < 2 and time.monotonic() - t0 < 120:
            time.sleep(0.2)


async def _client(http: httpx.AsyncClient, url: str, k: int, tally: dict) -> None:
    """One client: submit a job (waiting out 429s), then poll it until it is final."""
    body = tiny(name=f"client-{k}")
    job = None
    for _ in range(600):
        r = await http.post(f"{url}/api/plans", json=body)
        tally["codes"].append(r.status_code)
        if r.status_code == 202:
            job = r.json()["id"]
            break
        await asyncio.sleep(0.1 + 0.001 * k)
    assert job is not None, f"client {k} never got its job accepted"
    for _ in range(1200):
        r = await http.get(f"{url}/api/plans/{job}")
        tally["codes"].append(r.status_code)
        if r.status_code == 200 and r.json()["status"] in ("done", "failed", "cancelled"):
            tally["final"][job] = r.json()
            return
        if r.status_code != 200:
            return
        await asyncio.sleep(0.05)


def test_200_concurrent_clients_lose_no_job(server):
    url, _ = server
    tally: dict = {"codes": [], "final": {}}

    async def run():
        # idle connections are closed by the client before uvicorn's 5 s keep-alive timeout closes them under it
        limits = httpx.Limits(max_connections=CLIENTS, max_keepalive_connections=CLIENTS, keepalive_expiry=2.0)
        async with httpx.AsyncClient(headers=AUTH, limits=limits, timeout=60) as http:
            await asyncio.gather(*(_client(http, url, k, tally) for k in range(CLIENTS)))

    asyncio.run(run())
    codes = tally["codes"]
    assert sum(c >= 500 for c in codes) == 0
    assert codes.count(404) == 0
    assert len(tally["final"]) == CLIENTS
    assert {v["status"] for v in tally["final"].values()} == {"done"}
    assert {v["plan"]["status"] for v in tally["final"].values()} == {"solved"}
    record(
        f"{CLIENTS} concurrent clients: {len(tally['final'])} jobs done, {len(codes)} requests, "
        f"{sum(c >= 500 for c in codes)} 5xx, {codes.count(404)} 404, {codes.count(429)} 429 (retried)"
    )


def test_the_servers_memory_stays_bounded_under_the_largest_inputs(server):
    url, proc = server
    one_row = tiny(map={"rows": ["." * 1_000_000]})  # 1 MB: a 1 x 1e6 map, within max_cells
    too_big = tiny(map={"rows": ["." * 1000] * 4000})  # 4 MB: over max_cells
    nested = b"[" * 100_000 + b"]" * 100_000  # nested too deep for the JSON parser
    peak = rss(proc.pid)
    codes = []
    for _ in range(3):
        codes.append(httpx.post(f"{url}/api/plans", json=one_row, headers=AUTH, timeout=60).status_code)
        codes.append(httpx.post(f"{url}/api/plans", json=too_big, headers=AUTH, timeout=60).status_code)
        r = httpx.post(f"{url}/api/plan", content=nested, headers={**AUTH, "content-type": "application/json"})
        codes.append(r.status_code)
        peak = max(peak, rss(proc.pid))
    assert set(codes) <= {202, 422, 429}, codes
    record(
        f"largest inputs (1 MB map, 4 MB body over max_cells, 200 kB nesting): {sorted(set(codes))}; "
        f"server RSS peak {peak / MB:.0f} MiB"
    )
    assert peak < 1024 * MB
