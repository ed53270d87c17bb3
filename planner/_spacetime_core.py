"""Compiled core of space-time prioritized planning: A* on the time-expanded grid against private obstacles.

Private: use :mod:`planner.prioritized`. Everything lives in arrays owned by the caller (no jitclass, so
that ``cache=True`` works). The entry points release the GIL (``nogil``): ``auto`` runs its members in threads.

Graph. Nodes are the padded cells of a robot's inflated :class:`~planner.costgrid.CostGrid` (the conventions
of :mod:`planner.grid`: padded index, cell codes, no corner cutting; ``wp`` the padded width, ``ncp`` the
number of padded cells) plus two virtual nodes: ``ncp``
(the exact start point, when it is not a cell centre) and ``ncp + 1`` (the exact goal point, likewise). Time
is a lattice of step τ; an action takes a whole number of steps: a wait takes 1, a move in direction ``d``
takes ``msteps[d]`` (straight or diagonal, never faster than the robot's speed), start→centre and
centre→goal take ``start_steps`` and ``goal_steps``. A state is (node, k); its cost is k, the time, so A* minimises the
arrival step (Hart, Nilsson & Raphael 1968; the time-expanded formulation of Silver 2005, "Cooperative
pathfinding", with private obstacles as in Erdmann & Lozano-Pérez 1987).

Terrain and turns (:func:`astar_cost`). When the slope or turn weights of f_pp are active, a state's cost is
instead the path-planning cost in seconds: a wait costs its time, a grid move in direction d entered with
heading h costs ``len_d / v + scale · edge_cost(a1=0)`` — the travel time at cruise speed plus the α2-weighted
slope and α3-weighted turn terms of the very edge cost D* Lite uses (:func:`planner._dstar_core.edge_cost`),
``scale = 1 / (α1 · v)`` converting f_pp's metres into seconds. So with nobody in the way a robot's path
minimises f_pp exactly as D* Lite's does. The exact start → centre and centre → goal pieces cost their time
(they are in every path). With α3 > 0 the state carries the heading of the last move (9 values, "none" at the
start; waits keep it). MAPF mode and plans without those weights keep the unit-cost time search.

Reservations (the higher-priority robots' trajectories) are stored as positions at every lattice step
``tpos[toff[j] + k]`` for k = 0..K_j (K_j its arrival step; it rests at its goal afterwards, forever).
Once every reserved robot rests (k >= t_static) the world is static, so states with k >= t_static are
merged per node: the search space is finite and a failure is exact ("no plan against these obstacles").

Two collision models, both exact in continuous time:

* mode 0 (MAPF): unit moves of one step, 4-connected, cell centres, and r_i + r_j + margin <= res/√2 for
  every pair. Then two discs collide exactly on a vertex conflict (same cell at the same step) or a swap
  (two robots exchanging cells in one step): two such linear motions between lattice points otherwise stay
  at least res/√2 apart (perpendicular following). A hash of (step, cell) → robot is the whole table.
* mode 1 (disc): each lattice piece of a candidate move (a linear motion over one step) is tested against
  the pieces of nearby reserved robots by the closest approach of two linear motions, with distance
  r_i + r_j + margin. Reserved robots are indexed by (step, bucket of B×B cells) in a hash of linked lists,
  plus a per-bucket list of robots resting at their goals.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._dstar_core import edge_cost
from .grid import (
    FREE,
    NO_HEADING,
    cuts_corner,
    jit_cell_centre,
    jit_move_length,
    jit_padded_cell,
    jit_padded_index,
    neighbour,
)

INF_STEPS = np.int64(1) << np.int64(40)
EMPTY = np.int64(-1)
_MULT = np.uint64(0x9E3779B97F4A7C15)
_SHIFT = np.uint64(29)
_TIE_BITS = np.int64(24)  # heap key: f, then later steps first (k < 2^24 steps)
_TIE_MAX = (np.int64(1) << _TIE_BITS) - np.int64(1)

FOUND, NO_PATH, GOAL_NEVER_FREE, LIMIT = 0, 1, 2, 3
MODE_MAPF, MODE_DISC = 0, 1


# ---------------------------------------------------------------------------------------------- hash
@njit(cache=True, inline="always")
def _slot(key, mask):
    h = np.uint64(key) * _MULT
    h ^= h >> _SHIFT
    return np.int64(h & np.uint64(mask))


@njit(cache=True, nogil=True)
def hget(keys, vals, key):
    """Value stored under ``key`` (>= 0) in an open-addressing table, or -1."""
    mask = keys.size - 1
    i = _slot(key, mask)
    while True:
        kk = keys[i]
        if kk == key:
            return vals[i]
        if kk == EMPTY:
            return EMPTY
        i = (i + 1) & mask


@njit(cache=True, nogil=True)
def hput(keys, vals, key, val):
    """Store ``val`` under ``key``; returns 1 when the key is new (the caller keeps the load below 1/2)."""
    mask = keys.size - 1
    i = _slot(key, mask)
    while True:
        kk = keys[i]
        if kk == key:
            vals[i] = val
            return 0
        if kk == EMPTY:
            keys[i] = key
            vals[i] = val
            return 1
        i = (i + 1) & mask


@njit(cache=True, nogil=True)
def hrehash(keys, vals, capacity):
    """The same table in ``capacity`` (a power of two) slots."""
    nk = np.full(capacity, EMPTY, dtype=np.int64)
    nv = np.empty(capacity, dtype=vals.dtype)
    for i in range(keys.size):
        if keys[i] != EMPTY:
            hput(nk, nv, keys[i], vals[i])
    return nk, nv


# ---------------------------------------------------------------------------------------------- geometry
@njit(cache=True, inline="always")
def node_xy(n, ncp, wp, ox, oy, res, sx, sy, gx, gy):
    if n == ncp:
        return sx, sy
    if n == ncp + 1:
        return gx, gy
    r, c = jit_padded_cell(n, wp)
    return jit_cell_centre(r, c, ox, oy, res)


@njit(cache=True, inline="always")
def lerp(a, b, s, m):
    """Position after ``s`` of ``m`` steps from ``a`` to ``b``; exactly ``b`` at the end (no drift)."""
    if s >= m:
        return b
    return a + (b - a) * (s / m)


@njit(cache=True, inline="always")
def _too_close(ax0, ay0, ax1, ay1, bx0, by0, bx1, by1, dist):
    """Closest approach of two linear motions over the same interval is below ``dist``."""
    dx = ax0 - bx0
    dy = ay0 - by0
    ex = (ax1 - bx1) - dx
    ey = (ay1 - by1) - dy
    ee = ex * ex + ey * ey
    u = 0.0
    if ee > 0.0:
        u = -(dx * ex + dy * ey) / ee
        if u < 0.0:
            u = 0.0
        elif u > 1.0:
            u = 1.0
    qx = dx + u * ex
    qy = dy + u * ey
    return qx * qx + qy * qy < dist * dist


# ---------------------------------------------------------------------------------------------- reservations
@njit(cache=True, nogil=True)
def register_mapf(j, cells, hkeys, hvals, rest_head, rest_robot, rest_next, n_rest, nb):
    """Mode 0: robot ``j`` is at padded cell ``cells[k]`` at step k = 0..K, then rests at ``cells[K]``.
    Returns the number of new hash keys."""
    added = 0
    for k in range(cells.size):
        added += hput(hkeys, hvals, k * nb + cells[k], j)
    g = cells[cells.size - 1]
    rest_robot[n_rest] = j
    rest_next[n_rest] = rest_head[g]
    rest_head[g] = n_rest
    return added


@njit(cache=True, inline="always")
def _cell_of(x, origin, size, n):
    """Index of the interval of ``size`` holding ``x``, clamped to 0..n-1."""
    return min(max(math.floor((x - origin) / size), 0), n - 1)


@njit(cache=True, inline="always")
def _bucket(x, y, bo_x, bo_y, bs, nbx, nby):
    return _cell_of(y, bo_y, bs, nby) * nbx + _cell_of(x, bo_x, bs, nbx)


@njit(cache=True, nogil=True)
def register_disc(
    j, pos, hkeys, hvals, ent_robot, ent_next, n_ent, rest_head, rest_robot, rest_next, n_rest,
    nb, nbx, nby, bs, bo_x, bo_y,
):  # fmt: skip
    """Mode 1: robot ``j`` moves through ``pos`` (K+1, 2), one row a step. Its piece of step k is filed under
    the bucket of ``pos[k]``; from step K on it rests in the bucket of ``pos[K]``. Returns new hash keys."""
    added = 0
    K = pos.shape[0] - 1
    for k in range(K):
        key = k * nb + _bucket(pos[k, 0], pos[k, 1], bo_x, bo_y, bs, nbx, nby)
        head = hget(hkeys, hvals, key)
        ent_robot[n_ent] = j
        ent_next[n_ent] = head
        added += hput(hkeys, hvals, key, n_ent)
        n_ent += 1
    b = _bucket(pos[K, 0], pos[K, 1], bo_x, bo_y, bs, nbx, nby)
    rest_robot[n_rest] = j
    rest_next[n_rest] = rest_head[b]
    rest_head[b] = n_rest
    return added


@njit(cache=True, nogil=True)
def register_many(
    js, pos, pos_off, mode, wp, ox, oy, res, hkeys, hvals, ent_robot, ent_next, n_ent, rest_head, rest_robot,
    rest_next, n_rest, nb, nbx, nby, bs, bo_x, bo_y,
):  # fmt: skip
    """Robots ``js[a]`` at positions ``pos[pos_off[a]:pos_off[a + 1]]`` (one row a step), filed in turn as
    :func:`register_mapf` (``mode`` 0: at the padded cells holding those positions) or :func:`register_disc`
    would. Returns the number of new hash keys."""
    added = 0
    for a in range(js.size):
        p = pos[pos_off[a] : pos_off[a + 1]]
        if mode == MODE_MAPF:
            cells = np.empty(p.shape[0], dtype=np.int64)
            for k in range(p.shape[0]):
                col = np.int64(math.floor((p[k, 0] - ox) / res))
                row = np.int64(math.floor((p[k, 1] - oy) / res))
                cells[k] = jit_padded_index(row, col, wp)
            added += register_mapf(js[a], cells, hkeys, hvals, rest_head, rest_robot, rest_next, n_rest + a, nb)
        else:
            added += register_disc(
                js[a], p, hkeys, hvals, ent_robot, ent_next, n_ent, rest_head, rest_robot, rest_next, n_rest + a,
                nb, nbx, nby, bs, bo_x, bo_y,
            )  # fmt: skip
            n_ent += p.shape[0] - 1
    return added


@njit(cache=True, nogil=True)
def _vertex_free(v, t, hkeys, hvals, rest_head, rest_robot, rest_next, tK, nb, t_static):
    """Mode 0: nobody reserved padded cell ``v`` at step ``t`` (including robots resting there)."""
    if t <= t_static and hget(hkeys, hvals, t * nb + v) >= 0:
        return False
    e = rest_head[v]
    while e >= 0:
        if tK[rest_robot[e]] <= t:
            return False
        e = rest_next[e]
    return True


@njit(cache=True, nogil=True)
def _no_swap(u, v, k, hkeys, hvals, nb, t_static):
    """Mode 0: nobody moves from ``v`` to ``u`` during step k → k+1."""
    if k + 1 > t_static:
        return True
    a = hget(hkeys, hvals, k * nb + v)
    if a < 0:
        return True
    return hget(hkeys, hvals, (k + 1) * nb + u) != a


@njit(cache=True, inline="always")
def record(rec, n_rec, j):
    """Append robot ``j`` to the growing id buffer ``rec`` holding ``n_rec`` ids; returns ``(rec, n_rec)``."""
    if n_rec == rec.size:
        rec = _grow(rec, 2 * rec.size)
    rec[n_rec] = j
    return rec, n_rec + 1


@njit(cache=True, inline="always")
def disc_hits(x0, y0, x1, y1, k, ri, skip, res_arrays, res_params, rec, n_rec):
    """Mode 1: the reserved robots other than ``skip`` (moving or resting) that the disc of radius ``ri`` moving
    linearly from (x0, y0) to (x1, y1) during step k → k+1 comes closer to than r_i + r_j + margin: the one scan
    of the (step, bucket) lists and the resting lists. With ``rec`` None it stops at the first such robot (a
    test: numba prunes the recording); otherwise it appends every one to ``rec``. Returns ``(count, rec,
    n_rec)``."""
    hkeys, hvals, ent_robot, ent_next, rest_head, rest_robot, rest_next, tpos, toff, tK, trad = res_arrays
    nb, nbx, nby, bs, bo_x, bo_y, reach, margin, t_static = res_params
    c = 0
    out = rec  # ``rec`` itself is never rebound, so that numba can prune the recording when it is None
    bx0 = _cell_of(min(x0, x1) - reach, bo_x, bs, nbx)
    bx1 = _cell_of(max(x0, x1) + reach, bo_x, bs, nbx)
    by0 = _cell_of(min(y0, y1) - reach, bo_y, bs, nby)
    by1 = _cell_of(max(y0, y1) + reach, bo_y, bs, nby)
    for by in range(by0, by1 + 1):
        for bx in range(bx0, bx1 + 1):
            b = by * nbx + bx
            if k < t_static:
                e = hget(hkeys, hvals, k * nb + b)
                while e >= 0:
                    j = ent_robot[e]
                    if j != skip:
                        o = toff[j]
                        k1 = min(k + 1, tK[j])
                        if _too_close(
                            x0, y0, x1, y1, tpos[o + k, 0], tpos[o + k, 1], tpos[o + k1, 0], tpos[o + k1, 1],
                            ri + trad[j] + margin,
                        ):  # fmt: skip
                            c += 1
                            if rec is None:
                                return c, out, n_rec
                            out, n_rec = record(out, n_rec, j)
                    e = ent_next[e]
            e = rest_head[b]
            while e >= 0:
                j = rest_robot[e]
                if j != skip and tK[j] <= k:
                    g = toff[j] + tK[j]
                    if _too_close(
                        x0, y0, x1, y1, tpos[g, 0], tpos[g, 1], tpos[g, 0], tpos[g, 1], ri + trad[j] + margin
                    ):
                        c += 1
                        if rec is None:
                            return c, out, n_rec
                        out, n_rec = record(out, n_rec, j)
                e = rest_next[e]
    return c, out, n_rec


@njit(cache=True, nogil=True)
def piece_free(x0, y0, x1, y1, k, ri, res_arrays, res_params):
    """Mode 1: the disc of radius ``ri`` moving linearly from (x0, y0) to (x1, y1) during step k → k+1 keeps
    r_i + r_j + margin from every reserved robot j (moving or resting)."""
    return disc_hits(x0, y0, x1, y1, k, ri, -1, res_arrays, res_params, None, 0)[0] == 0


@njit(cache=True, nogil=True)
def goal_free_from(mode, goal_node, gx, gy, ri, res_arrays, res_params):
    """The first step from which a robot resting at its goal for good meets nobody; INF_STEPS when a
    resting robot is in the way forever."""
    nb = res_params[0]
    t_static = res_params[8]
    if mode == MODE_MAPF:
        hkeys, hvals, rest_head = res_arrays[0], res_arrays[1], res_arrays[4]
        if rest_head[goal_node] >= 0:
            return INF_STEPS
        for k in range(t_static, -1, -1):
            if hget(hkeys, hvals, k * nb + goal_node) >= 0:
                return k + 1
        return 0
    if not piece_free(gx, gy, gx, gy, t_static, ri, res_arrays, res_params):
        return INF_STEPS
    for k in range(t_static - 1, -1, -1):
        if not piece_free(gx, gy, gx, gy, k, ri, res_arrays, res_params):
            return k + 1
    return 0


@njit(cache=True, nogil=True)
def _action_free(mode, u, v, ux, uy, vx, vy, k, m, ri, res_arrays, res_params):
    """The action u → v (a wait when u == v) over steps k .. k+m collides with no reserved robot."""
    if mode == MODE_MAPF:
        hkeys, hvals, rest_head, rest_robot, rest_next, tK = (
            res_arrays[0],
            res_arrays[1],
            res_arrays[4],
            res_arrays[5],
            res_arrays[6],
            res_arrays[9],
        )
        nb = res_params[0]
        t_static = res_params[8]
        if not _vertex_free(v, k + 1, hkeys, hvals, rest_head, rest_robot, rest_next, tK, nb, t_static):
            return False
        return u == v or _no_swap(u, v, k, hkeys, hvals, nb, t_static)
    for s in range(m):
        if not piece_free(
            lerp(ux, vx, s, m), lerp(uy, vy, s, m), lerp(ux, vx, s + 1, m), lerp(uy, vy, s + 1, m),
            k + s, ri, res_arrays, res_params,
        ):  # fmt: skip
            return False
    return True


# ---------------------------------------------------------------------------------------------- heaps
@njit(cache=True, inline="always")
def _before(k1, s1, k2, s2):
    return k1 < k2 or (k1 == k2 and s1 < s2)


@njit(cache=True, nogil=True)
def _heap_push(keys, subs, vals, n, key, sub, val):
    """Binary heap ordered by (key, sub); distinct (key, sub) pairs make the pop order independent of the
    heap's history, so pruning entries never changes which of equal-cost paths is found."""
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if not _before(key, sub, keys[p], subs[p]):
            break
        keys[i] = keys[p]
        subs[i] = subs[p]
        vals[i] = vals[p]
        i = p
    keys[i] = key
    subs[i] = sub
    vals[i] = val
    return n + 1


@njit(cache=True, nogil=True)
def _heap_pop(keys, subs, vals, n):
    top = vals[0]
    n -= 1
    if n > 0:
        key = keys[n]
        sub = subs[n]
        val = vals[n]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= n:
                break
            if c + 1 < n and _before(keys[c + 1], subs[c + 1], keys[c], subs[c]):
                c += 1
            if not _before(keys[c], subs[c], key, sub):
                break
            keys[i] = keys[c]
            subs[i] = subs[c]
            vals[i] = vals[c]
            i = c
        keys[i] = key
        subs[i] = sub
        vals[i] = val
    return top, n


@njit(cache=True, inline="always")
def _key(f, k):
    """Heap key: f, then later steps first (deeper nodes; ties of f are common with an exact heuristic)."""
    return (f << _TIE_BITS) + (_TIE_MAX - min(k, _TIE_MAX))


@njit(cache=True, nogil=True)
def _grow(a, n):
    b = np.empty(n, dtype=a.dtype)
    b[: a.size] = a
    return b


@njit(cache=True, inline="always")
def _move_allowed(kind, wp, u, d):
    """The padded cell a grid move from free cell u in direction d reaches, if it stays on free cells and cuts
    no blocked corner; -1 otherwise."""
    v = neighbour(u, d, wp)
    if kind[v] != FREE or cuts_corner(kind, wp, u, d):
        return -1
    return v


# ---------------------------------------------------------------------------------------------- heuristic
@njit(cache=True, nogil=True)
def backward_steps(kind, wp, dirs, msteps, goal_cell, goal_steps):
    """``(ncp,)`` int64 exact number of steps from every padded cell to the goal (INF_STEPS: unreachable),
    with moves of ``msteps[d]`` steps and ``goal_steps`` steps from the goal cell's centre to the exact goal."""
    n = kind.size
    dist = np.full(n, INF_STEPS, dtype=np.int64)
    keys = np.empty(n * 8 + 1, dtype=np.int64)
    subs = np.empty(n * 8 + 1, dtype=np.int64)
    vals = np.empty(n * 8 + 1, dtype=np.int64)
    dist[goal_cell] = goal_steps
    size = _heap_push(keys, subs, vals, 0, goal_steps, goal_cell, goal_cell)
    while size > 0:
        du = keys[0]
        u, size = _heap_pop(keys, subs, vals, size)
        if du > dist[u]:
            continue
        for d in dirs:
            v = _move_allowed(kind, wp, u, d)  # moves are symmetric: the reverse move has the same cells
            if v < 0:
                continue
            nd = du + msteps[d]
            if nd < dist[v]:
                dist[v] = nd
                size = _heap_push(keys, subs, vals, size, nd, v, v)
    return dist


@njit(cache=True, nogil=True)
def backward_cost(kind, slope, wp, dirs, res, a2, inv_speed, scale, goal_cell, goal_cost):
    """``(ncp,)`` float64 least cost (s, see :func:`astar_cost`) from every padded cell to the goal without turn
    costs (INF: unreachable): an admissible, consistent heuristic of the terrain-weighted search. The slope
    term is symmetric in u and v, so the backward search prices every move as the forward one."""
    n = kind.size
    dist = np.full(n, np.inf)
    keys = np.empty(n * 8 + 1, dtype=np.float64)
    subs = np.empty(n * 8 + 1, dtype=np.int64)
    vals = np.empty(n * 8 + 1, dtype=np.int64)
    dist[goal_cell] = goal_cost
    size = _heap_push(keys, subs, vals, 0, goal_cost, goal_cell, goal_cell)
    while size > 0:
        du = keys[0]
        u, size = _heap_pop(keys, subs, vals, size)
        if du > dist[u]:
            continue
        for d in dirs:
            v = _move_allowed(kind, wp, u, d)
            if v < 0:
                continue
            nd = du + _move_cost(kind, slope, wp, u, d, NO_HEADING, res, a2, 0.0, inv_speed, scale)
            if nd < dist[v]:
                dist[v] = nd
                size = _heap_push(keys, subs, vals, size, nd, v, v)
    return dist


@njit(cache=True, inline="always")
def _move_cost(kind, slope, wp, u, d, h, res, a2, a3, inv_speed, scale):
    """Cost (s) of the grid move from ``u`` in direction ``d`` entered with heading ``h``: the travel time at
    cruise speed plus ``scale`` times f_pp's slope and turn terms of the same edge."""
    length = jit_move_length(d, res)
    extra = edge_cost(kind, slope, wp, u, d, h, res, 1.0, 0.0, a2, a3)  # ρ: never added, u→v is allowed
    return length * inv_speed + scale * extra


# ---------------------------------------------------------------------------------------------- search
@njit(cache=True, nogil=True)
def astar(
    kind, wp, dirs, msteps, ox, oy, res,
    start_node, start_cell, start_steps, goal_cell, goal_node, goal_steps, sx, sy, gx, gy, ri, h,
    mode, res_arrays, res_params, max_expansions, max_arrival, k0,
):  # fmt: skip
    """Earliest-arrival path of one robot against the reservations, arriving by step ``max_arrival``
    (states whose admissible f exceeds it are not generated: a bound, exact). The robot waits at its start
    for the first ``k0`` steps (a delayed robot, in plan repair); the path then begins with that wait.

    Returns ``(status, nodes, steps, expansions, length)``: status FOUND / NO_PATH / GOAL_NEVER_FREE / LIMIT;
    on FOUND, ``nodes`` and ``steps`` (int64) are the action end points from (start, 0) to (goal, arrival)
    and ``length`` the metres driven.
    """
    status, nodes, steps, expansions, length, _ = astar_cost(
        kind, wp, dirs, msteps, ox, oy, res,
        start_node, start_cell, start_steps, goal_cell, goal_node, goal_steps, sx, sy, gx, gy, ri, h,
        mode, res_arrays, res_params, max_expansions, max_arrival, k0,
        False, _NO_SLOPE, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, _NO_COST,
    )  # fmt: skip
    return status, nodes, steps, expansions, length


_NO_SLOPE = np.zeros(1)
_NO_COST = np.zeros(1)


@njit(cache=True, nogil=True)
def astar_cost(
    kind, wp, dirs, msteps, ox, oy, res,
    start_node, start_cell, start_steps, goal_cell, goal_node, goal_steps, sx, sy, gx, gy, ri, h,
    mode, res_arrays, res_params, max_expansions, max_arrival, k0,
    weighted, slope, a2, a3, inv_speed, scale, tau, step_cost, hc,
):  # fmt: skip
    """:func:`astar`, and with ``weighted`` the terrain- and turn-weighted search of the module docstring:
    the least-cost path (s) arriving by step ``max_arrival``.

    Weighted arguments: ``slope`` ``(ncp,)`` the padded per-cell slope; ``a2``, ``a3`` f_pp's slope and turn
    weights; ``inv_speed`` 1/v; ``scale`` 1/(α1·v); ``tau`` the step (s), the cost of a wait step and of a
    lattice step of the virtual start/goal moves; ``step_cost`` a lower bound of the cost of any action per
    lattice step (s); ``hc`` ``(ncp + 2,)`` the admissible cost-to-go of :func:`backward_cost`. ``h`` (steps)
    stays the bound's time heuristic.

    Returns ``(status, nodes, steps, expansions, length, cost)``: as :func:`astar`, and the path's cost (its
    arrival step, or its weighted cost in s).
    """
    ncp = kind.size
    nn = ncp + 2
    nh = 9 if weighted and a3 != 0.0 else 1
    t_static = res_params[8]
    empty = np.zeros(0, dtype=np.int64)
    g_from = goal_free_from(mode, goal_node, gx, gy, ri, res_arrays, res_params)
    if g_from >= INF_STEPS:
        return GOAL_NEVER_FREE, empty, empty, 0, 0.0, 0.0
    if k0 > 0:
        x0, y0 = node_xy(start_node, ncp, wp, ox, oy, res, sx, sy, gx, gy)
        for s in range(k0):  # one step at a time: the MAPF test checks one step
            if not _action_free(mode, start_node, start_node, x0, y0, x0, y0, s, 1, ri, res_arrays, res_params):
                return NO_PATH, empty, empty, 0, 0.0, 0.0
    cap = 1024
    nd_node = np.empty(cap, dtype=np.int64)
    nd_k = np.empty(cap, dtype=np.int64)
    nd_g = np.empty(cap, dtype=np.float64)  # the cost: k (time search) or seconds (weighted)
    nd_head = np.empty(cap, dtype=np.int64)  # heading of the last move (weighted, with turn costs)
    nd_par = np.empty(cap, dtype=np.int64)
    nd_moved = np.empty(cap, dtype=np.int64)  # steps spent moving: among equal arrivals, prefer waiting
    nd_closed = np.zeros(cap, dtype=np.uint8)
    skeys = np.full(2 * cap, EMPTY, dtype=np.int64)
    svals = np.empty(2 * cap, dtype=np.int64)
    hkeys = np.empty(cap, dtype=np.float64)  # exact for the time search's integer keys (f < 2^29 steps)
    hsubs = np.empty(cap, dtype=np.int64)
    hvals = np.empty(cap, dtype=np.int64)
    succ = np.empty(10, dtype=np.int64)
    succ_m = np.empty(10, dtype=np.int64)
    succ_d = np.empty(10, dtype=np.int64)  # the grid direction of a move, -1 for a wait or a virtual move
    n_nodes = 1
    nd_node[0] = start_node
    nd_k[0] = k0
    nd_g[0] = k0 * tau if weighted else np.float64(k0)  # an initial wait costs its time
    nd_head[0] = NO_HEADING
    nd_par[0] = -1
    nd_moved[0] = 0
    hput(skeys, svals, (min(k0, t_static) * nn + start_node) * nh + (NO_HEADING if nh > 1 else 0), 0)
    if weighted:
        key0 = nd_g[0] + max(hc[start_node], (g_from - k0) * step_cost)
    else:
        key0 = np.float64(_key(k0 + max(h[start_node], g_from - k0), k0))
    hsize = _heap_push(hkeys, hsubs, hvals, 0, key0, start_node, 0)
    expansions = 0
    while hsize > 0:
        x, hsize = _heap_pop(hkeys, hsubs, hvals, hsize)
        if nd_closed[x]:
            continue
        u = nd_node[x]
        k = nd_k[x]
        hu = nd_head[x] if nh > 1 else 0
        if hget(skeys, svals, (min(k, t_static) * nn + u) * nh + hu) != x:
            continue
        nd_closed[x] = 1
        if u == goal_node and k >= g_from:
            n = 1 if k0 > 0 else 0
            y = x
            while y >= 0:
                n += 1
                y = nd_par[y]
            nodes = np.empty(n, dtype=np.int64)
            steps = np.empty(n, dtype=np.int64)
            y = x
            for i in range(n - 1, -1, -1):
                if y < 0:  # the initial wait of a delayed robot
                    nodes[i] = start_node
                    steps[i] = 0
                    break
                nodes[i] = nd_node[y]
                steps[i] = nd_k[y]
                y = nd_par[y]
            length = 0.0
            px, py = node_xy(nodes[0], ncp, wp, ox, oy, res, sx, sy, gx, gy)
            for i in range(1, n):
                qx, qy = node_xy(nodes[i], ncp, wp, ox, oy, res, sx, sy, gx, gy)
                length += math.sqrt((qx - px) ** 2 + (qy - py) ** 2)
                px, py = qx, qy
            return FOUND, nodes, steps, expansions, length, nd_g[x]
        if expansions >= max_expansions:
            return LIMIT, empty, empty, expansions, 0.0, 0.0
        expansions += 1
        # Successors: wait, then the moves.
        ns = 0
        if u != ncp + 1:
            succ[ns] = u
            succ_m[ns] = 1
            succ_d[ns] = -1
            ns += 1
        if u == ncp:
            succ[ns] = start_cell
            succ_m[ns] = start_steps
            succ_d[ns] = -1
            ns += 1
        elif u < ncp:
            for d in dirs:
                v = _move_allowed(kind, wp, u, d)
                if v >= 0:
                    succ[ns] = v
                    succ_m[ns] = msteps[d]
                    succ_d[ns] = d
                    ns += 1
            if u == goal_cell and goal_node == ncp + 1 and k + goal_steps >= g_from:
                succ[ns] = ncp + 1
                succ_m[ns] = goal_steps
                succ_d[ns] = -1
                ns += 1
        ux, uy = node_xy(u, ncp, wp, ox, oy, res, sx, sy, gx, gy)
        for a in range(ns):
            v = succ[a]
            if h[v] >= INF_STEPS:
                continue
            k2 = k + succ_m[a]
            f = k2 + max(h[v], g_from - k2)  # it cannot finish before its goal is free: still consistent
            if f > max_arrival:
                continue
            d = succ_d[a]
            if weighted:
                if d >= 0:
                    g2 = nd_g[x] + _move_cost(kind, slope, wp, u, d, nd_head[x], res, a2, a3, inv_speed, scale)
                    head2 = d
                else:
                    g2 = nd_g[x] + succ_m[a] * tau
                    head2 = nd_head[x]
                fkey = g2 + max(hc[v], (g_from - k2) * step_cost)
            else:
                g2 = np.float64(k2)
                head2 = NO_HEADING
                fkey = np.float64(_key(f, k2))
            key = (min(k2, t_static) * nn + v) * nh + (head2 if nh > 1 else 0)
            old = hget(skeys, svals, key)
            moved = nd_moved[x] + (0 if v == u else succ_m[a])
            if old >= 0 and (nd_g[old] < g2 or (nd_g[old] == g2 and (nd_moved[old] <= moved or nd_closed[old]))):
                continue
            vx, vy = node_xy(v, ncp, wp, ox, oy, res, sx, sy, gx, gy)
            if not _action_free(mode, u, v, ux, uy, vx, vy, k, succ_m[a], ri, res_arrays, res_params):
                continue
            if n_nodes == cap:
                cap *= 2
                nd_node = _grow(nd_node, cap)
                nd_k = _grow(nd_k, cap)
                nd_g = _grow(nd_g, cap)
                nd_head = _grow(nd_head, cap)
                nd_par = _grow(nd_par, cap)
                nd_moved = _grow(nd_moved, cap)
                nd_closed = _grow(nd_closed, cap)
                nd_closed[n_nodes:] = 0
                hkeys = _grow(hkeys, cap)
                hsubs = _grow(hsubs, cap)
                hvals = _grow(hvals, cap)
                skeys, svals = hrehash(skeys, svals, 2 * cap)
            y = n_nodes
            n_nodes += 1
            nd_node[y] = v
            nd_k[y] = k2
            nd_g[y] = g2
            nd_head[y] = head2
            nd_par[y] = x
            nd_moved[y] = moved
            hput(skeys, svals, key, y)
            # then fewer steps spent moving (among equal arrivals, prefer waiting), then the node: a total order
            hsize = _heap_push(hkeys, hsubs, hvals, hsize, fkey, moved * nn + v, y)
    return NO_PATH, empty, empty, expansions, 0.0, 0.0


@njit(cache=True, nogil=True)
def expand_path(nodes, steps, ncp, wp, ox, oy, res, sx, sy, gx, gy):
    """Positions ``(K+1, 2)`` and nodes ``(K+1,)`` at every lattice step of a path of action end points."""
    K = steps[steps.size - 1]
    pos = np.empty((K + 1, 2))
    at = np.empty(K + 1, dtype=np.int64)
    for a in range(nodes.size - 1):
        x0, y0 = node_xy(nodes[a], ncp, wp, ox, oy, res, sx, sy, gx, gy)
        x1, y1 = node_xy(nodes[a + 1], ncp, wp, ox, oy, res, sx, sy, gx, gy)
        m = steps[a + 1] - steps[a]
        for s in range(m):
            pos[steps[a] + s, 0] = lerp(x0, x1, s, m)
            pos[steps[a] + s, 1] = lerp(y0, y1, s, m)
            at[steps[a] + s] = nodes[a]
    x1, y1 = node_xy(nodes[nodes.size - 1], ncp, wp, ox, oy, res, sx, sy, gx, gy)
    pos[K, 0] = x1
    pos[K, 1] = y1
    at[K] = nodes[nodes.size - 1]
    return pos, at
