"""Cold start: a fresh clone's install step compiles the planners once, then the first plan of every shipped
scenario solves within its own time limit.

What it does, and why this is the honest bounded version of "fresh clone, ``make install``, first plan":

1. ``git clone`` this checkout (its committed HEAD) into a temporary folder.
2. The install's compile step exactly as ``make install`` runs it (``python -m planner.warmup``), from the clone,
   with an empty ``NUMBA_CACHE_DIR``: nothing compiled before is reused, so this is the first-install compile.
   The Python packages come from the interpreter running this script (a venv with the project's dependencies)
   instead of a fresh ``pip install`` into a new venv: that step downloads wheels, its time is the network's,
   and it changes nothing about compiling or planning (``--pip`` does it for real, in a temporary venv).
3. For every ``static_maps/*.json`` of the clone: ``python -m app.cli plan SCENARIO --out ...`` as a new process
   with the same cache (what a user's first ``fleetplan plan`` does): it must exit 0 with ``solved`` and a
   planning time within the scenario's ``time_limit_s`` (anytime methods stop at the deadline and then
   validate their plan: 10 % slack, the service's own tolerance before it kills a job). Its wall time
   (start-up, loading the kernels from the cache, planning) is reported beside it.

Run: ``python benchmarks/bench_coldstart.py [--pip] [--json]``; with ``--json`` the last line is JSON. It takes
a few minutes (the compile step dominates); nothing outside the temporary folder is touched.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SLACK = 1.1


def _run(
    cmd: list[str], *, env: dict[str, str], cwd: Path, timeout: float
) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    return time.perf_counter() - t0, proc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pip", action="store_true", help="also pip-install the clone into a fresh temporary venv")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="fleetplan-coldstart-") as tmp:
        tmp_path = Path(tmp)
        clone = tmp_path / "fleetplan"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
        env.update(PYTHONPATH=str(clone), NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
        python = sys.executable
        out: dict = {}
        if args.pip:
            venv = tmp_path / "venv"
            subprocess.run([python, "-m", "venv", str(venv)], check=True)
            python = str(venv / "bin" / "python")
            t, proc = _run([python, "-m", "pip", "install", "--quiet", "-e", str(clone)], env=env, cwd=clone,
                           timeout=1800)  # fmt: skip
            if proc.returncode:
                print(proc.stderr[-2000:], file=sys.stderr)
                return 1
            out["pip_install_s"] = t
            print(f"pip install into a fresh venv: {t:.1f} s")
        print("compiling planners, first install only (python -m planner.warmup, empty numba cache)", flush=True)
        t, proc = _run([python, "-m", "planner.warmup"], env=env, cwd=clone, timeout=1800)
        if proc.returncode:
            print(proc.stderr[-2000:], file=sys.stderr)
            return 1
        out["compile_s"] = t
        print(f"  compiled in {t:.1f} s")
        rows = []
        for scen in sorted((clone / "static_maps").glob("*.json")):
            limit = json.loads(scen.read_text()).get("time_limit_s", 10.0)
            plan = tmp_path / f"{scen.stem}.plan.json"
            cmd = [python, "-m", "app.cli", "plan", str(scen), "--out", str(plan)]
            t, proc = _run(cmd, env=env, cwd=clone, timeout=600)
            doc = json.loads(plan.read_text()) if plan.is_file() else {}
            planning = (doc.get("metrics") or {}).get("planning_time_s")
            solved = proc.returncode == 0 and doc.get("status") == "solved" and planning is not None
            ok = solved and planning <= SLACK * limit
            rows.append({"scenario": scen.stem, "exit": proc.returncode, "status": doc.get("status"),
                         "method": doc.get("method"), "planning_s": planning, "limit_s": limit, "wall_s": t,
                         "ok": ok})  # fmt: skip
            p = f"{planning:.2f}" if planning is not None else "–"
            print(
                f"  {scen.stem:<14} exit {proc.returncode}  {doc.get('status')!s:<9} {doc.get('method')!s:<14} "
                f"planning {p:>6} s of {limit:g} s   wall {t:5.1f} s   {'ok' if ok else 'FAILED'}",
                flush=True,
            )
        out["first_plans"] = rows
        out["all_within_limit"] = all(r["ok"] for r in rows)
        print(f"first plan of every shipped scenario solved within its limit: {out['all_within_limit']}")
        if args.json:
            print(json.dumps(out))
        return 0 if out["all_within_limit"] else 1


if __name__ == "__main__":
    sys.exit(main())
