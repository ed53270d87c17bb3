"""Compiled core of safe interval path planning (SIPP) in MAPF mode: LNS's fast replanner.

Private: use :class:`planner.sipp.SafeIntervalTable`. SIPP (Phillips & Likhachev, ICRA 2011), as MAPF-LNS2
(Li et al., AAAI 2022) replans a neighbourhood: a robot searches over (cell, safe interval) states instead of
(cell, step) states, where a safe interval is a maximal run of steps in which no other robot holds the cell.
Arriving earlier in an interval is never worse (the robot can wait there until it ends), so a state keeps its
earliest arrival, and a wait is folded into the move that ends it. The search is A* on the arrival step with
the exact backward distance as heuristic, so it returns the earliest arrival exactly as the space-time A* of
:mod:`planner._spacetime_core` does, over far fewer states when the others' paths leave long free runs.

MAPF mode only (4-connected unit moves, unit steps, cell centres; see :mod:`planner._spacetime_core`): two
robots collide exactly on a vertex conflict (same cell at the same step) or a swap (exchanging cells during
one step). Goal holding: a robot rests at its goal for ever after arriving, so it may finish only in the
goal's last safe interval, and only if no robot rests there for good.

The reservation table is dense and incremental (no rebuild per neighbourhood): for every padded cell c and
step k < T, ``code[c, k]`` is 0 when nobody holds c at k, else 1 + the direction index of the holder's next
move (``WAIT_CODE`` for a wait), so a swap test is one lookup; ``bits[c, k >> 6]`` holds the same occupancy as
a bit set, so the next free or held step is found 64 steps at a time. A robot resting at its goal g from
step K on is ``rest_from[g] = K`` (``rest_robot[g]`` the robot), for every later step. Every robot's path
is added (:func:`occupy`) and removed (:func:`vacate`) in time linear in its length; removing is exact because
a collision-free plan holds every (cell, step) at most once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._spacetime_core import (
    EMPTY,
    FOUND,
    GOAL_NEVER_FREE,
    INF_STEPS,
    LIMIT,
    NO_PATH,
    _grow,
    _heap_pop,
    _heap_push,
    _move_allowed,
    hget,
    hput,
    hrehash,
)
from .grid import neighbour

WAIT_CODE = 9  # code of a holder that waits (1 + a direction index for a move, 0 for a free slot)
_ONE = np.uint64(1)
_B = np.int64(20)  # heap key: f, then the largest t + h first, then the least h (< 2^20 each)
_BMAX = (np.int64(1) << _B) - np.int64(1)
_ALL = np.uint64(0xFFFFFFFFFFFFFFFF)


# ---------------------------------------------------------------------------------------------- bit sets
@njit(cache=True, inline="always")
def _ctz(x):
    """Index of the lowest set bit of ``x`` (a non-zero uint64)."""
    n = 0
    if (x & np.uint64(0xFFFFFFFF)) == 0:
        n += 32
        x >>= np.uint64(32)
    if (x & np.uint64(0xFFFF)) == 0:
        n += 16
        x >>= np.uint64(16)
    if (x & np.uint64(0xFF)) == 0:
        n += 8
        x >>= np.uint64(8)
    if (x & np.uint64(0xF)) == 0:
        n += 4
        x >>= np.uint64(4)
    if (x & np.uint64(0x3)) == 0:
        n += 2
        x >>= np.uint64(2)
    if (x & _ONE) == 0:
        n += 1
    return n


@njit(cache=True, inline="always")
def _msb(x):
    """Index of the highest set bit of ``x`` (a non-zero uint64)."""
    n = 0
    if x >> np.uint64(32):
        n += 32
        x >>= np.uint64(32)
    if x >> np.uint64(16):
        n += 16
        x >>= np.uint64(16)
    if x >> np.uint64(8):
        n += 8
        x >>= np.uint64(8)
    if x >> np.uint64(4):
        n += 4
        x >>= np.uint64(4)
    if x >> np.uint64(2):
        n += 2
        x >>= np.uint64(2)
    if x >> _ONE:
        n += 1
    return n


@njit(cache=True, inline="always")
def _next_held(bits, c, t):
    """The first step >= t at which somebody moving holds cell c (INF_STEPS: none)."""
    nw = bits.shape[1]
    w = t >> 6
    if w >= nw:
        return INF_STEPS
    x = bits[c, w] & (_ALL << np.uint64(t & 63))
    while x == 0:
        w += 1
        if w >= nw:
            return INF_STEPS
        x = bits[c, w]
    return w * 64 + _ctz(x)


@njit(cache=True, inline="always")
def _next_unheld(bits, c, t):
    """The first step >= t at which nobody moving holds cell c."""
    nw = bits.shape[1]
    w = t >> 6
    if w >= nw:
        return t
    x = ~bits[c, w] & (_ALL << np.uint64(t & 63))
    while x == 0:
        w += 1
        if w >= nw:
            return w * 64
        x = ~bits[c, w]
    return w * 64 + _ctz(x)


@njit(cache=True, inline="always")
def _prev_held(bits, c, t):
    """The last step < t at which somebody moving holds cell c (-1: none)."""
    if t <= 0:
        return -1
    nw = bits.shape[1]
    w = (t - 1) >> 6
    if w >= nw:
        w = nw - 1
        x = bits[c, w]
    else:
        x = bits[c, w] & (_ALL >> np.uint64(63 - ((t - 1) & 63)))
    while x == 0:
        w -= 1
        if w < 0:
            return -1
        x = bits[c, w]
    return w * 64 + _msb(x)


@njit(cache=True, inline="always")
def _last_held(bits, c):
    """The last step at which somebody moving holds cell c (-1: never)."""
    for w in range(bits.shape[1] - 1, -1, -1):
        x = bits[c, w]
        if x != 0:
            return w * 64 + _msb(x)
    return -1


@njit(cache=True, inline="always")
def _interval(bits, rest_from, c, t):
    """The safe interval ``(lo, hi)`` of cell c that contains step t or is the first after it (hi inclusive,
    INF_STEPS: unbounded); ``lo`` is INF_STEPS when there is none (a robot rests there for good first).
    ``lo`` is the interval's own first step (it names the search state), possibly before t."""
    lo = _next_unheld(bits, c, t)
    end = rest_from[c]
    if lo >= end:
        return INF_STEPS, INF_STEPS
    if lo == t:
        lo = _prev_held(bits, c, t) + 1
    nxt = _next_held(bits, c, lo)
    hi = min(nxt, end)
    return lo, (hi - 1 if hi < INF_STEPS else INF_STEPS)


@njit(cache=True, inline="always")
def _order(f, h, t):
    """Heap key: f; among equal f (a plateau of goal holding: the robot must not finish before the last
    robot passes its goal, so every state with t + h <= g_from has f = g_from) the least slack left to burn
    first (the largest t + h: measured fewer expansions than later steps or nearer the goal first), then
    nearer the goal."""
    return (f << np.int64(2 * _B)) + ((_BMAX - min(t + h, _BMAX)) << _B) + min(h, _BMAX)


@njit(cache=True, inline="always")
def _swap(code, wp, u, v, t):
    """Somebody moves from v to u during step t -> t+1."""
    if t >= code.shape[1]:
        return False
    m = code[v, t]
    return m != 0 and m != WAIT_CODE and neighbour(v, m - 1, wp) == u


# ---------------------------------------------------------------------------------------------- table
@njit(cache=True, nogil=True)
def occupy(code, bits, rest_from, rest_robot, cells, j, wp):
    """Reserve robot ``j`` at padded cell ``cells[k]`` for k = 0..K (``code`` has more than K columns), then
    resting at ``cells[K]`` for good."""
    K = cells.size - 1
    for k in range(K):
        c = cells[k]
        nxt = cells[k + 1]
        m = WAIT_CODE
        if nxt != c:
            for d in range(8):
                if neighbour(c, d, wp) == nxt:
                    m = d + 1
                    break
        code[c, k] = m
        bits[c, k >> 6] |= _ONE << np.uint64(k & 63)
    g = cells[K]
    rest_from[g] = K
    rest_robot[g] = j


@njit(cache=True, nogil=True)
def vacate(code, bits, rest_from, rest_robot, cells, j):
    """Remove robot ``j``'s reservation of :func:`occupy` (the same ``cells``)."""
    K = cells.size - 1
    for k in range(K):
        c = cells[k]
        code[c, k] = 0
        bits[c, k >> 6] &= ~(_ONE << np.uint64(k & 63))
    g = cells[K]
    if rest_robot[g] == j:
        rest_from[g] = INF_STEPS
        rest_robot[g] = -1


@njit(cache=True, nogil=True)
def occupy_all(code, bits, rest_from, rest_robot, at_all, toff, tK, members, wp):
    """:func:`occupy` for every robot of ``members`` (cells ``at_all[toff[j] : toff[j] + tK[j] + 1]``)."""
    for a in range(members.size):
        j = members[a]
        o = toff[j]
        occupy(code, bits, rest_from, rest_robot, at_all[o : o + tK[j] + 1], j, wp)


# ---------------------------------------------------------------------------------------------- search
@njit(cache=True, nogil=True)
def sipp(kind, wp, dirs, start, goal, h, code, bits, rest_from, max_expansions, max_arrival):
    """Earliest-arrival collision-free path from ``start`` (at step 0) to ``goal`` against the table,
    arriving by step ``max_arrival`` (states whose admissible f exceeds it are not generated: exact), then
    resting at the goal for good. ``h`` ``(>= ncp,)`` is the exact step distance to the goal.

    A move from a state into a neighbour's safe intervals generates the first interval it can reach and a
    *continuation* entry whose key bounds the later ones from below (their arrival is at least its step); the
    continuation generates the next interval only when it is popped. A crowded cell has many intervals, and
    an unbounded interval at the robot's cell reaches all of them: most are never needed.

    Returns ``(status, nodes, steps, expansions)``: FOUND / NO_PATH / GOAL_NEVER_FREE / LIMIT; on FOUND the
    action end points from (start, 0) to (goal, arrival), a wait of several steps being one action.
    """
    empty = np.zeros(0, dtype=np.int64)
    if rest_from[goal] < INF_STEPS:
        return GOAL_NEVER_FREE, empty, empty, 0
    g_from = _last_held(bits, goal) + 1  # goal holding: finish only after the last robot passing there
    lo0, hi0 = _interval(bits, rest_from, start, 0)
    f0 = max(h[start], g_from)
    if lo0 != 0 or h[start] >= INF_STEPS or f0 > max_arrival:
        return NO_PATH, empty, empty, 0
    nn = kind.size
    cap = 1024
    # A node is a state (cell, interval) reached at step nd_t (the earliest found), its interval ending at
    # nd_hi; or a continuation (nd_cont): the move from state nd_par into cell nd_cell's intervals from step
    # nd_t on, arriving by step nd_hi.
    nd_cell = np.empty(cap, dtype=np.int64)
    nd_t = np.empty(cap, dtype=np.int64)
    nd_hi = np.empty(cap, dtype=np.int64)
    nd_par = np.empty(cap, dtype=np.int64)
    nd_cont = np.zeros(cap, dtype=np.uint8)
    nd_closed = np.zeros(cap, dtype=np.uint8)
    skeys = np.full(2 * cap, EMPTY, dtype=np.int64)  # (interval start, cell) -> state node
    svals = np.empty(2 * cap, dtype=np.int64)
    hkeys = np.empty(cap, dtype=np.int64)
    hsubs = np.empty(cap, dtype=np.int64)
    hvals = np.empty(cap, dtype=np.int64)
    task_v = np.empty(8, dtype=np.int64)
    task_a = np.empty(8, dtype=np.int64)
    nd_cell[0] = start
    nd_t[0] = 0
    nd_hi[0] = hi0
    nd_par[0] = -1
    n_nodes = 1
    hput(skeys, svals, start, 0)
    hsize = _heap_push(hkeys, hsubs, hvals, 0, _order(f0, h[start], 0), start, 0)
    expansions = 0
    while hsize > 0:
        x, hsize = _heap_pop(hkeys, hsubs, hvals, hsize)
        if nd_closed[x]:
            continue
        nd_closed[x] = 1
        n_tasks = 0
        if nd_cont[x]:
            task_v[0] = nd_cell[x]
            task_a[0] = nd_t[x]
            n_tasks = 1
            latest = nd_hi[x]
            x = nd_par[x]  # the state the move leaves
            u = nd_cell[x]
        else:
            u = nd_cell[x]
            t = nd_t[x]
            hi_u = nd_hi[x]
            if u == goal and hi_u >= INF_STEPS:  # the goal's last interval: it starts at g_from or later
                nodes, steps = _path(nd_cell, nd_t, nd_par, x)
                return FOUND, nodes, steps, expansions
            if expansions >= max_expansions:
                return LIMIT, empty, empty, expansions
            expansions += 1
            latest = hi_u + 1 if hi_u < INF_STEPS else INF_STEPS  # the last arrival at a neighbour
            for d in dirs:
                v = _move_allowed(kind, wp, u, d)
                if v >= 0 and h[v] < INF_STEPS:
                    task_v[n_tasks] = v
                    task_a[n_tasks] = t + 1
                    n_tasks += 1
        for q in range(n_tasks):
            v = task_v[q]
            a = task_a[q]
            lo, hi = _interval(bits, rest_from, v, a)
            if lo > latest:
                continue
            arr = max(a, lo)
            last = min(hi, latest)
            while arr <= last and _swap(code, wp, u, v, arr - 1):
                arr += 1
            if n_nodes + 2 > cap:
                cap *= 2
                nd_cell = _grow(nd_cell, cap)
                nd_t = _grow(nd_t, cap)
                nd_hi = _grow(nd_hi, cap)
                nd_par = _grow(nd_par, cap)
                nd_cont = _grow(nd_cont, cap)
                nd_closed = _grow(nd_closed, cap)
                nd_cont[n_nodes:] = 0
                nd_closed[n_nodes:] = 0
                hkeys = _grow(hkeys, cap)
                hsubs = _grow(hsubs, cap)
                hvals = _grow(hvals, cap)
                skeys, svals = hrehash(skeys, svals, 2 * cap)
            if arr <= last:
                f = max(arr + h[v], g_from)  # arr + max(h, g_from - arr): it cannot finish before g_from
                if f > max_arrival:
                    continue  # later intervals arrive later still
                key = lo * nn + v
                old = hget(skeys, svals, key)
                # an earlier arrival in an interval may come after a later one was expanded (f ties under
                # goal holding, broken towards later steps): it reopens the state, keeping it exact
                if old < 0 or nd_t[old] > arr:
                    y = n_nodes
                    n_nodes += 1
                    nd_cell[y] = v
                    nd_t[y] = arr
                    nd_hi[y] = hi
                    nd_par[y] = x
                    hput(skeys, svals, key, y)
                    if old >= 0:
                        nd_closed[old] = 1  # superseded by the earlier arrival: never expand it again
                    hsize = _heap_push(hkeys, hsubs, hvals, hsize, _order(f, h[v], arr), key, y)
            if hi >= INF_STEPS or hi + 2 > latest:
                continue
            a2 = hi + 2  # hi + 1 is held: the next interval starts at hi + 2 or later
            f2 = max(a2 + h[v], g_from)
            if f2 > max_arrival:
                continue
            y = n_nodes
            n_nodes += 1
            nd_cell[y] = v
            nd_t[y] = a2
            nd_hi[y] = latest
            nd_par[y] = x
            nd_cont[y] = 1
            hsize = _heap_push(hkeys, hsubs, hvals, hsize, _order(f2, h[v], a2), -1 - y, y)
    return NO_PATH, empty, empty, expansions


@njit(cache=True, inline="always")
def _path(nd_cell, nd_t, nd_par, x):
    """The action end points of node x's path: a wait before a move becomes its own action."""
    n = 0
    y = x
    while y >= 0:
        p = nd_par[y]
        n += 1 if p < 0 or nd_t[y] - 1 == nd_t[p] else 2
        y = p
    nodes = np.empty(n, dtype=np.int64)
    steps = np.empty(n, dtype=np.int64)
    i = n - 1
    y = x
    while y >= 0:
        p = nd_par[y]
        nodes[i] = nd_cell[y]
        steps[i] = nd_t[y]
        i -= 1
        if p >= 0 and nd_t[y] - 1 != nd_t[p]:  # it waited at its parent's cell until the step before
            nodes[i] = nd_cell[p]
            steps[i] = nd_t[y] - 1
            i -= 1
        y = p
    return nodes, steps


# ---------------------------------------------------------------------------------------------- groups
@njit(cache=True, nogil=True)
def occupy_group(code, bits, rest_from, rest_robot, cells, off, ids, wp):
    """:func:`occupy` for robot ``ids[a]`` at ``cells[off[a] : off[a + 1]]``, for every a."""
    for a in range(ids.size):
        occupy(code, bits, rest_from, rest_robot, cells[off[a] : off[a + 1]], ids[a], wp)


@njit(cache=True, nogil=True)
def vacate_group(code, bits, rest_from, rest_robot, cells, off, ids):
    """:func:`vacate` for robot ``ids[a]`` at ``cells[off[a] : off[a + 1]]``, for every a."""
    for a in range(ids.size):
        vacate(code, bits, rest_from, rest_robot, cells[off[a] : off[a + 1]], ids[a])


@njit(cache=True, inline="always")
def _step_cells(nodes, steps):
    """The cell held at every step 0..arrival of an action path ``(nodes, steps)``."""
    out = np.empty(steps[-1] + 1, dtype=np.int64)
    for a in range(nodes.size - 1):
        for k in range(steps[a], steps[a + 1]):
            out[k] = nodes[a]
    out[steps[-1]] = nodes[-1]
    return out


@njit(cache=True, inline="always")
def _append(buf, n, values):
    if n + values.size > buf.size:
        buf = _grow(buf, 2 * (n + values.size))
    buf[n : n + values.size] = values
    return buf


@njit(cache=True, inline="always")
def _still_free(code, bits, rest_from, wp, cells):
    """Whether a path (its cell at every step, then resting at its last cell) collides with nobody in the table
    up to its arrival: no vertex conflict with a moving or resting robot, no swap. (Whether somebody passes
    its goal later is the caller's test.)"""
    K = cells.size - 1
    nw = bits.shape[1]
    for k in range(K + 1):
        c = cells[k]
        if rest_from[c] <= k:
            return False
        if (k >> 6) < nw and (bits[c, k >> 6] >> np.uint64(k & 63)) & _ONE:
            return False
        if k < K and cells[k + 1] != c and _swap(code, wp, c, cells[k + 1], k):
            return False
    return True


@njit(cache=True, nogil=True)
def replan_group(
    kinds, hs, wp, dirs, code, bits, rest_from, rest_robot, order, starts, goals, lbs, old_cells, old_off, soc,
    budget, max_expansions, restore,
):  # fmt: skip
    """Replan the robots ``order`` one after the other against the table, as an LNS neighbourhood: remove
    their reservations (``old_cells[old_off[a] : old_off[a + 1]]``, robot ``order[a]``), then give each its
    earliest collision-free path (:func:`sipp`; ``kinds[a]``, ``hs[a]``, ``starts[a]``, ``goals[a]`` its
    cell codes, heuristic, start and goal cell, ``lbs[a]`` its arrival alone) and reserve it before the next.
    With ``soc`` the arrivals must sum to at most ``budget``: each search is bounded by what the robots after
    it need at least (exact pruning). No arrival beyond the table's horizon is searched for. Stops at the first
    robot without a path.

    A robot whose old path is still free and arrives at the earliest step any path could (its distance, or the
    last time somebody passes its goal) keeps it without a search: SIPP would find the same arrival (not
    necessarily the same path or length). Under goal holding that search is a plateau of equal f, the most
    expensive kind.

    Returns ``(done, nodes, steps, node_off, cells, cell_off, reused)``: the first ``done`` robots of ``order``
    were replanned and are reserved in the table (the others' reservations stay removed); robot ``order[a]``'s
    action path is ``nodes[node_off[a] : node_off[a + 1]]`` (steps alike; empty when ``reused[a]``: it keeps its
    old path) and its cell at every step ``cells[cell_off[a] : cell_off[a + 1]]``. With ``restore`` the table
    is put back as it was before returning (the new paths removed, the old ones reserved again), else the
    caller does so (:func:`vacate_group`, :func:`occupy_group`) when it keeps the old paths.
    """
    n = order.size
    vacate_group(code, bits, rest_from, rest_robot, old_cells, old_off, order)
    last_step = code.shape[1] - 1
    rest = 0
    for a in range(n):
        rest += lbs[a]
    used = 0
    nodes_out = np.empty(64 * n, dtype=np.int64)
    steps_out = np.empty(64 * n, dtype=np.int64)
    cells_out = np.empty(64 * n, dtype=np.int64)
    node_off = np.zeros(n + 1, dtype=np.int64)
    cell_off = np.zeros(n + 1, dtype=np.int64)
    reused = np.zeros(n, dtype=np.uint8)
    done = 0
    for a in range(n):
        rest -= lbs[a]
        limit = budget - used - rest if soc else INF_STEPS
        limit = min(limit, last_step)
        if limit < lbs[a]:
            break
        old = old_cells[old_off[a] : old_off[a + 1]]
        goal = goals[a]
        arrival = old.size - 1
        if rest_from[goal] >= INF_STEPS and arrival == max(hs[a, starts[a]], _last_held(bits, goal) + 1):
            if arrival <= limit and _still_free(code, bits, rest_from, wp, old):
                occupy(code, bits, rest_from, rest_robot, old, order[a], wp)
                cells_out = _append(cells_out, cell_off[a], old)
                node_off[a + 1] = node_off[a]
                cell_off[a + 1] = cell_off[a] + old.size
                reused[a] = 1
                used += arrival
                done += 1
                continue
        status, nodes, steps, _ = sipp(
            kinds[a], wp, dirs, starts[a], goals[a], hs[a], code, bits, rest_from, max_expansions, limit
        )
        if status != FOUND:
            break
        cells = _step_cells(nodes, steps)
        occupy(code, bits, rest_from, rest_robot, cells, order[a], wp)
        nodes_out = _append(nodes_out, node_off[a], nodes)
        steps_out = _append(steps_out, node_off[a], steps)
        cells_out = _append(cells_out, cell_off[a], cells)
        node_off[a + 1] = node_off[a] + nodes.size
        cell_off[a + 1] = cell_off[a] + cells.size
        used += steps[-1]
        done += 1
    if restore:
        vacate_group(code, bits, rest_from, rest_robot, cells_out, cell_off[: done + 1], order[:done])
        occupy_group(code, bits, rest_from, rest_robot, old_cells, old_off, order, wp)
    return done, nodes_out, steps_out, node_off, cells_out, cell_off, reused


@njit(cache=True, nogil=True)
def groups_collide(cells_a, off_a, cells_b, off_b):
    """Whether a path of group a collides with one of group b (per-step cells, each robot resting at its last
    cell for good): a vertex conflict, or a swap."""
    for a in range(off_a.size - 1):
        pa = cells_a[off_a[a] : off_a[a + 1]]
        ka = pa.size - 1
        for b in range(off_b.size - 1):
            pb = cells_b[off_b[b] : off_b[b + 1]]
            kb = pb.size - 1
            end = max(ka, kb)
            for k in range(end + 1):
                x = pa[min(k, ka)]
                y = pb[min(k, kb)]
                if x == y:
                    return True
                if k < end:
                    x2 = pa[min(k + 1, ka)]
                    y2 = pb[min(k + 1, kb)]
                    if x != x2 and x == y2 and y == x2:
                        return True
    return False
