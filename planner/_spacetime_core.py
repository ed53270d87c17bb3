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

Reservations (the higher-priority robots' trajectories) and the two exact collision models, mode 0 (MAPF:
vertex and swap conflicts) and mode 1 (discs: the closest approach of two linear motions), are
:mod:`planner._reservations_core`'s. Once every reserved robot rests (k >= t_static) the world is static, so
states with k >= t_static are merged per node: the search space is finite and a failure is exact ("no plan
against these obstacles").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._dstar_core import edge_cost

# The reservation table's kernels and constants, re-exported: the LNS, SIPP, LaCAM and PIBT cores import them
# from here.
from ._reservations_core import EMPTY as EMPTY
from ._reservations_core import INF_STEPS as INF_STEPS
from ._reservations_core import MODE_DISC as MODE_DISC
from ._reservations_core import MODE_MAPF as MODE_MAPF
from ._reservations_core import _action_free, goal_free_from
from ._reservations_core import _bucket as _bucket
from ._reservations_core import _grow as _grow
from ._reservations_core import _too_close as _too_close
from ._reservations_core import disc_hits as disc_hits
from ._reservations_core import hget as hget
from ._reservations_core import hput as hput
from ._reservations_core import hrehash as hrehash
from ._reservations_core import lerp as lerp
from ._reservations_core import record as record
from ._reservations_core import register_disc as register_disc
from ._reservations_core import register_mapf as register_mapf
from .grid import FREE, NO_HEADING, cuts_corner, jit_cell_centre, jit_move_length, jit_padded_cell, neighbour

_TIE_BITS = np.int64(24)  # heap key: f, then later steps first (k < 2^24 steps)
_TIE_MAX = (np.int64(1) << _TIE_BITS) - np.int64(1)

FOUND, NO_PATH, GOAL_NEVER_FREE, LIMIT = 0, 1, 2, 3


# ---------------------------------------------------------------------------------------------- geometry
@njit(cache=True, inline="always")
def node_xy(n, ncp, wp, ox, oy, res, sx, sy, gx, gy):
    if n == ncp:
        return sx, sy
    if n == ncp + 1:
        return gx, gy
    r, c = jit_padded_cell(n, wp)
    return jit_cell_centre(r, c, ox, oy, res)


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
    unit = True
    for d in dirs:
        unit &= msteps[d] == 1
    if unit:  # every move one step: breadth-first, the same distances without a heap
        queue = np.empty(n, dtype=np.int64)
        dist[goal_cell] = goal_steps
        queue[0] = goal_cell
        head, tail = 0, 1
        while head < tail:
            u = queue[head]
            head += 1
            for d in dirs:
                v = _move_allowed(kind, wp, u, d)
                if v >= 0 and dist[v] == INF_STEPS:
                    dist[v] = dist[u] + 1
                    queue[tail] = v
                    tail += 1
        return dist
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


@njit(cache=True, nogil=True, parallel=True)
def backward_steps_many(kind, wp, dirs, msteps, goal_cells, goal_steps, out):
    """``out[i]`` = :func:`backward_steps` to goal ``goal_cells[i]`` (robots of one clearance and speed), one
    search per robot spread over the cores (rows are independent: the result does not depend on it)."""
    for i in prange(goal_cells.size):
        out[i] = backward_steps(kind, wp, dirs, msteps, goal_cells[i], goal_steps[i])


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
