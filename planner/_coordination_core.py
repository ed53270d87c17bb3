"""Compiled core of the coordination-diagram search (private: use :mod:`planner.coordination`). The entry points
release the GIL (``nogil``): ``auto`` runs its members in threads.

The diagram is the lattice Π_i {0..K_i}; a node is a vector k of lattice coordinates. From a node every
non-empty subset of the robots not yet at their goal advances by one sample (2^m − 1 actions for m such
robots), the others halt. The step cost is f_vp = β1·d + Σ_{halted, not at goal} w_r with d the step's
Euclidean length in metres (``sqrt(Σ_moving Δs_r²)``) and ``w_r = (β2 + β3·[r is the owner])·Δt``, i.e.
β2·t_idle + β3·p of Guo & Parker with p the owner's halted time.

A* with lazily generated nodes: coordinates in a ``(cap, N)`` array, an open-addressing hash table over
them, and the indexed binary heap of :mod:`planner._dstar_core` (keys ``(f, h)``). The heuristic is β1 times
the larger of ``‖L − s(k)‖₂`` (the straight line to the goal in the diagram, in metres) and the least Σd of
a collision-free-relaxed schedule (:func:`_chain_length`), plus a pairwise idle bound:
for every pair with a collision region, :func:`pair_cost_to_go` gives the exact minimum idle cost of that
pair's 2-D diagram from ``(k_i, k_j)`` (∞ where the pair can no longer reach its goal, which also marks
the region itself). The N-D path projects onto a valid 2-D path, so both the largest pair bound and the
sum over a fixed set of disjoint pairs are admissible and consistent; so is their maximum. A node with an
infinite bound is never generated: that one lookup per pair is the obstacle test and the dead-end pruning.

All state lives in arrays owned by the caller, so a search runs in budgeted slices (deadline, cancel,
progress, growing the arrays) and resumes where it stopped.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._dstar_core import heap_remove, heap_set

INF = np.inf

# run status codes
FOUND, EXHAUSTED, CONTINUE, GROW = 0, 1, 2, 3
# stats slots
N_NODES, EXPANDED, GOAL, DEPTH, REOPENED = 0, 1, 2, 3, 4
N_STATS = 5

_FNV_OFFSET = np.int64(-3750763034362895579)
_FNV_PRIME = np.int64(1099511628211)


# ---------------------------------------------------------------------------------------------- pairs
@njit(cache=True, inline="always")
def _c_at(c, a, b):
    if a >= c.shape[0] or b >= c.shape[1]:
        return 0.0  # past the region's box in either coordinate: the pair is unconstrained
    return c[a, b]


@njit(cache=True, nogil=True)
def pair_cost_to_go(k_i, k_j, lo_i, lo_j, mask, w_i, w_j):
    """Exact minimum idle cost from every ``(a, b)`` of the box ``[0, hi_i) × [0, hi_j)`` (hi = lo + the
    mask's shape) to ``(k_i, k_j)`` in the 2-D diagram of one pair: halting robot i costs ``w_i`` while it
    is short of its goal (likewise j); moving costs nothing here. ∞ on region cells and where the goal is
    unreachable. Outside the box the cost is 0 (the region lies behind)."""
    mh, mw = mask.shape
    hi_i, hi_j = lo_i + mh, lo_j + mw
    c = np.empty((hi_i, hi_j))
    for a in range(hi_i - 1, -1, -1):
        for b in range(hi_j - 1, -1, -1):
            ra, rb = a - lo_i, b - lo_j
            if ra >= 0 and rb >= 0 and mask[ra, rb]:
                c[a, b] = INF
                continue
            if a == k_i and b == k_j:
                c[a, b] = 0.0
                continue
            best = INF
            if a < k_i and b < k_j:
                best = _c_at(c, a + 1, b + 1)
            if a < k_i:
                v = _c_at(c, a + 1, b) + (w_j if b < k_j else 0.0)
                best = min(best, v)
            if b < k_j:
                v = _c_at(c, a, b + 1) + (w_i if a < k_i else 0.0)
                best = min(best, v)
            c[a, b] = best
    return c


@njit(cache=True, nogil=True)
def forward_reach(lo_i, lo_j, mask):
    """``(hi_i, hi_j)`` bool: the free cells of the box reachable from (0, 0) by monotone moves."""
    mh, mw = mask.shape
    hi_i, hi_j = lo_i + mh, lo_j + mw
    r = np.zeros((hi_i, hi_j), dtype=np.bool_)
    for a in range(hi_i):
        for b in range(hi_j):
            ra, rb = a - lo_i, b - lo_j
            if ra >= 0 and rb >= 0 and mask[ra, rb]:
                continue
            if a == 0 and b == 0:
                r[a, b] = True
            elif a > 0 and r[a - 1, b]:
                r[a, b] = True
            elif b > 0 and r[a, b - 1]:
                r[a, b] = True
            elif a > 0 and b > 0 and r[a - 1, b - 1]:
                r[a, b] = True
    return r


# ---------------------------------------------------------------------------------------------- hash
@njit(cache=True, inline="always")
def _hash(k, n):
    h = _FNV_OFFSET
    for r in range(n):
        h = (h ^ np.int64(k[r])) * _FNV_PRIME
    return h ^ (h >> 31)


@njit(cache=True, inline="always")
def _lookup(table, coords, k, n):
    """The node holding coordinates ``k``, or ``-1 − slot`` of the empty slot where it would go."""
    tmask = table.shape[0] - 1
    slot = _hash(k, n) & tmask
    while True:
        v = table[slot]
        if v < 0:
            return -1 - slot
        same = True
        for r in range(n):
            if coords[v, r] != k[r]:
                same = False
                break
        if same:
            return v
        slot = (slot + 1) & tmask


@njit(cache=True, nogil=True)
def rebuild_table(table, coords, n_nodes):
    """Re-insert nodes ``0..n_nodes-1`` into an emptied (e.g. larger) table."""
    table[:] = -1
    n = coords.shape[1]
    for v in range(n_nodes):
        table[-1 - _lookup(table, coords, coords[v], n)] = v


@njit(cache=True, inline="always")
def _pair_lb(pc, poff, pshape, p, a, b):
    h, w = pshape[p, 0], pshape[p, 1]
    if a >= h or b >= w:
        return 0.0
    return pc[poff[p] + a * w + b]


@njit(cache=True, nogil=True)
def push_start(k_goal, arc, lengths, n_full, ell2, pi, pj, pc, poff, pshape, match, b1, w_idle, rho, hw,
               coords, g, parent, pos, hk1, hk2, hs, hsize, table, stats):  # fmt: skip
    """Create node 0 at the origin of the diagram and queue it (unless a pair can never reach its goal)."""
    n = k_goal.shape[0]
    coords[0, :] = 0
    g[0] = 0.0
    parent[0] = -1
    pos[0] = -1
    stats[N_NODES] = 1
    table[-1 - _lookup(table, coords, coords[0], n)] = 0
    hmax = 0.0
    for p in range(pi.shape[0]):
        hmax = max(hmax, _pair_lb(pc, poff, pshape, p, 0, 0))
    hm = 0.0
    for q in match:
        hm += _pair_lb(pc, poff, pshape, q, 0, 0)
    hmax = max(hmax, hm)
    if hmax == INF:
        return False
    rem2 = 0.0
    for r in range(n):
        rem2 += lengths[r] * lengths[r]
    chain = _chain_length(coords[0], n_full, ell2, np.empty(n, dtype=np.int64), np.empty(n))
    h = b1 * max(np.sqrt(rem2), chain) + hmax
    heap_set(hk1, hk2, hs, pos, hsize, 0, hw * h, h)
    return True


# ---------------------------------------------------------------------------------------------- search
@njit(cache=True, inline="always")
def _chain_length(kn, n_full, ell2, rem, sq):
    """Least Σd (m) to the goal ignoring collisions and each robot's short last step: by submodularity of
    d = sqrt(Σ_moving ℓ_r²) the optimum moves every robot that still has full steps at each step, i.e.
    Σ_m (r_(m) − r_(m+1))·sqrt(Σ_{q ≤ m} ℓ_(q)²) over the remaining full steps sorted r_(1) ≥ r_(2) ≥ …"""
    n = kn.shape[0]
    m = 0
    for r in range(n):
        left = n_full[r] - kn[r]
        if left <= 0:
            continue
        # insertion sort, descending by steps left
        q = m
        while q > 0 and rem[q - 1] < left:
            rem[q] = rem[q - 1]
            sq[q] = sq[q - 1]
            q -= 1
        rem[q] = left
        sq[q] = ell2[r]
        m += 1
    total = 0.0
    acc = 0.0
    for q in range(m):
        acc += sq[q]
        nxt = rem[q + 1] if q + 1 < m else 0
        total += (rem[q] - nxt) * np.sqrt(acc)
    return total


@njit(cache=True, nogil=True)
def astar_run(k_goal, arc, lengths, n_full, ell2, pi, pj, pc, poff, pshape, match, b1, w_idle, rho, hw,
              coords, g, parent, pos, hk1, hk2, hs, hsize, table, stats, max_expansions):  # fmt: skip
    """Expand up to ``max_expansions`` nodes. Returns FOUND (``stats[GOAL]`` is the goal node), EXHAUSTED
    (no schedule), CONTINUE (budget used) or GROW (the node arrays may overflow: enlarge and call again).

    Args:
        k_goal: ``(N,)`` K_i.  arc: ``(N, max K + 1)`` arc length of every sample (padded with L_i).
        lengths: ``(N,)`` L_i.  n_full: ``(N,)`` the number of full-length steps of each robot.
        ell2: ``(N,)`` ℓ_i².  pi, pj: ``(P,)`` robots of the pairs with a region.
        pc, poff, pshape: the pairs' :func:`pair_cost_to_go` tables, flattened, with offsets and shapes.
        match: indices of disjoint pairs whose bounds are summed.  b1: β1.  w_idle: ``(N,)`` w_r.
        hw: the heuristic's weight in the queue key (1: optimal A*; > 1: weighted A* without reopening
            closed nodes, which for a consistent heuristic still costs at most hw times the optimum).
        rho: ρ; a schedule costing ρ or more would be a colliding one in the paper's cost, so nodes with
            f ≥ ρ are not generated.
        coords .. stats: the search state (see :class:`planner.coordination.CoordinationSearch`).
    """
    n = k_goal.shape[0]
    n_pairs = pi.shape[0]
    cap = g.shape[0]
    max_succ = (1 << n) - 1
    t4 = np.empty((max(n_pairs, 1), 2, 2))
    active = np.empty(n, dtype=np.int64)
    mv = np.zeros(n, dtype=np.int64)
    kn = np.empty(n, dtype=np.int64)
    rem = np.empty(n, dtype=np.int64)
    sq = np.empty(n)
    done = 0
    while hsize[0] > 0:
        if done >= max_expansions:
            return CONTINUE
        if stats[N_NODES] + max_succ > cap:
            return GROW
        u = hs[0]
        heap_remove(hk1, hk2, hs, pos, hsize, u)
        m = 0
        depth = 0
        for r in range(n):
            depth += coords[u, r]
            mv[r] = 0
            if coords[u, r] < k_goal[r]:
                active[m] = r
                m += 1
        if m == 0:
            stats[GOAL] = u
            return FOUND
        done += 1
        stats[EXPANDED] += 1
        stats[DEPTH] = max(stats[DEPTH], depth)
        gu = g[u]
        for p in range(n_pairs):
            ki, kj = coords[u, pi[p]], coords[u, pj[p]]
            for a in range(2):
                for b in range(2):
                    t4[p, a, b] = _pair_lb(pc, poff, pshape, p, ki + a, kj + b)
        for action in range(1, 1 << m):
            d2 = 0.0
            idle = 0.0
            for b in range(m):
                r = active[b]
                if (action >> b) & 1:
                    mv[r] = 1
                    step = arc[r, coords[u, r] + 1] - arc[r, coords[u, r]]
                    d2 += step * step
                else:
                    mv[r] = 0
                    idle += w_idle[r]
            hmax = 0.0
            dead = False
            for p in range(n_pairs):
                v = t4[p, mv[pi[p]], mv[pj[p]]]
                if v == INF:
                    dead = True
                    break
                hmax = max(hmax, v)
            if dead:
                continue
            hm = 0.0
            for q in match:
                hm += t4[q, mv[pi[q]], mv[pj[q]]]
            hmax = max(hmax, hm)
            rem2 = 0.0
            for r in range(n):
                kn[r] = coords[u, r] + mv[r]
                e = lengths[r] - arc[r, kn[r]]
                rem2 += e * e
            gn = gu + b1 * np.sqrt(d2) + idle
            h = b1 * max(np.sqrt(rem2), _chain_length(kn, n_full, ell2, rem, sq)) + hmax
            if gn + h >= rho:
                continue
            v = _lookup(table, coords, kn, n)
            if v < 0:
                slot = -1 - v
                v = stats[N_NODES]
                stats[N_NODES] += 1
                for r in range(n):
                    coords[v, r] = kn[r]
                g[v] = gn
                parent[v] = u
                pos[v] = -1
                table[slot] = v
                heap_set(hk1, hk2, hs, pos, hsize, v, gn + hw * h, h)
            elif gn < g[v] - 1e-12 * g[v]:
                if pos[v] < 0:
                    if hw != 1.0:
                        continue  # weighted A* stays within hw of the optimum without reopening
                    stats[REOPENED] += 1
                g[v] = gn
                parent[v] = u
                heap_set(hk1, hk2, hs, pos, hsize, v, gn + hw * h, h)
    return EXHAUSTED


@njit(cache=True, nogil=True)
def extract_schedule(coords, parent, goal):
    """``(T + 1, N)`` lattice coordinates from the origin to ``goal``, one row per time step."""
    length = 0
    v = goal
    while v >= 0:
        length += 1
        v = parent[v]
    out = np.empty((length, coords.shape[1]), dtype=np.int64)
    v = goal
    for t in range(length - 1, -1, -1):
        out[t, :] = coords[v]
        v = parent[v]
    return out
