"""The ``fleetplan`` command line (../shared/interfaces.md, "Command line").

Exit status: 0 solved / valid; 1 bad input or an invalid plan (one line on stderr); 2 infeasible, unsolved
or timeout (the reason on stderr); 3 an internal error (a bug: one line on stderr, the traceback with
``--debug``).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from . import bench  # light: it imports the planners only when a benchmark runs

EXIT_OK, EXIT_INPUT, EXIT_UNSOLVED, EXIT_INTERNAL = 0, 1, 2, 3


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 1 (bad input)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INPUT, f"fleetplan: error: {message} (see fleetplan {self.prog.split()[-1]} --help)\n")


def _build_parser(method_names: Sequence[str]) -> argparse.ArgumentParser:
    ap = _Parser(prog="fleetplan", description="Multi-robot motion planning (Guo & Parker, extended).")
    ap.add_argument("--debug", action="store_true", help="log details and show tracebacks of internal errors")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("plan", help="plan a scenario and write the plan JSON")
    p.add_argument("scenario", nargs="?", help="scenario JSON file")
    p.add_argument("--map", help="MovingAI .map file (with --scen and --agents)")
    p.add_argument("--scen", help="MovingAI .scen file")
    p.add_argument("--agents", type=int, help="use the first K agents of the .scen file")
    p.add_argument("--method", choices=list(method_names), help="planning method (default: the scenario's)")
    p.add_argument("--time-limit", type=float, help="seconds (default: the scenario's)")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    p.add_argument("--connectivity", type=int, choices=(4, 8), help="4: MAPF mode; 8: the disc model")
    p.add_argument("--out", help="write the plan JSON here and print a summary instead")
    p.add_argument("--diagnostics", action="store_true", help="include the planner's diagnostics in the JSON")
    p.add_argument("--objective", choices=("gamma", "soc"), help="what hill climbing and auto compare plans by")
    p.add_argument("--max-cycles", type=int, help="hill climbing: cycles (first order, then random restarts)")
    p.add_argument("--max-jumps", type=int, help="hill climbing: neighbours evaluated per cycle")

    v = sub.add_parser("validate", help="check a plan against a scenario in continuous time")
    v.add_argument("scenario")
    v.add_argument("plan")
    v.set_defaults(func=_cmd_validate)
    p.set_defaults(func=_cmd_plan)

    sim = sub.add_parser(
        "simulate",
        help="execute a scenario against its true map (hidden obstacles), repairing at each discovery",
        description="Plans the scenario on the map the robots know, then executes it in simulated time: robots "
        "sense hidden obstacles within sensor_range and each discovery triggers a plan repair. With --tasks or "
        "--random-tasks (lifelong mode) each robot takes the next task when it arrives, for --duration seconds.",
    )
    sim.add_argument("scenario", help="scenario JSON file")
    sim.add_argument("--method", choices=list(method_names), help="planning method (default: the scenario's)")
    sim.add_argument("--time-limit", type=float, help="seconds for the first plan and each repair")
    sim.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    sim.add_argument("--out", help="write RUN.json here and print a summary instead")
    sim.add_argument("--tasks", help='lifelong: a JSON file {"tasks": [[x, y], ...]} (or a bare list)')
    sim.add_argument("--random-tasks", type=int, metavar="N", help="lifelong: N random tasks (seeded)")
    sim.add_argument("--duration", type=float, help="lifelong: simulated seconds (default 600)")
    sim.set_defaults(func=_cmd_simulate)

    b = sub.add_parser("bench", help="compare methods on maps x robot counts x seeds (CSV, table, plots)")
    bench.add_arguments(b, method_names)
    b.set_defaults(func=lambda args: bench.run(args, method_names))

    m = sub.add_parser("methods", help="list the planning methods, one a line")
    m.set_defaults(func=lambda args: _cmd_methods(method_names))

    s = sub.add_parser(
        "serve",
        help="run the REST API (and the 3D scene); settings also from FLEETPLAN_* variables",
        description="Serve the REST API under /api (OpenAPI at /docs) and the viser 3D scene. Flags override "
        "the FLEETPLAN_* environment variables (see app/settings.py).",
    )
    s.add_argument("--host", help="interface to bind (default 127.0.0.1)")
    s.add_argument("--port", type=int, help="REST API port (default 8000; 0 picks a free one)")
    s.add_argument("--viz-port", type=int, help="3D scene port (default 8080)")
    s.add_argument("--scenario", help="shipped scenario the scene opens with (default crossing)")
    s.add_argument("--workers", type=int, help="planning jobs run at once (worker processes or Dask slots)")
    s.add_argument("--dask-scheduler", metavar="ADDRESS", help="run jobs on a Dask cluster, e.g. tcp://host:8786")
    s.set_defaults(func=_cmd_serve)
    return ap


def _load_scenario(args: argparse.Namespace):
    from planner import load_movingai_scenario, load_scenario

    if args.map or args.scen:
        if args.scenario:
            raise _Usage("give a scenario file or --map/--scen/--agents, not both")
        if not (args.map and args.scen and args.agents is not None):
            raise _Usage("--map, --scen and --agents go together")
        if args.agents < 1:
            raise _Usage(f"--agents must be at least 1 (the first K agents of the .scen file), got {args.agents}")
        scenario = load_movingai_scenario(args.map, args.scen, args.agents)
    elif args.scenario:
        scenario = load_scenario(args.scenario)
    else:
        raise _Usage("give a scenario file, or --map FILE.map --scen FILE.scen --agents K")
    changes = {}
    if args.connectivity is not None:
        changes["connectivity"] = args.connectivity
    knobs = {"objective": args.objective, "max_cycles": args.max_cycles, "max_jumps": args.max_jumps}
    if any(v is not None for v in knobs.values()):
        for flag in ("max_cycles", "max_jumps"):
            if knobs[flag] is not None and knobs[flag] < 1:
                raise _Usage(f"--{flag.replace('_', '-')} must be a positive integer, got {knobs[flag]}")
        changes["options"] = scenario.options.merged(**knobs)
    return scenario.replace(**changes) if changes else scenario


class _Usage(Exception):
    pass


def _cmd_plan(args: argparse.Namespace) -> int:
    from planner import solve
    from planner.warmup import warm_up

    _check_out(args.out)
    scenario = _load_scenario(args)
    _check_seconds(args.time_limit, "--time-limit", _limits().MAX_TIME_LIMIT_S)
    warm_up(methods=[args.method or scenario.method])  # before the clock: the limit measures planning, not loading
    result = solve(scenario, method=args.method, time_limit_s=args.time_limit, seed=args.seed)
    doc = json.dumps(result.to_dict(diagnostics=args.diagnostics), indent=None if args.out is None else 2)
    if args.out:
        _write(args.out, doc)
        print(_summary(scenario, result, args.out))
    else:
        print(doc)
    if not result.solved:
        print(f"fleetplan: {result.status.value}: {result.reason}", file=sys.stderr)
        return EXIT_UNSOLVED
    return EXIT_OK


def _cmd_simulate(args: argparse.Namespace) -> int:
    from planner import InputError, load_scenario
    from planner.simulate import random_tasks, simulate, simulate_lifelong

    _check_out(args.out)
    scenario = load_scenario(args.scenario)
    _check_seconds(args.time_limit, "--time-limit", _limits().MAX_TIME_LIMIT_S)
    if args.seed is not None and args.seed < 0:
        raise _Usage(f"--seed must be >= 0, got {args.seed}")
    if args.tasks and args.random_tasks is not None:
        raise _Usage("give --tasks or --random-tasks, not both")
    if args.duration is not None and not (args.tasks or args.random_tasks is not None):
        raise _Usage("--duration goes with --tasks or --random-tasks (lifelong mode)")
    opts = {"method": args.method, "time_limit_s": args.time_limit, "seed": args.seed}
    if args.tasks or args.random_tasks is not None:
        duration = 600.0 if args.duration is None else args.duration
        _check_seconds(duration, "--duration", _limits().MAX_SIM_DURATION_S)
        if args.tasks:
            tasks = _read_tasks(args.tasks, InputError)
        else:
            tasks = random_tasks(scenario, args.random_tasks, scenario.seed if args.seed is None else args.seed)
        run = simulate_lifelong(scenario, tasks, duration_s=duration, **opts)
    else:
        run = simulate(scenario, **opts)
    doc = json.dumps(run.to_dict(), indent=None if args.out is None else 2)
    if args.out:
        _write(args.out, doc)
        print(_run_summary(scenario, run, args.out))
    else:
        print(doc)
    if run.status.value != "solved":
        print(f"fleetplan: {run.status.value}: {run.reason}", file=sys.stderr)
        return EXIT_UNSOLVED
    return EXIT_OK


def _limits():
    from planner import limits

    return limits


def _check_seconds(value: float | None, flag: str, most: float) -> None:
    """A number of seconds given on the command line: positive, finite and at most ``most`` (planner/limits.py)."""
    if value is not None and not 0 < value <= most:
        raise _Usage(f"{flag} must be a positive number of seconds, at most {most:g}, got {value:g}")


def _read_tasks(path: str, error: type) -> list:
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise error(f"cannot read tasks {path}: {exc.strerror or exc}", field="tasks") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise error(f"{path} is not valid JSON: {exc.__class__.__name__}", field="tasks") from None
    tasks = data.get("tasks") if isinstance(data, dict) else data
    if not isinstance(tasks, list) or not tasks:
        raise error('must be a non-empty list of [x, y] points (or {"tasks": [...]})', field="tasks")
    return tasks


def _check_out(out: str | None) -> None:
    """``--out`` must name a file in an existing folder (checked before any work; no folder is created)."""
    if out and not Path(out).parent.is_dir():
        raise _Usage(f"cannot write {out}: the folder {Path(out).parent} does not exist")


def _write(out: str, doc: str) -> None:
    try:
        Path(out).write_text(doc + "\n")
    except OSError as exc:
        raise _Usage(f"cannot write {out}: {exc.strerror or exc}") from None


def _run_summary(scenario, run, out: str) -> str:
    lines = [f"scenario {scenario.name!r}: {scenario.n_robots} robots: {run.status.value}, {run.replans} repairs"]
    if run.repair_times_s:
        lines.append(f"  repair planning: max {max(run.repair_times_s) * 1e3:.0f} ms")
    if run.tasks_completed is not None:
        lines.append(
            f"  lifelong: {run.tasks_completed} tasks in {run.duration_s:g} s: "
            f"{run.throughput_per_min or 0.0:.1f} tasks per minute"
        )
    lines.append(f"run written to {out}")
    return "\n".join(lines)


def _summary(scenario, result, out: str) -> str:
    lines = [f"scenario {scenario.name!r}: {scenario.n_robots} robots, method {result.method}: {result.status.value}"]
    if result.metrics:
        m = result.metrics
        lines.append(
            f"  Γ {m.performance_index:.2f}  makespan {m.makespan:.2f} s  sum of costs {m.sum_of_costs:.2f} s  "
            f"idle {m.total_idle_time:.2f} s  planning {m.planning_time_s * 1e3:.0f} ms"
        )
        for t in result.trajectories:
            lines.append(f"  {t.robot_id:>8}: arrives {t.arrival_time:7.2f} s, idle {t.idle_time:6.2f} s")
    lines.append(f"plan written to {out}")
    return "\n".join(lines)


def _cmd_validate(args: argparse.Namespace) -> int:
    from planner import InputError, PlanResult, PlanViolation, Status, load_scenario, validate_plan

    scenario = load_scenario(args.scenario)
    try:
        data = json.loads(Path(args.plan).read_text())
    except OSError as exc:
        raise InputError(f"cannot read plan {args.plan}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        why = "nested too deep" if isinstance(exc, RecursionError) else exc
        raise InputError(f"{args.plan} is not valid JSON: {why}") from None
    plan = PlanResult.from_dict(data)
    if plan.status is not Status.SOLVED:
        print(f"fleetplan: invalid: the plan's status is {plan.status.value!r}, not 'solved'", file=sys.stderr)
        return EXIT_INPUT
    try:
        validate_plan(scenario, plan)
    except PlanViolation as exc:
        print(f"fleetplan: invalid: {exc}", file=sys.stderr)
        return EXIT_INPUT
    print(f"valid: {len(plan.trajectories)} robots, safe and complete")
    return EXIT_OK


def _scene_factory(settings):
    """The visualiser's scene factory for ``serve`` (``app.viz.start_scene``), or None with ``FLEETPLAN_VIZ=false``."""
    if not settings.viz:
        return None
    from .viz import start_scene  # viser is imported only when a scene is wanted

    return start_scene


def _announcing(factory):
    """``factory`` that prints the scene's URL once the scene is up."""

    def announced_scene(service, settings_):
        scene = factory(service, settings_)
        where = f"{scene.url}/?token=<FLEETPLAN_TOKEN>" if settings_.token is not None else scene.url
        print(f"fleetplan: 3D scene on {where}", flush=True)
        return scene

    return announced_scene


def _serve_settings(args: argparse.Namespace):
    from pydantic import ValidationError

    from .settings import Settings

    flags = {
        "host": args.host,
        "port": args.port,
        "viz_port": args.viz_port,
        "default_scenario": args.scenario,
        "workers": args.workers,
        "dask_scheduler": args.dask_scheduler,
    }
    try:
        return Settings(**{k: v for k, v in flags.items() if v is not None})
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"]) or "settings"
        raise _Usage(f"{where}: {err['msg']}") from None


def _listen(host: str, port: int):
    from .api.serving import listen_socket

    try:
        return listen_socket(host, port)
    except OSError as exc:
        raise _Usage(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None


def _banner(settings, port: int) -> str:
    host = f"[{settings.host}]" if ":" in settings.host else settings.host
    n = settings.workers
    where = f"a Dask cluster at {settings.dask_scheduler}" if settings.dask_scheduler else "local processes"
    auth = "; requests need Authorization: Bearer <FLEETPLAN_TOKEN>" if settings.token is not None else ""
    return (
        f"fleetplan: REST API on http://{host}:{port}/api (docs: http://{host}:{port}/docs){auth}; "
        f"scenario {settings.default_scenario!r}; {n} planning worker{'s' if n != 1 else ''} on {where}"
    )


def _cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from .api import create_app
    from .catalog import MapCatalog, catalog_dirs

    settings = _serve_settings(args)
    exposed = settings.exposure_error()
    if exposed is not None:
        raise _Usage(exposed)
    if settings.dask_scheduler and importlib.util.find_spec("distributed") is None:
        raise _Usage("--dask-scheduler needs Dask: pip install 'fleetplan[dask]'")
    scenarios = MapCatalog(catalog_dirs(settings.map_dirs)).scenario_names()
    if settings.default_scenario not in scenarios:
        raise _Usage(f"unknown scenario {settings.default_scenario!r}; shipped: {', '.join(scenarios)}")
    sock = _listen(settings.host, settings.port)
    banner = _banner(settings, sock.getsockname()[1])
    factory = _scene_factory(settings)

    class Server(uvicorn.Server):
        async def startup(self, sockets=None) -> None:
            await super().startup(sockets)
            if self.started:  # the URL is printed once it answers
                print(banner, flush=True)

    app = create_app(settings, scene_factory=_announcing(factory) if factory is not None else None)
    server = Server(uvicorn.Config(app, log_level="info" if args.debug else "warning", lifespan="on"))
    from .auth import install_token_redaction  # after uvicorn set up its loggers: no token in any log line

    install_token_redaction(settings.token_value())
    try:
        server.run(sockets=[sock])
    except SystemExit as exc:  # uvicorn's exit when the lifespan failed (e.g. no Dask scheduler there)
        if exc.code == uvicorn.config.STARTUP_FAILURE:
            raise _Usage("the service did not start (uvicorn logged why above)") from None
        raise
    return EXIT_OK


def _cmd_methods(names: Sequence[str]) -> int:
    for n in names:
        print(n)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    from planner import FleetplanError, default_registry

    names = default_registry().names()
    args = _build_parser(names).parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        return int(args.func(args))
    except _Usage as exc:
        print(f"fleetplan: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except FleetplanError as exc:
        print(f"fleetplan: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("fleetplan: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `fleetplan plan ... | head`: the reader has gone, nothing to report
        sys.stderr.close()
        return EXIT_OK
    except Exception as exc:  # a bug: one line, the traceback only on request
        if args.debug:
            raise
        print(f"fleetplan: internal error: {exc.__class__.__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
