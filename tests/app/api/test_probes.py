"""The probe set of the hardening issue (14) against a real ``fleetplan serve`` in a subprocess (loopback, free
ports, a token, the scene on): lone surrogates in every text field of every body route on one keep-alive
connection; a foreign-origin websocket to the scene; a 200 MB body, declared or streamed, and five jobs with huge
names; an idle worker killed with SIGKILL; hill climbing on 128 agents with a 2 s limit; 200 concurrent clients;
a 1 x 1 048 576 map (the API's CPU, /api/health meanwhile); a 422's echo; the docs offline; and the server's
memory under the largest inputs, sent one at a time and 16 at once, and under 8 reads of a large plan.
``FLEETPLAN_PROBE_LOG=file`` collects the figures (README's reliability section quotes them).
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import psutil
import pytest

from .conftest import tiny, with_value

TOKEN = "probe-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
MB = 1024 * 1024
RSS_GROWTH_BOUND = 64 * MB  # what a refused 200 MB body may add to the server's resident memory
CLIENTS = 200
SCENE: dict[str, int] = {}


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
    """``fleetplan serve`` on 127.0.0.1 with a token, 2 workers and the scene; yields (base URL, process); the
    scene's port goes to ``SCENE["port"]``."""
    tmp = tmp_path_factory.mktemp("probe")
    env = {
        **os.environ,
        "FLEETPLAN_TOKEN": TOKEN,
        "FLEETPLAN_VIZ_PORT": "0",
        "FLEETPLAN_RECORDINGS_DIR": str(tmp / "recordings"),
        "FLEETPLAN_DB_PATH": str(tmp / "s.sqlite3"),
        "FLEETPLAN_WORKERS": "2",
        "FLEETPLAN_QUEUE_SIZE": "64",
        "FLEETPLAN_RETRY_AFTER_S": "1",
        "FLEETPLAN_MAX_SAVED_SCENARIOS": "30",
        "FLEETPLAN_MAX_SAVED_BYTES": str(4 * MB),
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
            scene = re.search(r"3D scene on http://127\.0\.0\.1:(\d+)", line)
            if scene:
                SCENE["port"] = int(scene.group(1))
            m = re.search(r"REST API on (http://127\.0\.0\.1:\d+)/api", line)
            url = m.group(1) if m else None
        assert url, "serve printed no banner"
        threading.Thread(target=proc.stdout.read, daemon=True).start()  # keep its pipe drained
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
    one_row = tiny(map={"rows": ["." * 1_048_576]})  # 1 MiB: a 1 x 1 048 576 map, within max_cells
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
        f"largest inputs (1 MiB map, 4 MB body over max_cells, 200 kB nesting): {sorted(set(codes))}; "
        f"server RSS peak {peak / MB:.0f} MiB"
    )
    assert peak < 1024 * MB


# ---------------------------------------------------------------------------------------------- issue 14, rows 1-2
SURROGATE = "\ud800"
_BASE = {
    "name": "n",
    "method": "independent",
    "map": {"rows": ["......", "......"]},
    "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}],
}


def _with(path: list, value) -> dict:
    return with_value(_BASE, path, value)


SURROGATE_BODIES = {
    "name": _with(["name"], SURROGATE),
    "method": _with(["method"], SURROGATE),
    "map.rows[0]": _with(["map", "rows", 0], SURROGATE + "....."),
    "robots[0].id": _with(["robots", 0, "id"], SURROGATE),
    "map.path": {**_BASE, "map": {"path": SURROGATE}},
    "map.heightmap": _with(["map", "heightmap"], SURROGATE),
    "seed (a string)": _with(["seed"], SURROGATE),
    "time_limit_s (a string)": _with(["time_limit_s"], SURROGATE),
    "an unknown key": {**_BASE, SURROGATE: 1},
    "a robot's unknown key": _with(["robots", 0, SURROGATE], 1),
    "weights' key": _with(["weights"], {SURROGATE: 1}),
    "options.objective": _with(["options"], {"objective": SURROGATE}),
    "robots[0].start[1]": _with(["robots", 0, "start"], [0.5, SURROGATE]),
    "hidden_obstacles": _with(["hidden_obstacles"], [[SURROGATE, 1]]),
    "name and id, paired and lone": {**_with(["robots", 0, "id"], "\udfff"), "name": "a\U0001f600" + SURROGATE},
}


def test_lone_surrogates_in_every_text_field_of_every_body_route_on_one_keep_alive_connection(server):
    """Issue 14 rows 1-2: a lone surrogate (sent as curl sends it, the escape \\ud800) is a 422 naming the field
    on every body route; nothing is kept (the job list and the saved scenarios answer); the same keep-alive
    connection carries the next request."""
    import http.client

    url, _ = server
    conn = http.client.HTTPConnection("127.0.0.1", _port(url), timeout=30)
    head = {**AUTH, "content-type": "application/json"}

    def ask(method: str, path: str, body: bytes | None = None) -> tuple[int, bytes]:
        conn.request(method, path, body=body, headers=head)
        r = conn.getresponse()
        return r.status, r.read()

    _, saved = ask("POST", "/api/scenarios", json.dumps(_BASE).encode())
    sid = json.loads(saved)["id"]
    routes = [
        ("POST", "/api/plan"),
        ("POST", "/api/plans"),
        ("POST", "/api/scenarios"),
        ("PUT", f"/api/scenarios/{sid}"),
    ]
    codes: dict[int, int] = {}
    for method, path in routes:
        for field, doc in SURROGATE_BODIES.items():
            body = json.dumps(doc).encode()  # ensure_ascii: the surrogate travels as the six bytes \ud800
            status, answer = ask(method, path, body)
            codes[status] = codes.get(status, 0) + 1
            assert status == 422, (method, path, field, status, answer[:200])
            assert json.loads(answer.decode("utf-8"))["detail"][0]["loc"][0] == "body", (field, answer[:200])
            assert ask("GET", "/api/health")[0] == 200  # the same connection, at once
    assert ask("GET", "/api/plans")[0] == 200 and ask("GET", "/api/scenarios")[0] == 200
    conn.close()
    n = sum(codes.values())
    record(f"surrogates: {n} bodies on 4 routes x {len(SURROGATE_BODIES)} fields, one keep-alive connection: {codes}")


# ---------------------------------------------------------------------------------------------- row 3
def test_a_foreign_origin_cannot_open_the_scenes_websocket(server):
    """Issue 14 row 3: a page of another site (Origin: http://evil.example) cannot drive the scene: its
    websocket handshake is refused before any GUI message is read; the scene's own page gets in with the token."""
    import websockets

    port = SCENE["port"]

    async def attempt(origin: str | None, path: str = "/") -> int | str:
        try:
            async with websockets.connect(
                f"ws://127.0.0.1:{port}{path}", origin=origin, subprotocols=["viser-v1.1.1"], open_timeout=20
            ):
                return "open"
        except websockets.exceptions.InvalidStatus as exc:
            return exc.response.status_code

    own = f"http://127.0.0.1:{port}"
    got = {
        "evil": asyncio.run(attempt("http://evil.example")),
        "evil with the token": asyncio.run(attempt("http://evil.example", f"/?token={TOKEN}")),
        "own without the token": asyncio.run(attempt(own)),
        "own with the token": asyncio.run(attempt(own, f"/?token={TOKEN}")),
    }
    assert got == {"evil": 403, "evil with the token": 403, "own without the token": 401, "own with the token": "open"}
    record(f"scene websocket: {got}")


# ---------------------------------------------------------------------------------------------- row 5
def test_five_jobs_with_huge_names_are_refused_and_keep_nothing(server):
    url, proc = server
    before = rss(proc.pid)
    big = [_send_big_body(url, 100 * MB, chunked=False) for _ in range(5)]
    body = json.dumps(tiny(name="x" * (4 * MB - 500))).encode()
    near = [
        httpx.post(f"{url}/api/plans", content=body, headers={**AUTH, "content-type": "application/json"}).status_code
        for _ in range(5)
    ]
    listing = httpx.get(f"{url}/api/plans", headers=AUTH)
    grown = rss(proc.pid) - before
    assert big == [413] * 5 and near == [422] * 5 and listing.status_code == 200
    assert grown < RSS_GROWTH_BOUND, grown
    record(f"5 jobs named with 100 MB: {big}; with 4 MiB: {near}; server RSS +{grown / MB:.0f} MiB")


# ---------------------------------------------------------------------------------------------- row 7
def test_hill_climbing_on_128_agents_with_a_2_s_limit_keeps_the_plan_found(server):
    """Issue 14 row 7: the job ends near its limit with a plan (the planner stops by itself, or, killed after
    the grace, the best plan it had reported is kept), never with a plan thrown away."""
    from planner import load_movingai_scenario, scenario_to_dict

    url, _ = server
    root = Path(__file__).resolve().parents[3] / "static_maps" / "movingai"
    s = load_movingai_scenario(root / "random-32-32-10.map", root / "random-32-32-10-random-1.scen", 128)
    doc = {**scenario_to_dict(s), "map": {"path": "movingai/random-32-32-10.map"}, "connectivity": s.connectivity}
    seen = []
    for seed in range(2):
        t0 = time.monotonic()
        body = {**doc, "method": "hill-climbing", "time_limit_s": 2.0, "seed": seed}
        r = httpx.post(f"{url}/api/plan?diagnostics=true", json=body, headers=AUTH, timeout=60)
        took = time.monotonic() - t0
        assert r.status_code == 200, r.text[:300]
        plan = r.json()
        kept = bool((plan.get("diagnostics") or {}).get("stopped_after_limit"))
        assert plan["status"] in ("solved", "timeout") and (plan["status"] == "solved" or not kept)
        seen.append(f"{plan['status']}{' (kept past the kill)' if kept else ''} in {took:.1f} s")
    record(f"hill climbing, 128 agents, time_limit_s 2, POST /api/plan: {'; '.join(seen)}")


# ---------------------------------------------------------------------------------------------- row 9
def test_a_1_x_1048576_map_costs_the_api_little_and_health_stays_fast(server):
    url, proc = server
    body = json.dumps(tiny(map={"rows": ["." * 1_048_576]})).encode()
    latencies: list[float] = []
    done = threading.Event()

    def poll() -> None:
        with httpx.Client(timeout=60) as c:
            while not done.is_set():
                t0 = time.monotonic()
                c.get(f"{url}/api/health")
                latencies.append(time.monotonic() - t0)
                time.sleep(0.05)

    cpu0 = sum(psutil.Process(proc.pid).cpu_times()[:2])
    poller = threading.Thread(target=poll)
    poller.start()
    try:
        time.sleep(0.2)
        r = httpx.post(
            f"{url}/api/plans", content=body, headers={**AUTH, "content-type": "application/json"}, timeout=60
        )
        time.sleep(0.2)
    finally:
        done.set()
        poller.join()
    cpu = sum(psutil.Process(proc.pid).cpu_times()[:2]) - cpu0
    assert r.status_code in (202, 429), r.text[:200]
    assert cpu < 3.0, cpu  # was 6.7-14 s before any planning started
    record(
        f"1 x 1 048 576 map: {r.status_code}; API-process CPU {cpu:.2f} s; /api/health meanwhile max "
        f"{max(latencies) * 1e3:.0f} ms ({len(latencies)} polls)"
    )


# ---------------------------------------------------------------------------------------------- rows 10-11
def test_a_422_echoes_no_megabyte(server):
    url, _ = server
    mb = "z" * MB
    sizes = []
    for doc in (
        tiny(seed=mb),
        tiny(time_limit_s=mb),
        tiny(robots=[{"id": "a", "start": [0.5, mb], "goal": [5.5, 0.5]}]),
        {**tiny(), mb: 1},
    ):
        r = httpx.post(f"{url}/api/plan", json=doc, headers=AUTH, timeout=60)
        assert r.status_code == 422 and len(r.content) < 2000, (r.status_code, len(r.content))
        sizes.append(len(r.content))
    record(f"1 MB strings in 4 echoed places: 422s of {sizes} bytes")


def test_the_docs_need_nothing_but_this_server(server):
    url, _ = server
    for page in ("/docs", "/redoc"):
        html = httpx.get(f"{url}{page}").text
        assert not re.findall(r"(?:src|href)=\"https?://", html), page
        assets = re.findall(r"(?:src|href)=\"(/[^\"]+)\"", html)
        assert assets and all(httpx.get(f"{url}{a}").status_code == 200 for a in assets), assets
    record("/docs, /redoc: every script and style from this server")


# ---------------------------------------------------------------------------------------------- memory
def test_a_huge_radius_is_a_quick_422_and_costs_no_memory(server):
    url, proc = server
    before = rss(proc.pid)
    t0 = time.monotonic()
    r = httpx.post(
        f"{url}/api/plan",
        json=tiny(robots=[{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5], "radius": 3000.0}]),
        headers=AUTH,
    )
    took = time.monotonic() - t0
    assert r.status_code == 422 and "inflated obstacle" in r.text
    assert took < 2.0 and rss(proc.pid) - before < RSS_GROWTH_BOUND
    record(f"a robot radius of 3 km on a 3 x 6 map: 422 in {took:.2f} s (was 1.5 GiB and 56 s at 1.5 km)")


def _peak_while(pid: int, work) -> tuple[int, object]:
    peak = [rss(pid)]
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], rss(pid))
            time.sleep(0.01)

    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        out = work()
    finally:
        done.set()
        sampler.join()
    return peak[0], out


def test_16_of_the_most_object_heavy_bodies_at_once_stay_under_1_gib(server):
    """Parsing multiplies a body ~40x: 16 concurrent 4 MiB bodies took the API process to 3.4 GiB. Bodies in
    flight now share a byte budget (the rest wait, then 429) and a million bad items is a few errors."""
    from concurrent.futures import ThreadPoolExecutor

    url, proc = server
    head = {**AUTH, "content-type": "application/json"}
    rows = 1024
    bodies = {
        "nested lists": b'{"map":{"rows":["......"]},"robots":[{"id":"a","start":[0.5,0.5],"goal":[5.5,0.5]}],'
        b'"weights":{"alpha":[' + b"[0]," * 1_000_000 + b"[0]]}}",
        "65 536 hidden obstacles": json.dumps(
            tiny(
                map={"rows": ["." * rows] * rows},
                hidden_obstacles=[[c + 0.5, r + 2.5] for r in range(64) for c in range(rows)],
            )
        ).encode(),
        "a million bad rows": json.dumps(tiny(map={"rows": [1] * 1_300_000})).encode(),
    }
    figures = []
    for name, body in bodies.items():
        assert len(body) <= 4 * MB, (name, len(body))

        def post_16(body: bytes = body) -> list[int]:
            with ThreadPoolExecutor(16) as pool:
                return list(
                    pool.map(
                        lambda _: httpx.post(f"{url}/api/plans", content=body, headers=head, timeout=120).status_code,
                        range(16),
                    )
                )

        peak, codes = _peak_while(proc.pid, post_16)
        assert set(codes) <= {202, 422, 429} and peak < 1024 * MB, (name, codes, peak / MB)
        figures.append(f"{name}: {sorted(set(codes))} peak {peak / MB:.0f} MiB")
    record("16 concurrent 4 MiB bodies: " + "; ".join(figures))


def test_8_reads_of_a_large_plan_at_once_cost_it_once(server):
    """A 1 x 300 000 corridor's plan has 300 000 samples: 8 concurrent GETs grew the API process by 600 MB and
    stalled /api/health 9 s; its answer is now written once, a chunk at a time."""
    from concurrent.futures import ThreadPoolExecutor

    url, proc = server
    n = 300_000
    doc = tiny(
        map={"rows": ["." * n]}, robots=[{"id": "a", "start": [0.5, 0.5], "goal": [n - 0.5, 0.5]}], time_limit_s=60
    )
    job = httpx.post(f"{url}/api/plans", json=doc, headers=AUTH, timeout=60).json()["id"]
    t0 = time.monotonic()
    while {j["id"]: j["status"] for j in httpx.get(f"{url}/api/plans", headers=AUTH).json()}[job] != "done":
        assert time.monotonic() - t0 < 120  # (the summaries: the plan itself is first read below)
        time.sleep(0.5)
    before = rss(proc.pid)

    def get(_: int) -> tuple[int, int]:
        r = httpx.get(f"{url}/api/plans/{job}", headers=AUTH, timeout=120)
        return r.status_code, len(r.content)

    def get_8() -> list[tuple[int, int]]:
        with ThreadPoolExecutor(8) as pool:
            return list(pool.map(get, range(8)))

    t0 = time.monotonic()
    peak, answers = _peak_while(proc.pid, get_8)
    took = time.monotonic() - t0
    assert len(set(answers)) == 1 and answers[0][0] == 200
    assert peak - before < 200 * MB, (peak - before) / MB
    record(
        f"8 concurrent GETs of a {n}-sample plan ({answers[0][1] / MB:.1f} MiB): {took:.1f} s, "
        f"server RSS +{(peak - before) / MB:.0f} MiB"
    )


# ---------------------------------------------------------------------------------------------- issue 22
ROOT = str(Path(__file__).resolve().parents[3])  # the installation: no answer may name it
GIB = 1024 * MB


def _clean_422(r: httpx.Response, field: list) -> None:
    """A 422 naming ``field`` (its loc after "body"), with no internal path and no traceback in its body."""
    assert r.status_code == 422, (r.status_code, r.text[:300])
    assert ROOT not in r.text and "Traceback" not in r.text and ".py" not in r.text, r.text[:300]
    locs = [d["loc"][1:] for d in r.json()["detail"]]
    assert any(loc[: len(field)] == field for loc in locs), (field, locs)


def _tiny2(**robot) -> dict:
    return tiny(
        robots=[
            {"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5], **robot},
            {"id": "b", "start": [5.5, 2.5], "goal": [0.5, 2.5]},
        ]
    )


EXTREME = {
    "speed 1e7 (250 bytes that asked 3.5 GB)": (_tiny2(speed=1e7), ["robots", 0, "speed"]),
    "speed 1e9 (a 500 MemoryError: 273 GiB)": (_tiny2(speed=1e9), ["robots", 0, "speed"]),
    "speed 1e-300, prioritized": ({**_tiny2(speed=1e-300), "method": "prioritized"}, ["robots", 0, "speed"]),
    "speed 1e-300, hill-climbing": ({**_tiny2(speed=1e-300), "method": "hill-climbing"}, ["robots", 0, "speed"]),
    "speed 1e-300, lns": ({**_tiny2(speed=1e-300), "method": "lns"}, ["robots", 0, "speed"]),
    "speed 1e-300, gamma 1e9": (
        {**_tiny2(speed=1e-300), "weights": {"gamma": [1e9, 1e9]}, "method": "prioritized"},
        ["robots", 0, "speed"],
    ),
    "speed 0.005 beside 1 m/s (200x)": (_tiny2(speed=0.005), ["robots", 0, "speed"]),
    "radius 5e-324": (_tiny2(radius=5e-324), ["robots", 0, "radius"]),
    "resolution 1e-300": (tiny(map={"rows": ["......"] * 3, "resolution": 1e-300}), ["map", "resolution"]),
    "time_limit_s 1e308": (tiny(time_limit_s=1e308), ["time_limit_s"]),
    "heightmap indoor.map (named the installation's path)": (
        tiny(map={"rows": ["." * 30] * 20, "heightmap": "indoor.map"}),
        ["map", "heightmap"],
    ),
}


def test_extreme_numbers_are_422s_naming_the_field_on_every_body_route(server):
    """Issue 22 rows 1, 3, 5: numbers a client sends are refused at the edge (planning and saving), so that no
    planner sees them; 0 answers >= 500, 0 bodies with internal paths or tracebacks."""
    url, proc = server
    saved = httpx.post(f"{url}/api/scenarios", json=tiny(), headers=AUTH).json()["id"]
    before = _tree_rss(proc.pid)
    codes = []
    for body, field in EXTREME.values():
        for method, path in (
            ("POST", "/api/plan"),
            ("POST", "/api/plans"),
            ("POST", "/api/scenarios"),
            ("PUT", f"/api/scenarios/{saved}"),
        ):
            r = httpx.request(method, f"{url}{path}", json=body, headers=AUTH, timeout=60)
            codes.append(r.status_code)
            _clean_422(r, field)
    grown = _tree_rss(proc.pid) - before
    httpx.delete(f"{url}/api/scenarios/{saved}", headers=AUTH)
    assert grown < 256 * MB, grown / MB
    record(f"extreme numbers: {len(codes)} requests on 4 routes, all 422 naming the field; RSS +{grown / MB:.0f} MiB")


def _events_probe_plan(url: str) -> str:
    job = httpx.post(f"{url}/api/plans", json=tiny(), headers=AUTH).json()["id"]
    t0 = time.monotonic()
    while httpx.get(f"{url}/api/plans/{job}", headers=AUTH).json()["status"] != "done":
        assert time.monotonic() - t0 < 60
        time.sleep(0.05)
    return job


def test_extreme_event_numbers_are_422s_naming_the_field(server):
    url, _ = server
    job = _events_probe_plan(url)
    block = {"kind": "block_cells", "cells": [[1, 2]]}
    probes = {
        "cells >= 2**63": ({"t": 1.0, "events": [{"kind": "block_cells", "cells": [[2**63, 0]]}]}, ["events", 0]),
        "cells 2**64 + 5": ({"t": 1.0, "events": [{"kind": "free_cells", "cells": [[0, 2**64 + 5]]}]}, ["events"]),
        "t 1e308": ({"t": 1e308, "events": [block]}, ["t"]),
        "delay 1e308": ({"t": 1.0, "events": [{"kind": "delay", "robot": "a", "duration": 1e308}]}, ["events", 0]),
        't "5"': ({"t": "5", "events": [block]}, ["t"]),
        "t true": ({"t": True, "events": [block]}, ["t"]),
        "add_robot speed 1e300": (
            {
                "t": 1.0,
                "events": [
                    {"kind": "add_robot", "robot": {"id": "z", "start": [0.5, 2.5], "goal": [5.5, 2.5], "speed": 1e300}}
                ],
            },
            ["events", 0, "robot", "speed"],
        ),
    }
    for body, field in probes.values():
        r = httpx.post(f"{url}/api/plans/{job}/events", json=body, headers=AUTH, timeout=60)
        _clean_422(r, field)
    # the plan is still repairable
    r = httpx.post(f"{url}/api/plans/{job}/events", json={"t": 1.0, "events": [block]}, headers=AUTH)
    assert r.status_code == 202, r.text
    record(f"extreme event numbers ({', '.join(probes)}): 422 naming the field; then a repair 202")


def _tree_rss(pid: int) -> int:
    """The resident memory of the service: the server and all its processes (workers, their helpers)."""
    root = psutil.Process(pid)
    total = 0
    for p in [root, *root.children(recursive=True)]:
        try:
            total += p.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total


def _ready(url: str, timeout: float = 180.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        h = httpx.get(f"{url}/api/health").json()
        if h["ready"] == h["workers"] and h["running"] == 0 and h["queued"] == 0:
            return
        time.sleep(0.2)
    raise AssertionError("the service did not become idle")


def _spread(n: int, side: int, slow: float | None = None) -> list[dict]:
    import numpy as np

    cells = np.random.default_rng(0).choice(side * side, size=2 * n, replace=False)
    out = []
    for i in range(n):
        (sr, sc), (gr, gc) = divmod(int(cells[2 * i]), side), divmod(int(cells[2 * i + 1]), side)
        r = {"id": f"r{i}", "start": [sc + 0.5, sr + 0.5], "goal": [gc + 0.5, gr + 0.5]}
        if slow is not None and i % 2:
            r["speed"] = slow
        out.append(r)
    return out


def _worst_bodies() -> dict[str, dict]:
    """The bodies under the 4 MiB cap that cost a worker most (found by trying: map cells x robots x the speed
    ratio, for every method and auto)."""
    n = 1_000_000
    big = {"rows": ["." * 1024] * 1024}
    return {
        "2 robots on 6 x 3, speed 1e7 (the issue's)": {**_tiny2(speed=1e7), "method": "auto"},
        "512 robots on 1024 x 1024, auto": {"map": big, "robots": _spread(512, 1024), "method": "auto"},
        "60 robots on 1024 x 1024, auto": {"map": big, "robots": _spread(60, 1024), "method": "auto"},
        "512 robots on 1024 x 1024, half at 1 % speed, prioritized": {
            "map": big,
            "robots": _spread(512, 1024, 0.01),
            "method": "prioritized",
        },
        "1 x 10^6 corridor, one robot at 1 % behind the other, auto": {
            "map": {"rows": ["." * n]},
            "robots": [
                {"id": "a", "start": [0.5, 0.5], "goal": [n - 0.5, 0.5]},
                {"id": "b", "start": [1.5, 0.5], "goal": [n - 1.5, 0.5], "speed": 0.01},
            ],
            "method": "auto",
        },
        "1 x 10^6 corridor, lacam": {
            "map": {"rows": ["." * n]},
            "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [n - 0.5, 0.5]}],
            "method": "lacam",
        },
    }


def test_no_body_under_the_cap_grows_the_service_by_a_gibibyte(server):
    """Issue 22 row 1 and the target: any request under the body cap grows the service (the server and all its
    processes) by less than 1 GiB. Today's code: the first body alone grew a worker to 3.5 GB (4.6 GB here)."""
    url, proc = server
    figures = []
    for name, body in _worst_bodies().items():
        body = {**body, "time_limit_s": 5.0}
        data = json.dumps(body).encode()
        assert len(data) <= 4 * MB, (name, len(data))
        _ready(url)
        before = _tree_rss(proc.pid)

        def post(data: bytes = data) -> httpx.Response:
            head = {**AUTH, "content-type": "application/json"}
            return httpx.post(f"{url}/api/plan", content=data, headers=head, timeout=120)

        peak, r = _peak_tree_while(proc.pid, post)
        grown = peak - before
        outcome = r.json().get("status") if r.status_code == 200 else r.status_code
        figures.append(f"{name}: {outcome}, +{grown / MB:.0f} MiB")
        assert r.status_code in (200, 422), (name, r.status_code, r.text[:300])
        assert ROOT not in r.text and "Traceback" not in r.text
        assert grown < GIB, f"{name}: the service grew by {grown / MB:.0f} MiB"
    record("worst bodies under the cap, service RSS growth (all processes): " + "; ".join(figures))


def _peak_tree_while(pid: int, work):
    peak = [_tree_rss(pid)]
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], _tree_rss(pid))
            time.sleep(0.02)

    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        out = work()
    finally:
        done.set()
        sampler.join()
    return peak[0], out


def test_a_host_the_server_was_not_started_for_is_refused(server):
    """Issue 22 row 4: without this, a page of another site could drive the API by DNS rebinding."""
    url, _ = server
    evil = {**AUTH, "Host": "evil.example"}
    before = len(httpx.get(f"{url}/api/plans", headers=AUTH).json())
    got = [
        httpx.post(f"{url}/api/plans", json=tiny(), headers=evil).status_code,
        httpx.get(f"{url}/api/plans", headers=evil).status_code,
        httpx.get(f"{url}/docs", headers={"Host": "evil.example:8000"}).status_code,
        httpx.get(f"{url}/api/health", headers={"Host": "evil.example"}).status_code,
    ]
    assert got == [400] * 4
    assert len(httpx.get(f"{url}/api/plans", headers=AUTH).json()) == before  # no job accepted
    assert httpx.get(f"{url}/api/health", headers={"Host": f"localhost:{_port(url)}"}).status_code == 200
    record(f"Host: evil.example on POST/GET /api/plans, /docs, /api/health: {got}; Host: localhost 200")


def test_saved_scenarios_have_a_count_and_a_size_budget(server):
    """Issue 22 row 5: 40 saves of 1 MiB grew the database by 39 MB in 2.5 s; now 413 past the bytes (4 MiB
    here), 429 past the count (30 here)."""
    url, _ = server
    mib = tiny(map={"rows": ["." * 1024] * 1000}, robots=[{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}])
    codes, ids = [], []
    for _ in range(8):
        r = httpx.post(f"{url}/api/scenarios", json=mib, headers=AUTH, timeout=60)
        codes.append(r.status_code)
        if r.status_code == 201:
            ids.append(r.json()["id"])
    assert codes.count(201) in (3, 4) and set(codes[codes.index(413) :]) == {413}, codes
    for sid in ids:
        httpx.delete(f"{url}/api/scenarios/{sid}", headers=AUTH)
    small = []
    have = len(httpx.get(f"{url}/api/scenarios", headers=AUTH).json())
    for _ in range(31 - have):
        small.append(httpx.post(f"{url}/api/scenarios", json=tiny(), headers=AUTH))
    assert [r.status_code for r in small[:-1]] == [201] * (30 - have) and small[-1].status_code == 429
    for r in small[:-1]:
        httpx.delete(f"{url}/api/scenarios/{r.json()['id']}", headers=AUTH)
    record(f"saved scenarios of 1 MiB: {codes}; small ones past 30: 429")


def test_the_openapi_schema_documents_the_401_and_the_bounds(server):
    url, _ = server
    schema = httpx.get(f"{url}/openapi.json").json()
    for path, ops in schema["paths"].items():
        for op in ops.values():
            if path.startswith("/api") and path != "/api/health":
                assert "401" in op["responses"], (path, op.get("operationId"))
    assert "401" not in schema["paths"]["/api/health"]["get"]["responses"]
    speed = schema["components"]["schemas"]["RobotIn"]["properties"]["speed"]
    assert speed["minimum"] == 1e-3 and speed["maximum"] == 1e3 and "100 times" in speed["description"]


def test_the_scenes_pages_say_nosniff_and_no_referrer(server):
    port = SCENE["port"]
    r = httpx.get(f"http://127.0.0.1:{port}/")
    assert r.status_code == 200
    assert r.headers["x-content-type-options"] == "nosniff" and r.headers["referrer-policy"] == "no-referrer"


def test_a_job_whose_worker_is_killed_runs_again_on_another(server):
    """Issue 22 row 7: a job whose worker was killed (SIGKILL, as the out-of-memory killer does) failed."""
    from planner import load_movingai_scenario, scenario_to_dict

    url, proc = server
    _ready(url)
    root = Path(__file__).resolve().parents[3] / "static_maps" / "movingai"
    s = load_movingai_scenario(root / "random-32-32-10.map", root / "random-32-32-10-random-1.scen", 128)
    doc = {**scenario_to_dict(s), "map": {"path": "movingai/random-32-32-10.map"}, "connectivity": s.connectivity}
    job = httpx.post(f"{url}/api/plans", json={**doc, "method": "hill-climbing", "time_limit_s": 6.0}, headers=AUTH)
    job = job.json()["id"]
    t0 = time.monotonic()
    while httpx.get(f"{url}/api/plans/{job}", headers=AUTH).json()["status"] != "running":
        assert time.monotonic() - t0 < 30
        time.sleep(0.05)
    time.sleep(1.0)
    workers = _workers(proc.pid)
    for w in workers:
        w.cpu_percent()
    time.sleep(0.5)
    busy = max(workers, key=lambda w: w.cpu_percent())
    busy.send_signal(signal.SIGKILL)
    t0 = time.monotonic()
    while (view := httpx.get(f"{url}/api/plans/{job}", headers=AUTH).json())["status"] not in ("done", "failed"):
        assert time.monotonic() - t0 < 120
        time.sleep(0.1)
    assert view["status"] == "done" and view["retries"] == 1 and view["plan"]["status"] in ("solved", "timeout")
    record(
        f"SIGKILL of the worker running a job: the job ran again ({view['retries']} retry): {view['plan']['status']}"
    )
