"""The coordination-diagram view, from hand-built diagnostics in the coordination planner's format."""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest
import trimesh

from app.viz.diagram import (
    CURVE_RGB,
    FREE_RGB,
    MARKER_RGB,
    REGION_RGB,
    Diagram,
    DiagramFormatError,
    pair_image,
    region_prism_mesh,
    schedule_points_3d,
)

SCHEDULE = [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0], [4, 1], [5, 1], [6, 2], [6, 3], [6, 4]]
DIAG = {
    "robots": ["a", "b"],
    "dt": 0.5,
    "step_length": {"a": 0.5, "b": 0.5},
    "steps": {"a": 6, "b": 4},
    "paths": {"a": [[0, 0], [3, 0]], "b": [[1, -1], [1, 1]]},
    "regions": [
        {"robots": ["a", "b"], "lo": [2, 1], "mask": ["011", "111"]},
        {"robots": ["b", "a"], "lo": [0, 5], "mask": ["1"]},  # stored the other way round
    ],
    "conflict_intervals": {"a": [[1.0, 2.0]], "b": [[0.5, 1.5]]},
    "schedule": SCHEDULE,
    "candidates": [],
    "selected": "b",
}
COLLIDING = {(2, 2), (2, 3), (3, 1), (3, 2), (3, 3), (5, 0)}  # (k_a, k_b)


def test_parsing_the_diagnostics():
    d = Diagram.from_diagnostics(DIAG)
    assert d.robot_ids == ("a", "b") and d.dt == 0.5 and d.selected == "b"
    np.testing.assert_array_equal(d.steps, [6, 4])
    assert [(r.i, r.j, r.lo) for r in d.regions] == [(0, 1, (2, 1)), (1, 0, (0, 5))]
    assert d.schedule.shape == (10, 2)
    assert d.conflict_intervals == {"a": ((1.0, 2.0),), "b": ((0.5, 1.5),)}
    np.testing.assert_allclose(d.paths["b"], [[1, -1], [1, 1]])


def test_pair_mask_is_the_union_of_the_regions_in_either_orientation():
    d = Diagram.from_diagnostics(DIAG)
    m = d.pair_mask(0, 1)
    assert m.shape == (7, 5)
    assert {tuple(c) for c in np.argwhere(m).tolist()} == COLLIDING
    np.testing.assert_array_equal(d.pair_mask(1, 0), m.T)
    assert d.pairs() == [(0, 1)]


def test_the_schedule_point_at_a_time():
    d = Diagram.from_diagnostics(DIAG)
    np.testing.assert_allclose(d.point_at(0.0), [0, 0])
    np.testing.assert_allclose(d.point_at(0.25), [0.5, 0])
    np.testing.assert_allclose(d.point_at(2.75), [4.5, 1.0])
    np.testing.assert_allclose(d.point_at(99.0), [6, 4])
    empty = Diagram.from_diagnostics({**DIAG, "schedule": []})
    np.testing.assert_allclose(empty.point_at(1.0), [0, 0])


def test_the_pair_image_shows_regions_the_curve_and_the_marker():
    d = Diagram.from_diagnostics(DIAG)
    pic = pair_image(d, 0, 1, size=300)
    img = pic.image
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8

    def at(ki, kj):
        x, y = pic.pixel(ki, kj)
        return tuple(int(v) for v in img[round(y), round(x)])

    for ki in range(7):
        for kj in range(5):
            if (ki, kj) in COLLIDING:
                assert at(ki + 0.3, kj + 0.3) == REGION_RGB  # off the curve, inside the cell
    assert at(1.3, 3.3) == FREE_RGB
    assert at(2.0, 0.0) == CURVE_RGB  # the schedule passes (2, 0)
    marked = pic.with_marker((4.0, 3.0))
    x, y = pic.pixel(4.0, 3.0)
    assert tuple(int(v) for v in marked[round(y), round(x)]) == MARKER_RGB
    assert not np.array_equal(marked, img)
    with pytest.raises(ValueError):
        pair_image(d, 0, 0)


def _three():
    diag = copy.deepcopy(DIAG)
    diag["robots"] = ["a", "b", "c"]
    diag["steps"]["c"] = 9
    diag["step_length"]["c"] = 0.5
    diag["schedule"] = [[k, min(k, 4), k] for k in range(7)]
    diag["regions"].append({"robots": ["a", "c"], "lo": [0, 0], "mask": ["11", "11"]})
    diag["regions"].append({"robots": ["c", "b"], "lo": [1, 1], "mask": ["111", "101", "111"]})  # a ring: a hole
    return Diagram.from_diagnostics(diag)


@pytest.mark.parametrize("axes", list(itertools.permutations(range(3))))
def test_3d_regions_are_closed_prisms_along_the_third_axis(axes):
    d = _three()
    k = np.array([d.steps[a] for a in axes], dtype=float)
    unit = 7.0 / (k + 1)
    for idx, r in enumerate(d.regions):
        v, f = region_prism_mesh(d, idx, axes, side=7.0)
        mesh = trimesh.Trimesh(v, f, process=True)  # merges the quads' shared corners
        ai, aj = axes.index(r.i), axes.index(r.j)
        ak = 3 - ai - aj
        assert mesh.is_watertight and mesh.is_winding_consistent
        expected = r.mask.sum() * unit[ai] * unit[aj] * (k[ak] + 1) * unit[ak]
        assert mesh.volume == pytest.approx(expected)  # positive: the normals point outwards
        lo = np.zeros(3)
        lo[[ai, aj]] = np.array(r.lo) + np.argwhere(r.mask).min(axis=0)
        np.testing.assert_allclose(mesh.bounds[0], lo * unit, atol=1e-9)
        assert mesh.bounds[1][ak] == pytest.approx(7.0)  # the whole third axis


def test_a_region_without_two_of_the_axes_robots_has_no_prism():
    d = _three()
    v, f = region_prism_mesh(d, 2, (0, 1, 1), side=7.0)  # region a x c with c not on an axis
    assert v.shape == (0, 3) and f.shape == (0, 3)


def test_3d_schedule_points():
    d = _three()
    pts = schedule_points_3d(d, (0, 1, 2), side=7.0)
    assert pts.shape == (7, 3)
    np.testing.assert_allclose(pts[0], 0.5 * 7.0 / np.array([7, 5, 10]))
    one = schedule_points_3d(d, (0, 1, 2), 7.0, point=d.point_at(0.0))
    np.testing.assert_allclose(one, pts[:1])


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"steps": {"a": 6}}, "steps"),
        ({"dt": 0}, "dt must be positive"),
        ({"regions": [{"robots": ["a", "zz"], "lo": [0, 0], "mask": ["1"]}]}, "regions\\[0\\]"),
        ({"regions": [{"robots": ["a", "b"], "lo": [0, 0], "mask": ["12"]}]}, "regions\\[0\\]"),
        ({"regions": [{"robots": ["a", "b"], "lo": [0, 0], "mask": ["1", "11"]}]}, "regions\\[0\\]"),
        ({"regions": [{"robots": ["a", "b"], "lo": [-1, 0], "mask": ["1"]}]}, "lo must be"),
        ({"schedule": [[0, 0, 0]]}, "schedule must have shape"),
    ],
)
def test_malformed_diagnostics_are_reported(change, match):
    with pytest.raises(DiagramFormatError, match=match):
        Diagram.from_diagnostics({**DIAG, **change})
    with pytest.raises(DiagramFormatError):
        Diagram.from_diagnostics(["not", "a", "dict"])


def test_a_large_diagram_keeps_thin_regions_when_shrunk():
    n = 900
    diag = {
        **DIAG,
        "steps": {"a": n, "b": n},
        "regions": [{"robots": ["a", "b"], "lo": [450, 0], "mask": ["1" * (n + 1)]}],  # one row: k_a = 450
        "schedule": [],
    }
    pic = pair_image(Diagram.from_diagnostics(diag), 0, 1, size=300)
    x, _ = pic.pixel(450, 0)  # continuous pixel coordinates: pixel i spans [i, i + 1)
    red = (pic.image == np.array(REGION_RGB, np.uint8)).all(axis=2)
    cols = np.flatnonzero(red.any(axis=0))
    assert len(cols) == 1 and abs(cols[0] + 0.5 - x) <= 1.0  # one thin line where k_a = 450 ...
    assert red[:, cols[0]].sum() == red.sum() > 200  # ... over the whole height
