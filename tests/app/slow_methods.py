"""Planners for service tests, loaded by the worker processes through ``make_registry``."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from planner import MethodInfo, PlanResult, Registry, Status, default_registry, independent


def patient(scenario, *, time_limit_s, seed, context=None):
    """Works until its deadline or a cancel, reporting progress; then gives up honestly."""
    t0 = time.monotonic()
    while not context.expired():
        context.check_cancel()
        context.report((time.monotonic() - t0) / time_limit_s, 42.0)
        time.sleep(0.02)
    return PlanResult.failure(Status.TIMEOUT, "patient", "no plan within the time limit")


def stubborn(scenario, *, time_limit_s, seed, context=None):
    """Ignores its deadline and cancels (a planner bug the service must survive)."""
    time.sleep(3600)
    raise AssertionError("unreachable")


def overrunning(scenario, *, time_limit_s, seed, context=None):
    """Reports a (safe) plan early, then overruns its deadline in a call it cannot leave (a long compiled step)."""
    plan = independent.solve(scenario, time_limit_s=time_limit_s, seed=seed)
    context.offer(lambda: plan.with_diagnostics(incumbent=True))
    time.sleep(3600)
    raise AssertionError("unreachable")


def crashing(scenario, *, time_limit_s, seed, context=None):
    raise ZeroDivisionError("planner bug")


def verbose_crash(scenario, *, time_limit_s, seed, context=None):
    """A planner bug whose message holds a megabyte (e.g. the repr of an input array)."""
    raise ValueError("planner bug: " + "x" * 1_000_000)


def dying(scenario, *, time_limit_s, seed, context=None):
    """Kills its own worker (as the kernel's out-of-memory killer would) unless the file the scenario's name names
    exists: the first run makes it and dies, a second run (the retry) plans as ``independent``."""
    marker = Path(scenario.name)
    if not marker.exists():
        marker.touch()
        time.sleep(0.5)  # the worker's "started" message is on its way first (a SIGKILL drops what is unsent)
        os.kill(os.getpid(), signal.SIGKILL)
    return independent.solve(scenario, time_limit_s=time_limit_s, seed=seed, context=context)


def always_dying(scenario, *, time_limit_s, seed, context=None):
    time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGKILL)


def whoami(i: int) -> int:
    return os.getpid()


def fanout(scenario, *, time_limit_s, seed, context=None):
    """``independent``, after evaluating four "candidates" on the context's executor (which process ran each)."""
    pids = context.executor.map(whoami, range(4))
    result = independent.solve(scenario, time_limit_s=time_limit_s, seed=seed, context=context)
    return result.with_diagnostics(candidate_pids=pids, executor=type(context.executor).__name__)


def make_registry() -> Registry:
    reg = default_registry()
    reg.add(MethodInfo("patient", patient, "waits for its deadline"))
    reg.add(MethodInfo("stubborn", stubborn, "never returns"))
    reg.add(MethodInfo("crashing", crashing, "raises"))
    reg.add(MethodInfo("verbose-crash", verbose_crash, "raises with a megabyte of message"))
    reg.add(MethodInfo("overrunning", overrunning, "offers a plan, then never returns"))
    reg.add(MethodInfo("capped", independent.solve, "independent, for at most 2 robots", max_robots=2))
    reg.add(MethodInfo("fanout", fanout, "independent after candidates on the executor"))
    reg.add(MethodInfo("dying", dying, "kills its worker the first time"))
    reg.add(MethodInfo("always-dying", always_dying, "kills its worker every time"))
    return reg
