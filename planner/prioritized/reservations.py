"""The private obstacles of the robot being planned: the higher-priority robots' trajectories, filed in the
arrays the compiled core (:mod:`planner._spacetime_core`) tests exactly against."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .. import _spacetime_core as core
from .lattice import CollisionModel

if TYPE_CHECKING:
    from .planner import PrioritizedPlanner


class _Reservations:
    """The private obstacles of the robot being planned: the arrays the compiled core searches against."""

    def __init__(self, planner: PrioritizedPlanner, expected_steps: int) -> None:
        n = planner.n_robots
        self._p = planner
        cap = 1 << max(10, int(2 * expected_steps).bit_length())
        self.hkeys = np.full(cap, core.EMPTY, dtype=np.int64)
        self.hvals = np.empty(cap, dtype=np.int64)
        self.hcount = 0
        self.ent_robot = np.empty(max(16, expected_steps), dtype=np.int64)
        self.ent_next = np.empty_like(self.ent_robot)
        self.n_ent = 0
        self.rest_head = np.full(planner._n_buckets, -1, dtype=np.int64)
        self.rest_robot = np.empty(n, dtype=np.int64)
        self.rest_next = np.empty(n, dtype=np.int64)
        self.n_rest = 0
        self.tpos = np.empty((max(16, expected_steps + n), 2))
        self.n_pos = 0
        self.toff = np.zeros(n, dtype=np.int64)
        self.tK = np.zeros(n, dtype=np.int64)
        self.trad = np.array([r.radius for r in planner.scenario.robots], dtype=np.float64)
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
        p = self._p
        if p.mode is CollisionModel.MAPF:
            self.hcount += core.register_mapf(
                j, at, self.hkeys, self.hvals, self.rest_head, self.rest_robot, self.rest_next, self.n_rest,
                p._n_buckets,
            )  # fmt: skip
        else:
            self.hcount += core.register_disc(
                j, pos, self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.n_ent, self.rest_head,
                self.rest_robot, self.rest_next, self.n_rest, p._n_buckets, *p._bucket_grid,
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
        nbx, nby, bs, bo_x, bo_y = self._p._bucket_grid
        return (self._p._n_buckets, nbx, nby, bs, bo_x, bo_y, self._p._reach, self._p.margin, self.t_static)
