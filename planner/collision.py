"""Collision regions of the coordination diagram (Guo & Parker, ICRA 2002, after O'Donnell & Lozano-Pérez 1989).

Each robot keeps its fixed path; velocity planning only decides when it moves. The diagram's lattice
samples robot i's path every ``ℓ_i = v_i·Δt`` metres of arc length (:class:`Lattice`): lattice coordinate
``k`` is where robot i is after ``k`` moving time steps, ``k = 0`` waiting at its start, ``k = K_i`` resting
at its goal (``K_i = ⌈L_i / ℓ_i⌉``; the last step may be shorter). ``Δt`` is chosen so that the fastest
robot's step is the sampling step Δs (default: half the smallest radius).

For robots i, j the collision region (:class:`PairRegion`) is the set of sample pairs ``(k_i, k_j)``
closer than

    ``R_ij = r_i + r_j + max(m, (ℓ_i + ℓ_j) / 2)``    (m: the scenario's safety margin).

The ``(ℓ_i + ℓ_j)/2`` term makes lattice safety imply continuous-time safety: within one time step every
robot moves at most ``ℓ`` along its path at constant speed (or halts), so at time fraction u the relative
position lies within ``u·(ℓ_i + ℓ_j)`` of its value at the step's start and within ``(1−u)·(ℓ_i + ℓ_j)`` of
its value at the end. Two lattice points at least ``R_ij`` apart therefore keep the discs at least
``r_i + r_j`` apart during the whole step. Waiting at the start (``k = 0``) and resting at the goal
(``k = K``) are ordinary lattice rows, so they are in the regions too.

Regions are found with ``scipy.spatial.cKDTree`` (no N² loop over samples) and kept sparse per pair: a
bounding box ``lo`` and a boolean mask over it. :class:`CollisionRegions` is the explicit region cache the
coordination planner searches and the visualiser draws.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from .errors import BudgetError
from .geometry import polyline_arclength
from .limits import MAX_DIAGRAM_SAMPLES, MAX_REGION_CELLS
from .paths import RobotPath
from .scenario import Scenario

__all__ = ["CollisionRegions", "Lattice", "PairRegion", "default_step"]

_STEP_TOL = 1e-9  # relative: a path of exactly K steps is not given a (K+1)-th empty one


def default_step(radii: Sequence[float]) -> float:
    """The default sampling step Δs (m): half the smallest robot radius."""
    return 0.5 * float(min(radii))


@dataclass(frozen=True, eq=False)
class Lattice:
    """The coordination diagram's lattice: every robot's path sampled at its own step ``ℓ_i = v_i·Δt``.

    Attributes:
        robot_ids: the robots, in scenario order (N of them).
        dt: the time step Δt (s).
        step_length: ``(N,)`` ℓ_i (m).
        steps: ``(N,)`` int64 K_i, the number of moving steps from start to goal.
        arcs: per robot ``(K_i + 1,)`` arc length of each sample (m), ``min(k·ℓ_i, L_i)``.
        points: per robot ``(K_i + 1, 2)`` world position of each sample (m).
        paths: per robot ``(M_i, 2)`` the path polyline the samples lie on (m).
        path_arcs: per robot ``(M_i,)`` cumulative arc length at the polyline's vertices (m).
        speeds: ``(N,)`` v_i (m/s).
        radii: ``(N,)`` r_i (m).
    """

    robot_ids: tuple[str, ...]
    dt: float
    step_length: npt.NDArray[np.float64]
    steps: npt.NDArray[np.int64]
    arcs: tuple[npt.NDArray[np.float64], ...]
    points: tuple[npt.NDArray[np.float64], ...]
    paths: tuple[npt.NDArray[np.float64], ...]
    path_arcs: tuple[npt.NDArray[np.float64], ...]
    speeds: npt.NDArray[np.float64]
    radii: npt.NDArray[np.float64]

    @classmethod
    def from_paths(cls, paths: Sequence[RobotPath], step: float | None = None) -> Lattice:
        """Sample ``paths`` (from :func:`planner.paths.plan_paths`) so that the fastest robot advances
        ``step`` metres (default :func:`default_step`) per time step."""
        if not paths:
            raise ValueError("a lattice needs at least one path")
        radii = np.array([p.robot.radius for p in paths], dtype=np.float64)
        speeds = np.array([p.robot.speed for p in paths], dtype=np.float64)
        ds = default_step(radii) if step is None else float(step)
        if not (math.isfinite(ds) and ds > 0):
            raise ValueError(f"the sampling step must be a positive number of metres, got {step}")
        dt = ds / float(speeds.max())
        ell = speeds * dt
        counts = []
        for p, li in zip(paths, ell, strict=True):
            q = p.length / li
            counts.append(max(1, math.ceil(q - _STEP_TOL * max(1.0, q))) if p.length > 0 else 0)
        if sum(counts) + len(counts) > MAX_DIAGRAM_SAMPLES:  # before any sample is made
            slow = int(np.argmax(counts))
            raise BudgetError(
                "the coordination diagram's lattice (samples of all paths)",
                sum(counts) + len(counts),
                MAX_DIAGRAM_SAMPLES,
                hint=f"a sample every {ds:.3g} m of the fastest robot; robot {paths[slow].robot.id!r} drives "
                f"{paths[slow].length:.4g} m in {counts[slow]} of them",
            )
        steps, arcs, points = [], [], []
        for p, li, k in zip(paths, ell, counts, strict=True):
            s = np.minimum(np.arange(k + 1) * li, p.length)
            s[-1] = p.length
            steps.append(k)
            arcs.append(s)
            points.append(p.point_at(s))
        return cls(
            robot_ids=tuple(p.robot.id for p in paths),
            dt=dt,
            step_length=ell,
            steps=np.array(steps, dtype=np.int64),
            arcs=tuple(arcs),
            points=tuple(points),
            paths=tuple(np.asarray(p.points, dtype=np.float64) for p in paths),
            path_arcs=tuple(polyline_arclength(np.asarray(p.points, dtype=np.float64)) for p in paths),
            speeds=speeds,
            radii=radii,
        )

    @property
    def n_robots(self) -> int:
        return len(self.robot_ids)

    @property
    def lengths(self) -> npt.NDArray[np.float64]:
        """``(N,)`` path lengths L_i (m)."""
        return np.array([a[-1] for a in self.arcs])


@dataclass(frozen=True, eq=False)
class PairRegion:
    """The collision region of robots ``i < j`` (scenario indices) in their 2-D coordination diagram.

    Attributes:
        i, j: the robots' indices.
        lo: ``(2,)`` int64 first lattice coordinates ``(k_i, k_j)`` of the bounding box.
        mask: ``(h, w)`` bool over the box: ``mask[a, b]`` is True when ``(lo[0] + a, lo[1] + b)`` collides.
            Shape ``(0, 0)`` when the paths never come closer than ``threshold``.
        threshold: R_ij (m); sample pairs closer than this collide.
    """

    i: int
    j: int
    lo: npt.NDArray[np.int64]
    mask: npt.NDArray[np.bool_]
    threshold: float

    @property
    def hi(self) -> npt.NDArray[np.int64]:
        """``(2,)`` exclusive upper corner of the box."""
        return self.lo + np.array(self.mask.shape, dtype=np.int64)

    @property
    def is_empty(self) -> bool:
        return self.mask.size == 0

    def contains(self, k_i: int, k_j: int) -> bool:
        a, b = k_i - int(self.lo[0]), k_j - int(self.lo[1])
        h, w = self.mask.shape
        return 0 <= a < h and 0 <= b < w and bool(self.mask[a, b])


class CollisionRegions:
    """All pairwise collision regions of a lattice (the explicit region cache).

    Args:
        lattice: the sampled paths.
        margin: the safety margin m (m) kept at the lattice points.
    """

    def __init__(self, lattice: Lattice, margin: float) -> None:
        self.lattice = lattice
        self.margin = float(margin)
        n = lattice.n_robots
        trees = [cKDTree(p) for p in lattice.points]
        boxes = [(p.min(axis=0), p.max(axis=0)) for p in lattice.points]
        self._pairs: dict[tuple[int, int], PairRegion] = {}
        self._cells = 0  # of the regions' boxes so far (MAX_REGION_CELLS)
        for i in range(n):
            for j in range(i + 1, n):
                self._pairs[(i, j)] = self._build(i, j, trees, boxes)

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, paths: Sequence[RobotPath], *, step: float | None = None
    ) -> CollisionRegions:
        """Regions of ``paths`` (``plan_paths(scenario)``), sampled with ``step`` (m, default
        :func:`default_step`), with the scenario's safety margin."""
        return cls(Lattice.from_paths(paths, step), scenario.safety_margin)

    def threshold(self, i: int, j: int) -> float:
        """R_ij = r_i + r_j + max(m, (ℓ_i + ℓ_j)/2) (m)."""
        lat = self.lattice
        buffer = max(self.margin, 0.5 * float(lat.step_length[i] + lat.step_length[j]))
        return float(lat.radii[i] + lat.radii[j]) + buffer

    def _build(self, i: int, j: int, trees: list[cKDTree], boxes: list[tuple[np.ndarray, np.ndarray]]) -> PairRegion:
        thr = self.threshold(i, j)
        (lo_i, hi_i), (lo_j, hi_j) = boxes[i], boxes[j]
        gap = np.maximum(np.maximum(lo_i - hi_j, lo_j - hi_i), 0.0)
        empty = PairRegion(i, j, np.zeros(2, dtype=np.int64), np.zeros((0, 0), dtype=bool), thr)
        if float(np.hypot(*gap)) >= thr:
            return empty
        close = trees[i].sparse_distance_matrix(trees[j], thr, output_type="ndarray")
        close = close[close["v"] < thr]
        if close.size == 0:
            return empty
        ki, kj = close["i"].astype(np.int64), close["j"].astype(np.int64)
        lo = np.array([ki.min(), kj.min()], dtype=np.int64)
        shape = (int(ki.max() - lo[0] + 1), int(kj.max() - lo[1] + 1))
        self._cells += shape[0] * shape[1]
        if self._cells > MAX_REGION_CELLS:  # e.g. two robots along one long corridor: a box of K_i x K_j samples
            ids = self.lattice.robot_ids
            raise BudgetError(
                "the coordination diagram's collision regions (sample pairs in their boxes)",
                self._cells,
                MAX_REGION_CELLS,
                hint=f"robots {ids[i]!r} and {ids[j]!r} are close over {shape[0]} x {shape[1]} samples",
            )
        mask = np.zeros(shape, dtype=bool)
        mask[ki - lo[0], kj - lo[1]] = True
        mask.setflags(write=False)
        return PairRegion(i, j, lo, mask, thr)

    # ------------------------------------------------------------------ queries
    def pair(self, i: int, j: int) -> PairRegion:
        """The region of robots i and j (indices); for ``i > j`` the box and mask are transposed so that
        the first coordinate is always robot i's."""
        if i == j:
            raise ValueError("a robot has no collision region with itself")
        if i < j:
            return self._pairs[(i, j)]
        r = self._pairs[(j, i)]
        return PairRegion(i, j, r.lo[::-1].copy(), r.mask.T, r.threshold)

    def region(self, i: int, j: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        """``(lo, mask)`` of robots i and j, see :class:`PairRegion`."""
        r = self.pair(i, j)
        return r.lo, r.mask

    def nonempty(self) -> list[PairRegion]:
        """The regions that hold at least one sample pair, ``i < j``."""
        return [r for r in self._pairs.values() if not r.is_empty]

    def is_free(self, k: Sequence[int]) -> bool:
        """Is the diagram point ``k`` (``(N,)`` lattice coordinates) outside every region?"""
        return not any(r.contains(int(k[r.i]), int(k[r.j])) for r in self.nonempty())

    def conflict_samples(self, i: int) -> npt.NDArray[np.bool_]:
        """``(K_i + 1,)`` bool: which of robot i's samples lie in some region."""
        out = np.zeros(int(self.lattice.steps[i]) + 1, dtype=bool)
        for r in self.nonempty():
            if i in (r.i, r.j):
                rows = r.mask.any(axis=1) if r.i == i else r.mask.any(axis=0)
                start = int(r.lo[0] if r.i == i else r.lo[1])
                out[start : start + rows.size] |= rows
        return out

    def conflict_intervals(self, i: int) -> list[tuple[float, float]]:
        """Arc-length intervals ``[s0, s1]`` (m) of robot i's path whose samples lie in some region."""
        inside = self.conflict_samples(i).astype(np.int8)
        edges = np.diff(np.concatenate([[0], inside, [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
        arc = self.lattice.arcs[i]
        return [(float(arc[a]), float(arc[b])) for a, b in zip(starts, stops, strict=True)]
