"""Fixtures of the visualiser tests: one planning service for them all, tiny scenarios with exact answers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.service import PlanningService
from app.settings import Settings
from tests.planner.helpers import scenario

from .fake_methods import make_registry


@pytest.fixture(scope="session")
def service():
    svc = PlanningService(Settings(workers=1, queue_size=4), make_registry=make_registry)
    with svc:
        assert svc.wait_ready(timeout=300), "the worker did not warm up"
        yield svc


@pytest.fixture
def lanes():
    """Two robots on parallel lanes of an open 10 x 6 map: ``independent`` solves it, edits keep it solvable."""
    rows = ["." * 10] * 6
    return scenario(rows, [("a", (0, 1), (9, 1)), ("b", (0, 4), (9, 4))], name="lanes", method="independent")


@pytest.fixture
def crossing():
    """Two robots whose paths cross at (4.5, 2.5) three seconds apart: a collision region, no collision."""
    rows = ["." * 10] * 10
    return scenario(rows, [("a", (0, 2), (8, 2)), ("b", (4, 9), (4, 0))], name="cross", method="fake-coordination")


@pytest.fixture
def three():
    """Three robots whose paths cross pairwise, for the 3D diagram."""
    rows = ["." * 12] * 12
    robots = [("a", (0, 2), (10, 2)), ("b", (5, 11), (5, 0)), ("c", (0, 10), (11, 7))]
    return scenario(rows, robots, name="three", method="fake-coordination")


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    """Where a module's screenshots go: ``FLEETPLAN_SCREENSHOTS`` if set (to keep them), else a temporary folder."""
    keep = os.environ.get("FLEETPLAN_SCREENSHOTS")
    d = Path(keep) if keep else tmp_path_factory.mktemp("shots")
    d.mkdir(parents=True, exist_ok=True)
    return d
