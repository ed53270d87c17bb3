"""The reservations of prioritized planning: the higher-priority robots' trajectories, filed for the compiled
core's exact collision tests (see :mod:`planner._spacetime_core`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import _spacetime_core as core
from .lattice import CollisionModel

__all__ = ["ReservationLayout", "Reservations"]


@dataclass(frozen=True)
class ReservationLayout:
    """How reservations are filed: the collision model, the hash buckets (MAPF: one per padded cell; disc: a
    grid of square buckets of side ``2·reach``) and the distances of the disc test.

    Attributes:
        mode: the collision model.
        n_buckets: buckets of the (step, bucket) hash.
        bucket_grid: ``(nbx, nby, side, x0, y0)`` of the disc model's buckets (unused in MAPF mode).
        reach: the farthest two reserved discs can interact within one step (m).
        margin: the safety margin kept between robots (m).
        radii: ``(N,)`` robot radii (m), scenario order.
    """

    mode: CollisionModel
    n_buckets: int
    bucket_grid: tuple[int, int, float, float, float]
    reach: float
    margin: float
    radii: npt.NDArray[np.float64]


class Reservations:
    """The private obstacles of the robot being planned: the arrays the compiled core searches against."""

    def __init__(self, layout: ReservationLayout, expected_steps: int) -> None:
        n = len(layout.radii)
        self.layout = layout
        cap = 1 << max(10, int(2 * expected_steps).bit_length())
        self.hkeys = np.full(cap, core.EMPTY, dtype=np.int64)
        self.hvals = np.empty(cap, dtype=np.int64)
        self.hcount = 0
        self.ent_robot = np.empty(max(16, expected_steps), dtype=np.int64)
        self.ent_next = np.empty_like(self.ent_robot)
        self.n_ent = 0
        self.rest_head = np.full(layout.n_buckets, -1, dtype=np.int64)
        self.rest_robot = np.empty(n, dtype=np.int64)
        self.rest_next = np.empty(n, dtype=np.int64)
        self.n_rest = 0
        self.tpos = np.empty((max(16, expected_steps + n), 2))
        self.n_pos = 0
        self.toff = np.zeros(n, dtype=np.int64)
        self.tK = np.zeros(n, dtype=np.int64)
        self.trad = np.asarray(layout.radii, dtype=np.float64)
        self.t_static = 0

    def add(self, j: int, pos: npt.NDArray[np.float64], at: npt.NDArray[np.int64]) -> None:
        """Reserve robot ``j``'s trajectory: positions ``(K+1, 2)`` and nodes ``(K+1,)`` at every step."""
        k = len(pos) - 1
        if 2 * (self.hcount + k + 1) > self.hkeys.size:
            cap = 1 << int(4 * (self.hcount + k + 1)).bit_length()
            self.hkeys, self.hvals = core.hrehash(self.hkeys, self.hvals, cap)
        if self.n_ent + k > self.ent_robot.size:
            size = 2 * (self.n_ent + k)
            self.ent_robot = np.resize(self.ent_robot, size)
            self.ent_next = np.resize(self.ent_next, size)
        if self.n_pos + k + 1 > len(self.tpos):
            self.tpos = np.resize(self.tpos, (2 * (self.n_pos + k + 1), 2))
        self.tpos[self.n_pos : self.n_pos + k + 1] = pos
        self.toff[j] = self.n_pos
        self.tK[j] = k
        self.n_pos += k + 1
        p = self.layout
        if p.mode is CollisionModel.MAPF:
            self.hcount += core.register_mapf(
                j, at, self.hkeys, self.hvals, self.rest_head, self.rest_robot, self.rest_next, self.n_rest,
                p.n_buckets,
            )  # fmt: skip
        else:
            self.hcount += core.register_disc(
                j, pos, self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.n_ent, self.rest_head,
                self.rest_robot, self.rest_next, self.n_rest, p.n_buckets, *p.bucket_grid,
            )  # fmt: skip
            self.n_ent += k
        self.n_rest += 1
        self.t_static = max(self.t_static, k)

    def arrays(self) -> tuple:
        return (
            self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.rest_head, self.rest_robot,
            self.rest_next, self.tpos, self.toff, self.tK, self.trad,
        )  # fmt: skip

    def params(self) -> tuple:
        p = self.layout
        nbx, nby, bs, bo_x, bo_y = p.bucket_grid
        return (p.n_buckets, nbx, nby, bs, bo_x, bo_y, p.reach, p.margin, self.t_static)
