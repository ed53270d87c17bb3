"""``fleetplan bench``: methods × maps × robot counts × seeds, with a progress bar, written as a CSV, a Markdown
table and PNG plots (success rate, Γ / lower bound, sum of costs / lower bound, planning time vs robots).

Maps are the shipped ``static_maps`` (random, seeded starts and goals for each robot count, robots sized as in
the map's scenario) and the MovingAI instances (the first K agents of ``<map>-random-1.scen``, MAPF mode).
Every plan goes through :func:`planner.solve`, which validates it: a failed validation is a bug and is reported
loudly (stderr, the CSV's ``validation_error`` column, exit status 3), and so is a planner that raises (status
``crash``). Runs go to local worker processes by default or to a Dask cluster. Deterministic given the seeds;
resumable: runs already in the CSV are skipped.
"""

from __future__ import annotations

import csv
import math
import statistics
import sys
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner import Executor, InputError, ProcessExecutor, SerialExecutor  # light: the CLI imports this module

__all__ = ["COLUMNS", "MapSource", "RunSpec", "plan_runs", "run_one", "sweep", "write_plots", "write_table"]

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_MOVINGAI = ROOT / "static_maps" / "movingai"

COLUMNS = [
    "map",
    "robots",
    "method",
    "seed",
    "status",
    "performance_index",
    "makespan",
    "sum_of_costs",
    "total_idle_time",
    "lb_performance_index",
    "lb_sum_of_costs",
    "gamma_ratio",
    "soc_ratio",
    "planning_time_s",
    "reason",
    "validation_error",
]


@dataclass(frozen=True)
class MapSource:
    """Where a benchmark map comes from: a shipped scenario's map, or a MovingAI map with its scenario file."""

    name: str
    kind: str  # "static" | "movingai"
    path: str
    scen: str | None = None


@dataclass(frozen=True)
class RunSpec:
    map: MapSource
    robots: int
    method: str
    seed: int
    time_limit_s: float

    @property
    def key(self) -> tuple[str, int, str, int]:
        return (self.map.name, self.robots, self.method, self.seed)


def resolve_maps(names: Iterable[str], movingai_dir: Path) -> list[MapSource]:
    """Map names → sources: a shipped scenario name (``warehouse``) or a MovingAI map (``random-32-32-10``)."""
    from planner.mapio import default_map_dirs  # here: the CLI imports this module, and mapio loads scipy

    out = []
    static_dir = default_map_dirs()[0]
    for name in names:
        if (static_dir / f"{name}.json").is_file():
            out.append(MapSource(name, "static", str(static_dir / f"{name}.json")))
        elif (movingai_dir / f"{name}.map").is_file():
            scen = movingai_dir / f"{name}-random-1.scen"
            if not scen.is_file():
                raise InputError(f"MovingAI map {name!r} has no {scen.name} next to it", field="maps")
            out.append(MapSource(name, "movingai", str(movingai_dir / f"{name}.map"), str(scen)))
        else:
            raise InputError(
                f"unknown map {name!r}: neither static_maps/{name}.json nor {movingai_dir}/{name}.map", field="maps"
            )
    return out


def build_scenario(spec: RunSpec):
    """The benchmark instance of one run (deterministic in the spec)."""
    from planner import load_movingai_scenario, load_scenario
    from planner.instances import random_instance

    src = spec.map
    if src.kind == "movingai":
        return load_movingai_scenario(src.path, src.scen, spec.robots, method=spec.method, seed=spec.seed)
    base = load_scenario(src.path)
    return random_instance(
        base.grid,
        spec.robots,
        spec.seed,
        radius=base.robots[0].radius,
        safety_margin=base.safety_margin,
        connectivity=base.connectivity,
        weights=base.weights,
        name=f"{src.name}-{spec.robots}-{spec.seed}",
        method=spec.method,
        time_limit_s=spec.time_limit_s,
    )


def solve(*args: Any, **kwargs: Any) -> Any:
    """:func:`planner.solve`, imported on the first run (the CLI imports this module; tests may replace it)."""
    from planner import solve as planner_solve

    return planner_solve(*args, **kwargs)


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Plan one benchmark instance; a CSV row. Module-level so worker processes can run it."""
    from planner import SolveContext
    from planner.instances import lower_bounds

    row: dict[str, Any] = {"map": spec.map.name, "robots": spec.robots, "method": spec.method, "seed": spec.seed}
    try:
        scenario = build_scenario(spec)
        lb = lower_bounds(scenario)
        # One core per run: the sweep itself is the parallel part (no nested candidate processes).
        ctx = SolveContext(executor=SerialExecutor())
        result = solve(scenario, method=spec.method, time_limit_s=spec.time_limit_s, seed=spec.seed, context=ctx)
    except InputError as exc:
        return {**row, "status": "error", "reason": str(exc)}
    except Exception as exc:  # a planner bug: recorded (and reported as one), the sweep goes on
        return {**row, "status": "crash", "reason": f"internal error: {exc.__class__.__name__}: {exc}"}
    row.update(
        status=result.status.value,
        reason=result.reason or "",
        lb_performance_index=lb.performance_index,
        lb_sum_of_costs=lb.soc,
        validation_error=result.diagnostics.get("validation_error", ""),
    )
    if result.metrics is not None:
        m = result.metrics
        row["planning_time_s"] = m.planning_time_s
        if result.solved:
            row.update(
                performance_index=m.performance_index,
                makespan=m.makespan,
                sum_of_costs=m.sum_of_costs,
                total_idle_time=m.total_idle_time,
                gamma_ratio=m.performance_index / lb.performance_index if lb.performance_index > 0 else 1.0,
                soc_ratio=m.sum_of_costs / lb.soc if lb.soc > 0 else 1.0,
            )
    return row


def plan_runs(
    maps: Sequence[MapSource], robots: Sequence[int], methods: Sequence[str], seeds: Sequence[int], time_limit_s: float
) -> list[RunSpec]:
    return [RunSpec(m, k, meth, s, time_limit_s) for m in maps for k in robots for meth in methods for s in seeds]


def read_rows(csv_path: Path) -> list[dict[str, Any]]:
    if not csv_path.is_file():
        return []
    with csv_path.open(newline="") as f:
        return [_typed_row(r) for r in csv.DictReader(f)]


def _typed_row(r: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in r.items():
        if k in ("robots", "seed"):
            out[k] = int(v)
        elif k in ("map", "method", "status", "reason", "validation_error"):
            out[k] = v
        else:
            out[k] = float(v) if v not in ("", None) else None
    return out


def sweep(
    specs: Sequence[RunSpec],
    csv_path: Path,
    *,
    executor: Executor | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the specs not yet in ``csv_path`` (appending each row as it finishes) and return all rows, sorted.

    A row whose plan failed validation is announced on stderr as a bug at once.
    """
    done = {(r["map"], r["robots"], r["method"], r["seed"]): r for r in read_rows(csv_path)}
    todo = [s for s in specs if s.key not in done]
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    new_file = not csv_path.is_file()
    ex = executor or SerialExecutor()
    bar = _progress_bar(len(specs), len(specs) - len(todo), progress)
    with csv_path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        if new_file:
            writer.writeheader()
        for _, row in ex.imap_unordered(run_one, todo):
            writer.writerow(row)
            f.flush()
            done[(row["map"], row["robots"], row["method"], row["seed"])] = {
                k: row.get(k, "" if k in ("reason", "validation_error") else None) for k in COLUMNS
            }
            if is_bug(row):
                what = (
                    f"produced an unsafe plan: {row['validation_error']}"
                    if row.get("validation_error")
                    else f"crashed: {row['reason']}"
                )
                print(
                    f"BUG: {row['method']} on {row['map']} with {row['robots']} robots (seed {row['seed']}) {what}",
                    file=sys.stderr,
                )
            bar.update(1)
    bar.close()
    wanted = {s.key for s in specs}
    rows = sorted(
        (r for k, r in done.items() if k in wanted), key=lambda r: (r["map"], r["robots"], r["method"], r["seed"])
    )
    _rewrite_sorted(csv_path, done)
    return rows


def is_bug(row: dict[str, Any]) -> bool:
    """A plan that failed validation, or a planner that raised: never an acceptable outcome."""
    return bool(row.get("validation_error")) or row.get("status") == "crash"


def _rewrite_sorted(csv_path: Path, done: dict) -> None:
    rows = sorted(done.values(), key=lambda r: (r["map"], r["robots"], r["method"], r["seed"]))
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: "" if r.get(k) is None else r.get(k) for k in COLUMNS})


def _progress_bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="bench", unit="run", disable=not enabled, file=sys.stderr)


# ---------------------------------------------------------------------------------------------- reports
def summarise(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per (map, robots, method): success rate and means over the solved runs."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["map"], r["robots"], r["method"])].append(r)
    out = []
    for (mp, k, meth), rs in sorted(groups.items()):
        solved = [r for r in rs if r["status"] == "solved"]
        times = [r["planning_time_s"] for r in rs if r.get("planning_time_s") is not None]

        def mean(key: str, solved: list = solved) -> float | None:
            vals = [r[key] for r in solved if r.get(key) is not None]
            return statistics.fmean(vals) if vals else None

        out.append(
            {
                "map": mp,
                "robots": k,
                "method": meth,
                "runs": len(rs),
                "solved": len(solved),
                "success_rate": len(solved) / len(rs),
                "gamma_ratio": mean("gamma_ratio"),
                "soc_ratio": mean("soc_ratio"),
                "sum_of_costs": mean("sum_of_costs"),
                "time_mean_s": statistics.fmean(times) if times else None,
                "time_max_s": max(times) if times else None,
                "bugs": sum(1 for r in rs if is_bug(r)),
            }
        )
    return out


def write_table(rows: Sequence[dict[str, Any]], path: Path) -> str:
    """A Markdown table of :func:`summarise`; returns the text."""

    def f(v: float | None, digits: int = 3) -> str:
        return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"

    lines = [
        "| map | robots | method | solved | Γ / LB | SOC / LB | SOC | mean time (s) | max time (s) |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summarise(rows):
        bug = " **BUG: unsafe plan or crash**" if s["bugs"] else ""
        lines.append(
            f"| {s['map']} | {s['robots']} | {s['method']}{bug} | {s['solved']}/{s['runs']} | {f(s['gamma_ratio'])} "
            f"| {f(s['soc_ratio'])} | {f(s['sum_of_costs'], 1)} | {f(s['time_mean_s'])} | {f(s['time_max_s'])} |"
        )
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def write_plots(rows: Sequence[dict[str, Any]], out_dir: Path) -> list[Path]:
    """One PNG per map: success rate, Γ / LB, SOC / LB and mean planning time against the number of robots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = summarise(rows)
    paths = []
    panels = [
        ("success_rate", "success rate", False),
        ("gamma_ratio", "Γ / lower bound", False),
        ("soc_ratio", "sum of costs / lower bound", False),
        ("time_mean_s", "planning time (s)", True),
    ]
    for mp in sorted({s["map"] for s in summary}):
        fig, axes = plt.subplots(1, 4, figsize=(16, 3.6), constrained_layout=True)
        methods = sorted({s["method"] for s in summary if s["map"] == mp})
        for ax, (key, label, log) in zip(axes, panels, strict=True):
            for n, meth in enumerate(methods):
                pts = [(s["robots"], s[key]) for s in summary if s["map"] == mp and s["method"] == meth]
                pts = [(k, v) for k, v in pts if v is not None]
                if pts:  # distinct markers and dashes: methods often coincide (auto runs one of the others)
                    ax.plot(*zip(*pts, strict=True), marker="osD^v<>p"[n % 8], linestyle=("-", "--", ":", "-.")[n % 4],
                            markersize=7 - n, alpha=0.85, label=meth)  # fmt: skip
            ax.set_xlabel("robots")
            ax.set_xticks(sorted({s["robots"] for s in summary if s["map"] == mp}))
            ax.set_title(label)
            ax.grid(alpha=0.3)
            if log:
                ax.set_yscale("log")
        axes[0].set_ylim(-0.05, 1.05)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"fleetplan bench: {mp}")
        p = out_dir / f"bench-{mp}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


# ---------------------------------------------------------------------------------------------- CLI
def add_arguments(p: Any, method_names: Sequence[str]) -> None:
    p.add_argument("--methods", default=",".join(n for n in method_names if n != "independent"),
                   help="comma-separated methods (default: all but independent)")  # fmt: skip
    p.add_argument("--maps", default="crossing,warehouse,office,random-32-32-10", help="comma-separated map names")
    p.add_argument("--robots", default="2,4,8", help="comma-separated robot counts")
    p.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    p.add_argument("--time-limit", type=float, default=10.0, help="seconds per run")
    p.add_argument("--out", default="bench-out", help="output folder (CSV, table, plots)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    p.add_argument("--dask-scheduler", default=None, help="tcp://host:8786: run on a Dask cluster")
    p.add_argument("--movingai-dir", default=str(DEFAULT_MOVINGAI), help="folder of MovingAI .map/.scen files")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _ints(text: str, field: str) -> list[int]:
    try:
        vals = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"expected comma-separated integers, got {text!r}", field=field) from None
    if not vals or min(vals) < (1 if field == "robots" else 0):
        raise InputError(f"expected positive comma-separated integers, got {text!r}", field=field)
    return vals


def _executor(args: Any) -> Executor:
    if args.dask_scheduler:
        from .dask_backend import DaskExecutor

        return DaskExecutor.connect(args.dask_scheduler)
    from planner.warmup import warm_executor

    return warm_executor(ProcessExecutor(args.workers))  # kernels loaded in every worker before any run's clock


def run(args: Any, method_names: Sequence[str]) -> int:
    """The ``fleetplan bench`` command; returns the exit status (3 if any plan failed validation)."""
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in method_names]
    if not methods:
        raise InputError(f"no methods given; available: {', '.join(method_names)}", field="methods")
    if unknown:
        raise InputError(f"unknown method(s) {unknown}; available: {', '.join(method_names)}", field="methods")
    if not args.time_limit > 0:
        raise InputError("must be positive", field="time-limit")
    maps = resolve_maps([m for m in args.maps.split(",") if m], Path(args.movingai_dir))
    specs = plan_runs(maps, _ints(args.robots, "robots"), methods, _ints(args.seeds, "seeds"), args.time_limit)
    out = Path(args.out)
    executor = _executor(args)
    try:
        rows = sweep(specs, out / "results.csv", executor=executor, progress=not args.no_progress)
    finally:
        close = getattr(executor, "close", None)
        if close:
            close()
    table = write_table(rows, out / "results.md")
    plots = write_plots(rows, out)
    print(table)
    print(f"wrote {out / 'results.csv'}, {out / 'results.md'} and {', '.join(str(p) for p in plots)}")
    bugs = sum(1 for r in rows if is_bug(r))
    if bugs:
        print(f"fleetplan bench: BUG: {bugs} run(s) produced an unsafe plan or crashed", file=sys.stderr)
        return 3
    return 0
