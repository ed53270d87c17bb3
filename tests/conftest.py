"""Shared test settings: hypothesis runs derandomised (seeded) and without deadlines (numba compiles); numba's
cache of edited compiled cores is dropped before the session."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

from planner.warmup import drop_stale_kernels

settings.register_profile(
    "fleetplan",
    derandomize=True,
    deadline=None,
    max_examples=int(os.environ.get("FLEETPLAN_HYPOTHESIS_EXAMPLES", "60")),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)
settings.load_profile("fleetplan")


def pytest_sessionstart(session):
    drop_stale_kernels()  # an edited compiled core must not run from numba's stale cache (see its docstring)
