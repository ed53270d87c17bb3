"""Compiled core of D* Lite (Koenig & Likhachev 2002, the optimised version with the key modifier k_m).

Private: use :mod:`planner.dstar`. All state lives in arrays owned by the caller, so a search can be
repaired and re-queried. The entry points release the GIL (``nogil``): the visualiser repairs paths in a thread
of the web process. The graph is the padded 8- (or 4-) connected grid of :class:`planner.costgrid.
CostGrid`, in the conventions of :mod:`planner.grid` (padded cell index, the FREE / BLOCKED / OUTSIDE codes
of ``kind``, directions, no corner cutting); ``wp`` is the padded width. A blocked cell is an inflated
obstacle (a move touching it costs ρ), an outside cell has no edge. A search state is ``i · nh + h`` where
``h`` is the heading of the move that entered the cell (``nh = 9``: 8 headings + "none" for the start) when
turns cost, else ``nh = 1``.
Edge cost of the move u → u + d entered with heading h (f_pp of the paper):
``α1·len + α2·len·(σ_u + σ_v)/2 + α3·turn(h, d) + ρ·[u, v, or a diagonal's side cell is blocked]``,
with len in metres, σ the per-cell slope |∇z|, and turn the heading change in units of 45°.
The heuristic is α1 times the octile (or Manhattan) distance, admissible and consistent.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .grid import BLOCKED, DC, DR, FREE, NO_HEADING, OUTSIDE, SQRT2, cuts_corner, jit_move_length, neighbour

INF = np.inf


# ---------------------------------------------------------------------------------------------- costs
@njit(cache=True, inline="always")
def edge_cost(kind, slope, wp, u, d, h, res, rho, a1, a2, a3):
    """Cost of the move from padded cell ``u`` in direction ``d`` entered with heading ``h``; inf if the
    target lies outside the map."""
    v = neighbour(u, d, wp)
    if kind[v] == OUTSIDE:
        return INF
    length = jit_move_length(d, res)
    c = a1 * length + a2 * length * 0.5 * (slope[u] + slope[v])
    if h < NO_HEADING and a3 != 0.0:
        t = abs(h - d)
        if t > 4:
            t = 8 - t
        c += a3 * t
    if kind[u] != FREE or kind[v] != FREE or cuts_corner(kind, wp, u, d):
        c += rho
    return c


@njit(cache=True, inline="always")
def heuristic(a, b, wp, res, a1, eight):
    ra = a // wp
    ca = a - ra * wp
    rb = b // wp
    cb = b - rb * wp
    dr = abs(ra - rb)
    dc = abs(ca - cb)
    if eight:
        lo = min(dr, dc)
        hi = max(dr, dc)
        return a1 * res * ((hi - lo) + SQRT2 * lo)
    return a1 * res * (dr + dc)


# ---------------------------------------------------------------------------------------------- heap
@njit(cache=True, inline="always")
def _less(a1, a2, b1, b2):
    return a1 < b1 or (a1 == b1 and a2 < b2)


@njit(cache=True, nogil=True)
def _sift_up(hk1, hk2, hs, pos, i):
    k1 = hk1[i]
    k2 = hk2[i]
    s = hs[i]
    while i > 0:
        p = (i - 1) >> 1
        if not _less(k1, k2, hk1[p], hk2[p]):
            break
        hk1[i] = hk1[p]
        hk2[i] = hk2[p]
        hs[i] = hs[p]
        pos[hs[i]] = i
        i = p
    hk1[i] = k1
    hk2[i] = k2
    hs[i] = s
    pos[s] = i


@njit(cache=True, nogil=True)
def _sift_down(hk1, hk2, hs, pos, i, n):
    k1 = hk1[i]
    k2 = hk2[i]
    s = hs[i]
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and _less(hk1[c + 1], hk2[c + 1], hk1[c], hk2[c]):
            c += 1
        if not _less(hk1[c], hk2[c], k1, k2):
            break
        hk1[i] = hk1[c]
        hk2[i] = hk2[c]
        hs[i] = hs[c]
        pos[hs[i]] = i
        i = c
    hk1[i] = k1
    hk2[i] = k2
    hs[i] = s
    pos[s] = i


@njit(cache=True, nogil=True)
def heap_set(hk1, hk2, hs, pos, hsize, s, k1, k2):
    """Insert ``s`` or change its key."""
    i = pos[s]
    if i < 0:
        i = hsize[0]
        hsize[0] += 1
        hk1[i] = k1
        hk2[i] = k2
        hs[i] = s
        pos[s] = i
        _sift_up(hk1, hk2, hs, pos, i)
        return
    up = _less(k1, k2, hk1[i], hk2[i])
    hk1[i] = k1
    hk2[i] = k2
    if up:
        _sift_up(hk1, hk2, hs, pos, i)
    else:
        _sift_down(hk1, hk2, hs, pos, i, hsize[0])


@njit(cache=True, nogil=True)
def heap_remove(hk1, hk2, hs, pos, hsize, s):
    i = pos[s]
    if i < 0:
        return
    pos[s] = -1
    n = hsize[0] - 1
    hsize[0] = n
    if i == n:
        return
    hk1[i] = hk1[n]
    hk2[i] = hk2[n]
    hs[i] = hs[n]
    pos[hs[i]] = i
    if i > 0 and _less(hk1[i], hk2[i], hk1[(i - 1) >> 1], hk2[(i - 1) >> 1]):
        _sift_up(hk1, hk2, hs, pos, i)
    else:
        _sift_down(hk1, hk2, hs, pos, i, n)


# ---------------------------------------------------------------------------------------------- search
@njit(cache=True, nogil=True)
def _min_succ(s, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, g):
    u = s // nh
    h = s - u * nh if nh > 1 else NO_HEADING
    best = INF
    for d in dirs:
        c = edge_cost(kind, slope, wp, u, d, h, res, rho, a1, a2, a3)
        if c == INF:
            continue
        v = neighbour(u, d, wp)
        sv = v * nh + d if nh > 1 else v
        val = c + g[sv]
        if val < best:
            best = val
    return best


@njit(cache=True, nogil=True)
def _update_vertex(s, s_start_cell, km, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize):
    if g[s] != rhs[s]:
        k2 = min(g[s], rhs[s])
        k1 = k2 + heuristic(s_start_cell, s // nh, wp, res, a1, eight) + km
        heap_set(hk1, hk2, hs, pos, hsize, s, k1, k2)
    elif pos[s] >= 0:
        heap_remove(hk1, hk2, hs, pos, hsize, s)


@njit(cache=True, nogil=True)
def init_search(goal_cell, s_start_cell, nh, dirs, wp, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize):
    """Reset all state and seed the queue with the goal state(s) (every heading at the goal cell)."""
    g[:] = INF
    rhs[:] = INF
    pos[:] = -1
    hsize[0] = 0
    if nh == 1:
        rhs[goal_cell] = 0.0
        _update_vertex(goal_cell, s_start_cell, 0.0, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize)
        return
    for d in dirs:
        s = goal_cell * nh + d
        rhs[s] = 0.0
        _update_vertex(s, s_start_cell, 0.0, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize)
    s = goal_cell * nh + NO_HEADING
    rhs[s] = 0.0
    _update_vertex(s, s_start_cell, 0.0, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize)


@njit(cache=True, nogil=True)
def compute_shortest_path(
    s_start, goal_cell, km, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, eight,
    g, rhs, pos, hk1, hk2, hs, hsize, max_expansions,
):  # fmt: skip
    """ComputeShortestPath of optimised D* Lite. Returns the number of expansions, or -1 when
    ``max_expansions`` (> 0) ran out first."""
    sc = s_start // nh
    expansions = 0
    pred_s = np.empty(9, dtype=np.int64)
    pred_c = np.empty(9, dtype=np.float64)
    while hsize[0] > 0:
        ks2 = min(g[s_start], rhs[s_start])
        ks1 = ks2 + km  # heuristic(sc, sc) == 0
        u = hs[0]
        k1o = hk1[0]
        k2o = hk2[0]
        if not (_less(k1o, k2o, ks1, ks2) or rhs[s_start] > g[s_start]):
            break
        if max_expansions > 0 and expansions >= max_expansions:
            return -1
        expansions += 1
        kn2 = min(g[u], rhs[u])
        kn1 = kn2 + heuristic(sc, u // nh, wp, res, a1, eight) + km
        if _less(k1o, k2o, kn1, kn2):
            heap_set(hk1, hk2, hs, pos, hsize, u, kn1, kn2)
            continue
        # Predecessors of u: the states whose successor is u, with the edge cost into u.
        n_pred = 0
        uc = u // nh
        if nh == 1:
            for d in dirs:
                p = uc - DR[d] * wp - DC[d]
                if kind[p] == OUTSIDE:
                    continue
                pred_s[n_pred] = p
                pred_c[n_pred] = edge_cost(kind, slope, wp, p, d, NO_HEADING, res, rho, a1, a2, a3)
                n_pred += 1
        else:
            d = u - uc * nh
            if d != NO_HEADING:
                p = uc - DR[d] * wp - DC[d]
                if kind[p] != OUTSIDE:
                    for h in dirs:
                        pred_s[n_pred] = p * nh + h
                        pred_c[n_pred] = edge_cost(kind, slope, wp, p, d, h, res, rho, a1, a2, a3)
                        n_pred += 1
                    pred_s[n_pred] = p * nh + NO_HEADING
                    pred_c[n_pred] = edge_cost(kind, slope, wp, p, d, NO_HEADING, res, rho, a1, a2, a3)
                    n_pred += 1
        if g[u] > rhs[u]:
            g[u] = rhs[u]
            heap_remove(hk1, hk2, hs, pos, hsize, u)
            for k in range(n_pred):
                s = pred_s[k]
                if s // nh == goal_cell:
                    continue
                val = pred_c[k] + g[u]
                if val < rhs[s]:
                    rhs[s] = val
                    _update_vertex(s, sc, km, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize)
        else:
            g_old = g[u]
            g[u] = INF
            for k in range(n_pred):
                s = pred_s[k]
                if s // nh != goal_cell and rhs[s] == pred_c[k] + g_old:
                    rhs[s] = _min_succ(s, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, g)
                _update_vertex(s, sc, km, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize)
            _update_vertex(u, sc, km, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize)
    return expansions


@njit(cache=True, nogil=True)
def repair(
    changed, s_start, goal_cell, km, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, eight,
    g, rhs, pos, hk1, hk2, hs, hsize,
):  # fmt: skip
    """Edge costs changed around the padded cells ``changed``: every state whose out-edges may have changed
    (its cell lies in the 3×3 block of a changed cell) gets its rhs recomputed and its queue entry updated.
    Returns the number of cells touched."""
    sc = s_start // nh
    near = np.empty(9 * len(changed), dtype=np.int64)
    m = 0
    for x in changed:
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                near[m] = x + dr * wp + dc
                m += 1
    cells = np.unique(near[:m])
    heads = np.empty(len(dirs) + 1, dtype=np.int64)
    n_heads = 1
    heads[0] = 0
    if nh > 1:
        heads[: len(dirs)] = dirs
        heads[len(dirs)] = NO_HEADING
        n_heads = len(dirs) + 1
    touched = 0
    for c in cells:
        if kind[c] == OUTSIDE or c == goal_cell:
            continue
        touched += 1
        for k in range(n_heads):
            s = c * nh + heads[k]
            rhs[s] = _min_succ(s, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, g)
            _update_vertex(s, sc, km, wp, nh, res, a1, eight, g, rhs, pos, hk1, hk2, hs, hsize)
    return touched


@njit(cache=True, nogil=True)
def extract_path(s_start, goal_cell, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, g):
    """Greedy descent on g from the start: (padded cells, headings, cost), or an empty path when the goal
    is unreachable. Ties keep the current heading (fewer needless turns)."""
    max_steps = g.size + 1
    cells = np.empty(1024, dtype=np.int64)  # grown on demand: paths are far shorter than the grid
    n = 0
    s = s_start
    total = 0.0
    prev_d = -1
    cells[n] = s // nh
    n += 1
    while s // nh != goal_cell:
        u = s // nh
        h = s - u * nh if nh > 1 else NO_HEADING
        best = INF
        best_s = -1
        best_c = 0.0
        best_d = -1
        for d in dirs:
            c = edge_cost(kind, slope, wp, u, d, h, res, rho, a1, a2, a3)
            if c == INF:
                continue
            v = neighbour(u, d, wp)
            sv = v * nh + d if nh > 1 else v
            val = c + g[sv]
            if val < best or (val == best and d == prev_d):
                best = val
                best_s = sv
                best_c = c
                best_d = d
        if best_s < 0 or best == INF or n >= max_steps:
            return cells[:0], INF
        total += best_c
        s = best_s
        prev_d = best_d
        if n == len(cells):
            grown = np.empty(2 * len(cells), dtype=np.int64)
            grown[:n] = cells
            cells = grown
        cells[n] = s // nh
        n += 1
    return cells[:n].copy(), total


@njit(cache=True, nogil=True)
def collect_edges(kind, slope, wp, nh, dirs, res, rho, a1, a2, a3):
    """Every edge of the search graph as (source state, target state, cost), for a scipy.sparse.csgraph
    baseline on exactly the graph D* Lite searches."""
    n_cells = kind.size
    cap = n_cells * nh * len(dirs)
    src = np.empty(cap, dtype=np.int64)
    dst = np.empty(cap, dtype=np.int64)
    cost = np.empty(cap, dtype=np.float64)
    m = 0
    for u in range(n_cells):
        if kind[u] == OUTSIDE:
            continue
        for h in range(nh):
            hh = h if nh > 1 else NO_HEADING
            for d in dirs:
                c = edge_cost(kind, slope, wp, u, d, hh, res, rho, a1, a2, a3)
                if c == INF:
                    continue
                v = neighbour(u, d, wp)
                src[m] = u * nh + h
                dst[m] = v * nh + d if nh > 1 else v
                cost[m] = c
                m += 1
    return src[:m].copy(), dst[:m].copy(), cost[:m].copy()


@njit(cache=True, nogil=True)
def reinflate(occ, kind, hp, wp, r0, r1, c0, c1, fdr, fdc):
    """Recompute ``kind`` (FREE / BLOCKED) of the padded cells in rows r0..r1, cols c0..c1 from the raw
    padded occupancy ``occ`` (the ring is occupied): blocked when an occupied cell lies at one of the footprint
    offsets ``(fdr, fdc)`` (the offsets whose square is closer than the clearance). Returns the padded indices
    whose status changed."""
    changed = np.empty((r1 - r0 + 1) * (c1 - c0 + 1), dtype=np.int64)
    m = 0
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            i = r * wp + c
            blocked = FREE
            for k in range(len(fdr)):
                rr = r + fdr[k]
                cc = c + fdc[k]
                if rr < 0 or rr >= hp or cc < 0 or cc >= wp or occ[rr * wp + cc]:
                    blocked = BLOCKED
                    break
            if kind[i] != blocked:
                kind[i] = blocked
                changed[m] = i
                m += 1
    return changed[:m].copy()
