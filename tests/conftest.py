"""Shared test settings: hypothesis runs derandomised (seeded) and without deadlines (numba compiles)."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "fleetplan",
    derandomize=True,
    deadline=None,
    max_examples=int(os.environ.get("FLEETPLAN_HYPOTHESIS_EXAMPLES", "60")),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)
settings.load_profile("fleetplan")
