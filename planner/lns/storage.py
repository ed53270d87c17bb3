"""LNS's storage: every robot's trajectory at every lattice step (:class:`_Store`) and the reservation
tables built on it (:class:`_Table`)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .. import _lns_core as lcore
from .. import _spacetime_core as core
from ..errors import BudgetError
from ..limits import MAX_LATTICE_STEPS


# ---------------------------------------------------------------------------------------------- storage
class _Store:
    """Every robot's current trajectory at every lattice step, in buffers shared with the tables:
    positions ``tpos[toff[j] + k]`` and cells ``cells[toff[j] + k]`` for k = 0..tK[j]."""

    def __init__(self, n: int) -> None:
        self.tpos = np.empty((1024, 2))
        self.cells = np.empty(1024, dtype=np.int64)
        self.toff = np.zeros(n, dtype=np.int64)
        self.tK = np.zeros(n, dtype=np.int64)
        self.used = 0

    @property
    def live(self) -> int:
        return int((self.tK + 1).sum())

    def set(self, j: int, pos: npt.NDArray[np.float64], cells: npt.NDArray[np.int64]) -> None:
        k = len(pos)
        if self.used + k > len(self.cells):
            self._compact(k)
        self.tpos[self.used : self.used + k] = pos
        self.cells[self.used : self.used + k] = cells
        self.toff[j] = self.used
        self.tK[j] = k - 1
        self.used += k

    def _compact(self, extra: int) -> None:
        live = self.live
        if live + extra > MAX_LATTICE_STEPS:
            raise BudgetError("LNS's trajectory store (lattice steps of all robots)", live + extra, MAX_LATTICE_STEPS)
        cap = max(1024, 2 * (live + extra))
        tpos, cells = np.empty((cap, 2)), np.empty(cap, dtype=np.int64)
        off = 0
        for j in range(len(self.toff)):
            o, k = int(self.toff[j]), int(self.tK[j]) + 1
            tpos[off : off + k] = self.tpos[o : o + k]
            cells[off : off + k] = self.cells[o : o + k]
            self.toff[j] = off
            off += k
        self.tpos, self.cells, self.used = tpos, cells, off


class _Table:
    """Reserved trajectories of a set of robots, in one of the space-time core's two layouts: the MAPF
    (step, cell) → robot hash (``lists`` False) or hashed (step, bucket) lists of robots (``lists`` True;
    with one bucket per cell it also holds colliding plans)."""

    def __init__(self, lists: bool, grid: tuple, n_buckets: int, reach: float, margin: float, radii) -> None:
        self.lists = lists
        self.grid = grid  # (nbx, nby, bs, bo_x, bo_y)
        self.nb = n_buckets
        self.reach, self.margin = reach, margin
        self.trad = np.asarray(radii, dtype=np.float64)
        n = len(self.trad)
        self.hkeys = np.full(1024, core.EMPTY, dtype=np.int64)
        self.hvals = np.empty(1024, dtype=np.int64)
        self.ent_robot = np.empty(1024, dtype=np.int64)
        self.ent_next = np.empty(1024, dtype=np.int64)
        self.rest_head = np.full(n_buckets, -1, dtype=np.int64)
        self.rest_robot = np.empty(n, dtype=np.int64)
        self.rest_next = np.empty(n, dtype=np.int64)
        self.hcount = self.n_ent = self.n_rest = self.t_static = 0

    def build(self, store: _Store, members: npt.NDArray[np.int64]) -> None:
        live = store.live
        if self.hkeys.size < 4 * live:
            cap = 1 << int(8 * live).bit_length()
            self.hkeys, self.hvals = np.full(cap, core.EMPTY, dtype=np.int64), np.empty(cap, dtype=np.int64)
        if self.ent_robot.size < live:
            self.ent_robot, self.ent_next = np.empty(2 * live, dtype=np.int64), np.empty(2 * live, dtype=np.int64)
        self.hcount, self.n_ent, self.n_rest, self.t_static = (
            int(v)
            for v in lcore.build_table(
                self.lists,
                members,
                store.cells,
                store.tpos,
                store.toff,
                store.tK,
                self.hkeys,
                self.hvals,
                self.ent_robot,
                self.ent_next,
                self.rest_head,
                self.rest_robot,
                self.rest_next,
                self.nb,
                *self.grid,
            )
        )

    def add(self, store: _Store, j: int) -> None:
        o, K = int(store.toff[j]), int(store.tK[j])
        if 2 * (self.hcount + K + 1) > self.hkeys.size:
            self.hkeys, self.hvals = core.hrehash(
                self.hkeys, self.hvals, 1 << int(4 * (self.hcount + K + 1)).bit_length()
            )
        if self.n_ent + K > self.ent_robot.size:
            self.ent_robot = np.resize(self.ent_robot, 2 * (self.n_ent + K))
            self.ent_next = np.resize(self.ent_next, 2 * (self.n_ent + K))
        if self.lists:
            self.hcount += core.register_disc(
                j, store.tpos[o : o + K + 1], self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.n_ent,
                self.rest_head, self.rest_robot, self.rest_next, self.n_rest, self.nb, *self.grid,
            )  # fmt: skip
            self.n_ent += K
        else:
            self.hcount += core.register_mapf(
                j, store.cells[o : o + K + 1], self.hkeys, self.hvals, self.rest_head, self.rest_robot,
                self.rest_next, self.n_rest, self.nb,
            )  # fmt: skip
        self.n_rest += 1
        self.t_static = max(self.t_static, K)

    def arrays(self, store: _Store) -> tuple:
        return (
            self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.rest_head, self.rest_robot, self.rest_next,
            store.tpos, store.toff, store.tK, self.trad,
        )  # fmt: skip

    def params(self) -> tuple:
        return (self.nb, *self.grid, self.reach, self.margin, self.t_static)
