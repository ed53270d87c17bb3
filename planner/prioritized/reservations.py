"""The private obstacles of the robot being planned: the higher-priority robots' trajectories, filed in the
arrays the compiled core (:mod:`planner._reservations_core`) tests exactly against."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .. import _reservations_core as core
from .. import _trajectory_core as trajectory_core
from ..errors import BudgetError
from ..limits import MAX_LATTICE_STEPS
from .lattice import _STEP_EPS, CollisionModel

if TYPE_CHECKING:
    from ..result import Trajectory
    from .planner import PrioritizedPlanner


def _check_budget(planner: PrioritizedPlanner, steps: int) -> None:
    if steps > MAX_LATTICE_STEPS:
        s = planner.scenario
        slow = min(s.robots, key=lambda r: r.speed)
        raise BudgetError(
            "the space-time reservation table (lattice steps of all robots' trajectories)",
            steps,
            MAX_LATTICE_STEPS,
            hint=f"a lattice step of {planner.time_step:.3g} s (the fastest robot's); robot {slow.id!r} at "
            f"{slow.speed:g} m/s takes {round(s.grid.resolution / (slow.speed * planner.time_step))} of them a cell",
        )


class _Reservations:
    """The private obstacles of the robot being planned: the arrays the compiled core searches against."""

    def __init__(self, planner: PrioritizedPlanner, expected_steps: int, least_steps: int = 0) -> None:
        """Room for ``expected_steps`` positions; BudgetError when the trajectories to reserve need
        ``least_steps`` (their shortest arrivals, in lattice steps) beyond ``MAX_LATTICE_STEPS``."""
        n = planner.n_robots
        self._p = planner
        _check_budget(planner, least_steps)
        expected_steps = min(expected_steps, MAX_LATTICE_STEPS)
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

    def _grow(self, steps: int, pieces: int) -> None:
        """Room for ``steps`` more positions (hash keys) and ``pieces`` more entries."""
        _check_budget(self._p, self.n_pos + steps)
        if 2 * (self.hcount + steps) > self.hkeys.size:
            cap = 1 << int(4 * (self.hcount + steps)).bit_length()
            self.hkeys, self.hvals = core.hrehash(self.hkeys, self.hvals, cap)
        if self.n_ent + pieces > self.ent_robot.size:
            size = 2 * (self.n_ent + pieces)
            self.ent_robot = np.resize(self.ent_robot, size)
            self.ent_next = np.resize(self.ent_next, size)
        if self.n_pos + steps > len(self.tpos):
            self.tpos = np.resize(self.tpos, (2 * (self.n_pos + steps), 2))

    def add(self, j: int, pos: npt.NDArray[np.float64], at: npt.NDArray[np.int64]) -> None:
        """Reserve robot ``j``'s trajectory: positions ``(K+1, 2)`` and nodes ``(K+1,)`` at every step."""
        k = len(pos) - 1
        self._grow(k + 1, k)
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

    def add_trajectories(self, trajectories: Mapping[int, Trajectory]) -> None:
        """Reserve given trajectories (robot index → trajectory from t = 0, resting at its last sample), each
        sampled at the lattice steps up to its last sample's time (linear in between), all in one pass: the
        same table as :meth:`add` of those samples robot by robot."""
        if not trajectories:
            return
        p = self._p
        js = np.fromiter(trajectories, dtype=np.int64, count=len(trajectories))
        samples = np.concatenate([tr.samples for tr in trajectories.values()])
        off = np.zeros(len(js) + 1, dtype=np.int64)
        np.cumsum([len(tr.samples) for tr in trajectories.values()], out=off[1:])
        pos_off = trajectory_core.steps_to_sample(samples, off, p.time_step, _STEP_EPS)
        steps = int(pos_off[-1])
        self._grow(steps, steps - len(js))
        pos = self.tpos[self.n_pos : self.n_pos + steps]
        trajectory_core.sample_steps(samples, off, p.time_step, pos, pos_off)
        (ox, oy), res = p.scenario.grid.origin, p.scenario.grid.resolution
        self.hcount += core.register_many(
            js, pos, pos_off, p.mode.kernel_mode, p._wp, float(ox), float(oy), float(res), self.hkeys, self.hvals,
            self.ent_robot, self.ent_next, self.n_ent, self.rest_head, self.rest_robot, self.rest_next, self.n_rest,
            p._n_buckets, *p._bucket_grid,
        )  # fmt: skip
        k = np.diff(pos_off) - 1
        self.toff[js] = self.n_pos + pos_off[:-1]
        self.tK[js] = k
        self.n_pos += steps
        if p.mode is not CollisionModel.MAPF:
            self.n_ent += steps - len(js)
        self.n_rest += len(js)
        self.t_static = max(self.t_static, int(k.max()))

    def arrays(self) -> tuple:
        return (
            self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.rest_head, self.rest_robot,
            self.rest_next, self.tpos, self.toff, self.tK, self.trad,
        )  # fmt: skip

    def params(self) -> tuple:
        nbx, nby, bs, bo_x, bo_y = self._p._bucket_grid
        return (self._p._n_buckets, nbx, nby, bs, bo_x, bo_y, self._p._reach, self._p.margin, self.t_static)
