"""Compiled core of large neighbourhood search: batch reservation tables and collision-counting A*.

Private: use :mod:`planner.lns`. Built on :mod:`planner._spacetime_core` (same graph, lattice, hash, heaps,
registration and collision geometry); this module only adds what LNS needs on top:

* ``build_table``: register many robots' trajectories in one call (a table is rebuilt for every
  neighbourhood, without the robots being replanned).
* ``piece_hits``: how many reserved robots a lattice piece (one step of linear motion) collides with, under
  the same exact rules as the space-time planner: in MAPF mode a vertex conflict (same cell at step k+1)
  or a swap (two robots exchanging cells during k → k+1); in disc mode the closest approach of the two
  linear motions below r_i + r_j + margin. The table is the disc layout of the core (hash of (step,
  bucket) → linked list of robots, plus per-bucket lists of robots resting at their goals), with one bucket
  per cell in MAPF mode, so several robots may hold the same cell at the same step (a colliding plan).
* ``soft_astar``: the space-time A* of MAPF-LNS2's initial solution and repair (Li et al., AAAI 2022):
  a path minimising first the number of collisions with the reserved robots (counted per step and robot,
  resting at the goal forever included), then the arrival step.
* ``robot_hits``: the robots one trajectory collides with (the collision graph of LNS2).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._spacetime_core import (
    EMPTY,
    FOUND,
    INF_STEPS,
    LIMIT,
    MODE_MAPF,
    NO_PATH,
    _bucket,
    _grow,
    _heap_pop,
    _heap_push,
    _key,
    _move_allowed,
    disc_hits,
    hget,
    hput,
    lerp,
    node_xy,
    record,
    register_disc,
    register_mapf,
)

_C_SHIFT = np.int64(48)  # heap key: collisions above _key(f, k) (< 2^48)
_C_MAX = (np.int64(1) << np.int64(14)) - np.int64(1)


# ---------------------------------------------------------------------------------------------- tables
@njit(cache=True, nogil=True)
def build_table(
    lists, members, at_all, tpos, toff, tK, hkeys, hvals, ent_robot, ent_next, rest_head, rest_robot, rest_next,
    nb, nbx, nby, bs, bo_x, bo_y,
):  # fmt: skip
    """Clear the table and register the robots ``members``: MAPF hash layout (``lists`` False, cells
    ``at_all``) or the disc layout (positions ``tpos``). Returns ``(hash keys, entries, rests, t_static)``."""
    hkeys[:] = EMPTY
    rest_head[:] = -1
    hcount = 0
    n_ent = 0
    n_rest = 0
    t_static = 0
    for a in range(members.size):
        j = members[a]
        o = toff[j]
        K = tK[j]
        if lists:
            hcount += register_disc(
                j, tpos[o : o + K + 1], hkeys, hvals, ent_robot, ent_next, n_ent, rest_head, rest_robot,
                rest_next, n_rest, nb, nbx, nby, bs, bo_x, bo_y,
            )  # fmt: skip
            n_ent += K
        else:
            hcount += register_mapf(
                j, at_all[o : o + K + 1], hkeys, hvals, rest_head, rest_robot, rest_next, n_rest, nb
            )
        n_rest += 1
        t_static = max(t_static, K)
    return hcount, n_ent, n_rest, t_static


@njit(cache=True, nogil=True)
def visits(at_all, toff, tK, n_robots, n_cells):
    """CSR ``(ptr (n_cells+1,), robots)``: for every cell, the robots whose trajectory is in it at some step."""
    count = np.zeros(n_cells + 1, dtype=np.int64)
    last = np.full(n_cells, -1, dtype=np.int64)
    for j in range(n_robots):
        for k in range(tK[j] + 1):
            c = at_all[toff[j] + k]
            if last[c] != j:
                last[c] = j
                count[c + 1] += 1
    ptr = np.cumsum(count)
    out = np.empty(ptr[n_cells], dtype=np.int64)
    fill = ptr[:n_cells].copy()
    last[:] = -1
    for j in range(n_robots):
        for k in range(tK[j] + 1):
            c = at_all[toff[j] + k]
            if last[c] != j:
                last[c] = j
                out[fill[c]] = j
                fill[c] += 1
    return ptr, out


@njit(cache=True, nogil=True)
def late_passes(at_all, toff, tK, owner, lb):
    """``last[a]``: the last step at which another robot is in robot a's goal cell at or after a's earliest
    arrival ``lb[a]`` (-1: nobody passes it then). ``owner[c]``: the robot whose goal cell c is (-1: none)."""
    n = toff.size
    last = np.full(n, -1, dtype=np.int64)
    for j in range(n):
        o = toff[j]
        for t in range(tK[j] + 1):
            a = owner[at_all[o + t]]
            if a >= 0 and a != j and t >= lb[a] and t > last[a]:
                last[a] = t
    return last


# ---------------------------------------------------------------------------------------------- counting
@njit(cache=True, nogil=True)
def piece_hits(mode, x0, y0, x1, y1, k, ri, skip, A, P, rec, n_rec):
    """Collisions of the piece (x0, y0) → (x1, y1) during step k → k+1 with the table's robots other than
    ``skip``; their ids are appended to ``rec``. Returns ``(count, rec, n_rec)``."""
    if mode != MODE_MAPF:
        return disc_hits(x0, y0, x1, y1, k, ri, skip, A, P, rec, n_rec)
    hkeys, hvals, ent_robot, ent_next, rest_head, rest_robot, rest_next, tpos, toff, tK, _ = A
    nb, nbx, nby, bs, bo_x, bo_y, _, _, t_static = P
    c = 0
    bv = _bucket(x1, y1, bo_x, bo_y, bs, nbx, nby)
    if k + 1 < t_static:  # robots at the same cell at step k+1, still moving
        e = hget(hkeys, hvals, (k + 1) * nb + bv)
        while e >= 0:
            j = ent_robot[e]
            if j != skip:
                c += 1
                rec, n_rec = record(rec, n_rec, j)
            e = ent_next[e]
    e = rest_head[bv]
    while e >= 0:
        j = rest_robot[e]
        if j != skip and tK[j] <= k + 1:
            c += 1
            rec, n_rec = record(rec, n_rec, j)
        e = rest_next[e]
    bu = _bucket(x0, y0, bo_x, bo_y, bs, nbx, nby)
    if bu != bv and k < t_static:  # robots moving from our end cell to our start cell: a swap
        e = hget(hkeys, hvals, k * nb + bv)
        while e >= 0:
            j = ent_robot[e]
            if j != skip:
                q = toff[j] + min(k + 1, tK[j])
                if _bucket(tpos[q, 0], tpos[q, 1], bo_x, bo_y, bs, nbx, nby) == bu:
                    c += 1
                    rec, n_rec = record(rec, n_rec, j)
            e = ent_next[e]
    return c, rec, n_rec


@njit(cache=True, nogil=True)
def robot_hits(mode, j, pos, ri, A, P):
    """The robots (with repeats, one per colliding step) that robot ``j`` driving ``pos`` (K+1, 2) and then
    resting at ``pos[K]`` collides with, among the table's robots other than ``j``."""
    K = pos.shape[0] - 1
    rec = np.empty(16, dtype=np.int64)
    n_rec = 0
    for k in range(max(K, P[8]) + 1):
        a = min(k, K)
        b = min(k + 1, K)
        _, rec, n_rec = piece_hits(mode, pos[a, 0], pos[a, 1], pos[b, 0], pos[b, 1], k, ri, j, A, P, rec, n_rec)
    return rec[:n_rec].copy()


# ---------------------------------------------------------------------------------------------- search
@njit(cache=True, inline="always")
def _better(c1, k1, m1, c2, k2, m2, penalty):
    """State cost (collisions c, step k, steps moved m) 1 is below 2: lexicographic in (c, k, m), or in
    (k + penalty·c, m) when ``penalty`` > 0."""
    if penalty > 0:
        a = k1 + penalty * c1
        b = k2 + penalty * c2
        return a < b or (a == b and m1 < m2)
    return c1 < c2 or (c1 == c2 and (k1 < k2 or (k1 == k2 and m1 < m2)))


@njit(cache=True, inline="always")
def _soft_key(c, f, k, penalty):
    """Heap key: lexicographic (collisions, f, later steps first), or (f + penalty · c, later steps first);
    in penalty mode f already holds the least penalised cost of resting at the goal."""
    if penalty > 0:
        return _key(f + penalty * c, k)
    return (min(c, _C_MAX) << _C_SHIFT) + _key(f, k)


@njit(cache=True, inline="always")
def _lift(a0, g_free, best, tail, penalty):
    """The f of a state whose earliest arrival is ``a0``: at least g_free (lexicographic), or the least
    arrival + penalty · goal collisions over arrivals >= a0 (penalty mode)."""
    if penalty > 0:
        if a0 < best.size:
            return best[a0]
        return a0 + tail
    return max(a0, g_free)


@njit(cache=True, nogil=True)
def soft_astar(
    kind, wp, dirs, msteps, ox, oy, res,
    start_node, start_cell, start_steps, goal_cell, goal_node, goal_steps, sx, sy, gx, gy, ri, h,
    mode, A, P, skip, max_expansions, penalty, k0,
):  # fmt: skip
    """The path of one robot with the fewest collisions with the table's robots (then the earliest
    arrival); with ``penalty`` > 0 it minimises arrival + penalty · collisions instead (a faster, focused
    search). It waits at its start for the first ``k0`` steps (a perturbation of the repair). The graph,
    actions and the merging of states once the table is static are those of
    :func:`planner._spacetime_core.astar`.

    Returns ``(status, nodes, steps, expansions, length, collisions)``: FOUND (always, unless the goal is
    unreachable, NO_PATH, or the limit is hit, LIMIT).
    """
    ncp = kind.size
    nn = ncp + 2
    t_static = P[8]
    empty = np.zeros(0, dtype=np.int64)
    rec = np.empty(16, dtype=np.int64)
    fut = np.zeros(t_static + 1, dtype=np.int64)  # collisions of resting at the goal from step k on
    fut[t_static], rec, _ = piece_hits(mode, gx, gy, gx, gy, t_static, ri, skip, A, P, rec, 0)
    for k in range(t_static - 1, -1, -1):
        c, rec, _ = piece_hits(mode, gx, gy, gx, gy, k, ri, skip, A, P, rec, 0)
        fut[k] = fut[k + 1] + c
    # From g_free on, resting at the goal meets only what rests there for good: a path with no more
    # collisions than it has so far cannot arrive earlier, so f = max(k + h, g_free) stays a lower bound
    # of (collisions, arrival) in the lexicographic order (as g_from in the collision-free A*). It must be
    # tight: a bound one step short leaves a plateau of equal f that the search would exhaust.
    g_free = t_static
    while g_free > 0 and fut[g_free - 1] == fut[t_static]:
        g_free -= 1
    if mode == MODE_MAPF and g_free > 0:
        g_free += 1  # the arriving move meets the vertex conflicts of resting there during its last step
    # Penalty mode: arriving at a costs a + penalty · (collisions so far + at least lo[a]) with lo[a] the
    # collisions of resting at the goal from a on (from a - 1 in MAPF mode, as above); best[a0] is the least
    # of that over arrivals a >= a0 (a suffix minimum; beyond the table, a0 + penalty · fut[t_static]).
    nb_ = t_static + 3
    best = np.empty(nb_, dtype=np.int64)
    for a in range(nb_ - 1, -1, -1):
        lo = fut[min(a, t_static)]
        if mode == MODE_MAPF and a >= 1:
            lo = fut[min(a - 1, t_static)]
        best[a] = a + penalty * lo
        if a + 1 < nb_ and best[a + 1] < best[a]:
            best[a] = best[a + 1]
    tail = penalty * fut[t_static]
    cap = 1024
    nd_node = np.empty(cap, dtype=np.int64)  # -1: a terminal entry (rest at the goal from its parent on)
    nd_k = np.empty(cap, dtype=np.int64)
    nd_par = np.empty(cap, dtype=np.int64)
    nd_moved = np.empty(cap, dtype=np.int64)
    nd_c = np.empty(cap, dtype=np.int64)
    nd_closed = np.zeros(cap, dtype=np.uint8)
    skeys = np.full(2 * cap, EMPTY, dtype=np.int64)
    svals = np.empty(2 * cap, dtype=np.int64)
    hkeys = np.empty(cap, dtype=np.int64)
    hsubs = np.empty(cap, dtype=np.int64)
    hvals = np.empty(cap, dtype=np.int64)
    succ = np.empty(10, dtype=np.int64)
    succ_m = np.empty(10, dtype=np.int64)
    sx0, sy0 = node_xy(start_node, ncp, wp, ox, oy, res, sx, sy, gx, gy)
    c0 = 0
    for k in range(k0):
        c, rec, _ = piece_hits(mode, sx0, sy0, sx0, sy0, k, ri, skip, A, P, rec, 0)
        c0 += c
    n_nodes = 1
    nd_node[0] = start_node
    nd_k[0] = 0
    nd_par[0] = -1
    nd_moved[0] = 0
    nd_c[0] = 0
    x0 = 0
    if k0 > 0:
        n_nodes = 2
        nd_node[1] = start_node
        nd_k[1] = k0
        nd_par[1] = 0
        nd_moved[1] = 0
        nd_c[1] = c0
        nd_closed[0] = 1
        x0 = 1
    hput(skeys, svals, min(k0, t_static) * nn + start_node, x0)
    f0 = _lift(k0 + h[start_node], g_free, best, tail, penalty)
    hsize = _heap_push(hkeys, hsubs, hvals, 0, _soft_key(c0, f0, k0, penalty), start_node, x0)
    expansions = 0
    while hsize > 0:
        x, hsize = _heap_pop(hkeys, hsubs, hvals, hsize)
        if nd_closed[x]:
            continue
        u = nd_node[x]
        k = nd_k[x]
        if u == -1:
            p = nd_par[x]
            n = 0
            y = p
            while y >= 0:
                n += 1
                y = nd_par[y]
            nodes = np.empty(n, dtype=np.int64)
            steps = np.empty(n, dtype=np.int64)
            y = p
            for i in range(n - 1, -1, -1):
                nodes[i] = nd_node[y]
                steps[i] = nd_k[y]
                y = nd_par[y]
            length = 0.0
            px, py = node_xy(nodes[0], ncp, wp, ox, oy, res, sx, sy, gx, gy)
            for i in range(1, n):
                qx, qy = node_xy(nodes[i], ncp, wp, ox, oy, res, sx, sy, gx, gy)
                length += np.sqrt((qx - px) ** 2 + (qy - py) ** 2)
                px, py = qx, qy
            return FOUND, nodes, steps, expansions, length, nd_c[x]
        if hget(skeys, svals, min(k, t_static) * nn + u) != x:
            continue
        nd_closed[x] = 1
        if expansions >= max_expansions:
            return LIMIT, empty, empty, expansions, 0.0, 0
        expansions += 1
        if n_nodes + 12 >= cap:
            cap *= 2
            nd_node = _grow(nd_node, cap)
            nd_k = _grow(nd_k, cap)
            nd_par = _grow(nd_par, cap)
            nd_moved = _grow(nd_moved, cap)
            nd_c = _grow(nd_c, cap)
            nd_closed = _grow(nd_closed, cap)
            nd_closed[n_nodes:] = 0
            hkeys = _grow(hkeys, cap)
            hsubs = _grow(hsubs, cap)
            hvals = _grow(hvals, cap)
            nk = np.full(2 * cap, EMPTY, dtype=np.int64)
            nv = np.empty(2 * cap, dtype=np.int64)
            for i in range(skeys.size):
                if skeys[i] != EMPTY:
                    hput(nk, nv, skeys[i], svals[i])
            skeys, svals = nk, nv
        if u == goal_node:
            ct = nd_c[x] + fut[min(k, t_static)]
            y = n_nodes
            n_nodes += 1
            nd_node[y] = -1
            nd_k[y] = k
            nd_par[y] = x
            nd_moved[y] = nd_moved[x]
            nd_c[y] = ct
            hsize = _heap_push(hkeys, hsubs, hvals, hsize, _soft_key(ct, k, k, penalty), nn, y)
        ns = 0
        if u != ncp + 1:
            succ[ns] = u
            succ_m[ns] = 1
            ns += 1
        if u == ncp:
            succ[ns] = start_cell
            succ_m[ns] = start_steps
            ns += 1
        elif u < ncp:
            for d in dirs:
                v = _move_allowed(kind, wp, u, d)
                if v >= 0:
                    succ[ns] = v
                    succ_m[ns] = msteps[d]
                    ns += 1
            if u == goal_cell and goal_node == ncp + 1:
                succ[ns] = ncp + 1
                succ_m[ns] = goal_steps
                ns += 1
        ux, uy = node_xy(u, ncp, wp, ox, oy, res, sx, sy, gx, gy)
        for a in range(ns):
            v = succ[a]
            if h[v] >= INF_STEPS:
                continue
            m = succ_m[a]
            k2 = k + m
            moved = nd_moved[x] + (0 if v == u else m)
            key = min(k2, t_static) * nn + v
            old = hget(skeys, svals, key)
            if old >= 0 and (
                nd_closed[old] or not _better(nd_c[x], k2, moved, nd_c[old], nd_k[old], nd_moved[old], penalty)
            ):
                continue  # even without a collision on the way it would not beat what the slot holds
            vx, vy = node_xy(v, ncp, wp, ox, oy, res, sx, sy, gx, gy)
            c2 = nd_c[x]
            for s in range(m):
                dc, rec, _ = piece_hits(
                    mode, lerp(ux, vx, s, m), lerp(uy, vy, s, m), lerp(ux, vx, s + 1, m), lerp(uy, vy, s + 1, m),
                    k + s, ri, skip, A, P, rec, 0,
                )  # fmt: skip
                c2 += dc
            if old >= 0 and not _better(c2, k2, moved, nd_c[old], nd_k[old], nd_moved[old], penalty):
                continue
            y = n_nodes
            n_nodes += 1
            nd_node[y] = v
            nd_k[y] = k2
            nd_par[y] = x
            nd_moved[y] = moved
            nd_c[y] = c2
            hput(skeys, svals, key, y)
            if v == goal_node:  # at the goal: resting from here is exact, the rest arrives later by a move
                fk = fut[min(k2, t_static)]
                if penalty > 0:
                    f = min(k2 + penalty * fk, _lift(k2 + 1, g_free, best, tail, penalty))
                else:
                    f = k2 if fk == fut[t_static] else max(k2, g_free)
            else:
                f = _lift(k2 + h[v], g_free, best, tail, penalty)
            hsize = _heap_push(hkeys, hsubs, hvals, hsize, _soft_key(c2, f, k2, penalty), moved * nn + v, y)
    return NO_PATH, empty, empty, expansions, 0.0, 0
