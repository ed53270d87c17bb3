"""Planners for service tests, loaded by the worker processes through ``make_registry``."""

from __future__ import annotations

import time

from planner import MethodInfo, PlanResult, Registry, Status, default_registry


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


def crashing(scenario, *, time_limit_s, seed, context=None):
    raise ZeroDivisionError("planner bug")


def make_registry() -> Registry:
    reg = default_registry()
    reg.add(MethodInfo("patient", patient, "waits for its deadline"))
    reg.add(MethodInfo("stubborn", stubborn, "never returns"))
    reg.add(MethodInfo("crashing", crashing, "raises"))
    return reg
