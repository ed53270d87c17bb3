"""Compiled core of LaCAM* with PIBT: a depth-first search over joint configurations (method ``lacam``).

Private: use :mod:`planner.lacam`. All state lives in arrays owned by the caller (the explored-configuration
table, the search stack, the low-level constraint trees), so the search runs in bounded chunks of iterations:
the caller checks its deadline between chunks and grows the arrays when :func:`search` asks for room.

Algorithm (Okumura, "LaCAM: Search-Based Algorithm for Quick Multi-Agent Pathfinding", AAAI 2023;
"Improving LaCAM for Scalable Eventually Optimal Multi-Agent Pathfinding", IJCAI 2023; "Engineering LaCAM*",
AAMAS 2024). A high-level node is a configuration Q (one vertex per agent) with its PIBT priorities and agent
order. Each node owns a breadth-first tree of low-level constraints "agent order[d] goes to vertex v at the
next step", generated lazily, one node per visit; PIBT (Okumura et al., AIJ 2022) completes each constraint set
to a successor configuration. Because every combination of constraints is eventually tried, every valid
successor of every explored configuration is eventually generated: when the stack empties without reaching
the goal configuration, none is reachable (a proof of infeasibility). LaCAM* keeps searching after the first
solution: known configurations are linked as neighbours, their costs g (sum over steps of agents not resting
at their goals, or on terrain of their moves' weighted costs, :func:`step_cost`) are relaxed Dijkstra-style
on every rediscovery, and nodes with g + h >= the incumbent's cost are pruned; the search is then eventually
optimal for that cost.

PIBT here has LaCAM3's swap emulation (a pusher that must pass a puller in a corridor pulls it instead), and
PIBT_NUM randomised runs per low-level node keep the successor of least g + h.

Collision model: the vertex and swap conflicts of MAPF. Disc mode (see :mod:`planner.lacam`) adds a
per-move conflict table ``near`` of vertex pairs that two robots may not occupy at one step, and of moves
that may not be driven at one step; it is empty in MAPF mode.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._pibt_core import NIL, _configure, _rand, _reserve, clashes_assigned

INF_DIST = np.int32(1 << 30)

# counters (int64 array ``cnt``)
C_NH, C_NE, C_NL, C_NOPEN, C_GOAL, C_ITER, C_NONEW, C_SKIPPED, C_INVALID, C_TRIES, C_FULL = range(11)
N_COUNTERS = 11
# C_NONEW: no room for more configurations; C_FULL: no room for more low-level nodes or links (memory bound)
# statuses of search()
RUNNING, GROW, FIRST, EXHAUSTED = 0, 1, 2, 3

_FNV = np.uint64(0x100000001B3)
_SEED = np.uint64(0xCBF29CE484222325)


# ---------------------------------------------------------------------------------------------- distances
@njit(cache=True, nogil=True)
def bfs_from(nbr, deg, emask, free, goal, out):
    """Unit-cost BFS distances to ``goal`` along the moves allowed by ``emask`` (bit k of ``emask[v]``: the
    move v → nbr[v, k]; symmetric), over vertices with ``free`` set; INF_DIST elsewhere."""
    out[:] = INF_DIST
    if not free[goal]:
        return
    q = np.empty(out.size, dtype=np.int32)
    qh, qt = 0, 1
    out[goal] = 0
    q[0] = goal
    while qh < qt:
        v = q[qh]
        qh += 1
        dv = out[v] + 1
        m = emask[v]
        for k in range(deg[v]):
            if (m >> k) & 1:
                u = nbr[v, k]
                if out[u] == INF_DIST:
                    out[u] = dv
                    q[qt] = u
                    qt += 1


@njit(cache=True, nogil=True, parallel=True)
def bfs_all(nbr, deg, emask, free, group, goals, dist):
    """``dist[i]``: BFS distances to agent i's goal on the moves of its clearance group. One BFS per agent,
    spread over the cores (numba ``prange``; rows are independent, so the result does not depend on it)."""
    for i in prange(goals.size):
        g = group[i]
        bfs_from(nbr, deg, emask[g], free[g], goals[i], dist[i])


# ---------------------------------------------------------------------------------------------- configs
@njit(cache=True, nogil=True)
def config_hash(q):
    h = _SEED
    for i in range(q.size):
        h ^= np.uint64(q[i] + 1)
        h *= _FNV
    h ^= h >> np.uint64(31)
    return h


@njit(cache=True, nogil=True)
def _same(hC, n, N, q):
    base = n * N
    for i in range(N):
        if hC[base + i] != q[i]:
            return False
    return True


@njit(cache=True, nogil=True)
def _find(tab, hhash, hC, N, q, h):
    mask = tab.size - 1
    s = np.int64(h & np.uint64(mask))
    while True:
        n = tab[s]
        if n == NIL:
            return NIL, s
        if hhash[n] == h and _same(hC, n, N, q):
            return n, s
        s = (s + 1) & mask


@njit(cache=True, nogil=True)
def rehash(tab_size, hhash, n_nodes):
    tab = np.full(tab_size, NIL, dtype=np.int32)
    mask = tab_size - 1
    for n in range(n_nodes):
        s = np.int64(hhash[n] & np.uint64(mask))
        while tab[s] != NIL:
            s = (s + 1) & mask
        tab[s] = n
    return tab


@njit(cache=True, inline="always")
def step_cost(u, v, goal, nbr, deg, wt):
    """The cost of one agent's step u → v: 0 resting at its goal; else 1 (the time search: ``wt`` None), or on
    terrain (``wt`` = (cost-to-go ``(N, V)``, ``wcost`` ``(V, D)`` per move, ``wait``)) the move's ``wcost``, or
    ``wait`` for staying. ``wt is None`` is decided when numba compiles: the time search pays nothing for it."""
    if u == goal and v == goal:
        return np.int64(0)
    if wt is None:
        return np.int64(1)
    wcost, wait = wt[1], wt[2]
    if u == v:
        return np.int64(wait)
    for k in range(deg[u]):
        if nbr[u, k] == v:
            return np.int64(wcost[u, k])
    return np.int64(wait)  # pragma: no cover - configurations only link neighbours


@njit(cache=True, nogil=True)
def edge_cost(hC, a, N, q, goals, nbr, deg, wt):
    """The cost g of the step from node ``a`` to configuration ``q``: its agents' :func:`step_cost`."""
    c = np.int64(0)
    base = a * N
    for i in range(N):
        c += step_cost(hC[base + i], q[i], goals[i], nbr, deg, wt)
    return c


@njit(cache=True, nogil=True)
def heuristic(dist, wt, q):
    """h: the agents' distances (time search) or weighted costs-to-go, summed."""
    h = np.int64(0)
    if wt is None:
        for i in range(q.size):
            h += dist[i, q[i]]
    else:
        cost = wt[0]
        for i in range(q.size):
            h += cost[i, q[i]]
    return h


# ---------------------------------------------------------------------------------------------- nodes
@njit(cache=True, nogil=True)
def agent_order(pri, pull):
    """PIBT's agent order for a configuration: highest priority first, except that a robot owed a pull
    (``pull[s] = i``, disc mode) comes just before robot i (its priority itself is unchanged)."""
    key = pri.copy()
    for s in range(pri.size):
        i = pull[s]
        if i != NIL and key[s] <= pri[i]:
            key[s] = pri[i] + np.float32(1e-3) * (np.float32(1.0) + pri[i])
    return np.argsort(-key, kind="mergesort")


@njit(cache=True, nogil=True)
def new_node(q, parent, g, h, hC, hP, hO, hpar, hg, hh, hhash, hlq, hnb, lpar, lag, lvx, ldep, lnext, cnt, dist,
             pull):  # fmt: skip
    """Append a high-level node for configuration ``q`` (the caller checked capacity); returns its index.
    ``pull[s] = i`` (disc mode, see :func:`planner._pibt_core._configure`): in this node's agent order s comes
    just before i, for one step (its priority is unchanged)."""
    N = q.size
    n = cnt[C_NH]
    cnt[C_NH] += 1
    base = n * N
    for i in range(N):
        hC[base + i] = q[i]
    pri = np.empty(N, dtype=np.float32)
    if parent == NIL:
        for i in range(N):
            pri[i] = np.float32(dist[i, q[i]]) / np.float32(N)
    else:
        pb = parent * N
        for i in range(N):
            p = hP[pb + i]
            pri[i] = p + np.float32(1.0) if dist[i, q[i]] != 0 else p - np.float32(np.floor(p))
    order = agent_order(pri, pull)
    for i in range(N):
        hP[base + i] = pri[i]
        hO[base + i] = order[i]
    hpar[n] = parent
    hg[n] = g
    hh[n] = h
    hhash[n] = config_hash(q)
    hnb[n] = NIL
    # the root of its low-level tree: no constraint
    ln = cnt[C_NL]
    cnt[C_NL] += 1
    lpar[ln] = NIL
    lag[ln] = NIL
    lvx[ln] = NIL
    ldep[ln] = 0
    lnext[ln] = NIL
    hlq[2 * n] = ln
    hlq[2 * n + 1] = ln
    return n


@njit(cache=True, nogil=True)
def _add_edge(a, b, hnb, eto, enext, cnt):
    e = hnb[a]
    while e != NIL:
        if eto[e] == b:
            return
        e = enext[e]
    if cnt[C_NE] >= eto.size:  # at the memory bound: the link is lost (fewer cost updates, still complete)
        return
    e = cnt[C_NE]
    cnt[C_NE] += 1
    eto[e] = b
    enext[e] = hnb[a]
    hnb[a] = e


@njit(cache=True, nogil=True)
def _generate(H, L, hC, hO, lpar, lag, lvx, gr, ws, rng, pibt_num, cnt):
    """Successor configuration of node H under the constraints of low-level node L: the best (least
    edge cost + h) of ``pibt_num`` randomised PIBT runs, written to ``best``. False when every run failed."""
    nbr, deg, dist, goals, emask, group, vx, vy, rad, woff, margin, mode, flg_swap, wt, scat = gr
    qf, qto, best, occ_now, occ_next, touched, cand, ncand, kidx, swp, stack, blk, nblk, bcur, keys, mark = ws[:16]
    pull, bpull = ws[16], ws[17]
    N = goals.size
    base = H * N
    order = hO[base : base + N]
    for i in range(N):
        qf[i] = hC[base + i]
        occ_now[qf[i]] = i
    best_f = np.int64(-1)
    for _ in range(pibt_num):
        cnt[C_TRIES] += 1
        qto[:] = NIL
        if mode != 0:
            pull[:] = NIL
        nt = 0
        ok = True
        ln = L
        while ln != NIL and lag[ln] != NIL:  # the constraints, deepest first
            a, w = lag[ln], lvx[ln]
            if mode == 0:
                if occ_next[w] != NIL:
                    ok = False
                    break
                b = occ_now[w]
                if b != NIL and b != a and occ_next[qf[a]] == b:
                    ok = False
                    break
                nt = _reserve(w, a, occ_next, touched, nt)
            elif clashes_assigned(a, w, qf, qto, occ_now, vx, vy, rad, woff, margin):
                ok = False  # disc mode: two constraints that clash, no successor (PIBT need not try)
                break
            qto[a] = w
            ln = lpar[ln]
        if ok:
            code = _configure(order, mode, flg_swap, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now,
                              occ_next, touched, nt, cand, ncand, kidx, swp, stack, keys, rng, blk, nblk, bcur, vx, vy,
                              rad, woff, margin, mark, pull)  # fmt: skip
            ok = code == 0
            if code == 2:
                cnt[C_INVALID] += 1
        else:
            for k in range(nt):
                occ_next[touched[k]] = NIL
        if ok:
            if wt is not None:
                f = edge_cost(qf, 0, N, qto, goals, nbr, deg, wt) + heuristic(dist, wt, qto)
            else:  # the time search, fused
                f = np.int64(0)
                for i in range(N):
                    if qf[i] != goals[i] or qto[i] != goals[i]:
                        f += 1
                    f += dist[i, qto[i]]
            if best_f < 0 or f < best_f:
                best_f = f
                best[:] = qto
                if mode != 0:
                    bpull[:] = pull
    for i in range(N):
        occ_now[qf[i]] = NIL
    return best_f >= 0


# ---------------------------------------------------------------------------------------------- search
# tree = (hC, hP, hO, hpar, hg, hh, hhash, hlq, hnb, eto, enext, lpar, lag, lvx, ldep, lnext, tab, opn, rq, inq)
@njit(cache=True, nogil=True)
def _rewrite(a, b, hC, hpar, hg, hh, hnb, eto, enext, opn, rq, inq, goals, cnt, nbr, deg, wt):
    """Link a → b and relax the costs g from a (Dijkstra with a FIFO, label-correcting); nodes that may now
    beat the incumbent go back on the stack."""
    N = goals.size
    _add_edge(a, b, hnb, eto, enext, cnt)
    cap = rq.size
    qh, qn = 0, 1
    rq[0] = a
    inq[a] = 1
    goal = cnt[C_GOAL]
    while qn > 0:
        x = rq[qh]
        qh = (qh + 1) % cap
        qn -= 1
        inq[x] = 0
        e = hnb[x]
        while e != NIL:
            y = eto[e]
            e = enext[e]
            c = np.int64(0)
            for i in range(N):
                c += step_cost(hC[x * N + i], hC[y * N + i], goals[i], nbr, deg, wt)
            gv = hg[x] + c
            if gv < hg[y]:
                hg[y] = gv
                hpar[y] = x
                if inq[y] == 0 and qn < cap:
                    rq[(qh + qn) % cap] = y
                    qn += 1
                    inq[y] = 1
                if goal != NIL and gv + hh[y] < hg[goal] and cnt[C_NOPEN] < opn.size:
                    opn[cnt[C_NOPEN]] = y
                    cnt[C_NOPEN] += 1


@njit(cache=True, nogil=True)
def _expand_low_level(H, L, hC, hO, hlq, lpar, lag, lvx, ldep, lnext, nbr, deg, emask, group, stack, rng, cnt):
    """The next level of H's constraint tree below L: agent order[depth] to each vertex it may take."""
    N = group.size
    d = ldep[L]
    i = hO[H * N + d]
    v = hC[H * N + i]
    m = 0
    mask = emask[group[i], v]
    for k in range(deg[v]):
        if (mask >> k) & 1:
            stack[m] = nbr[v, k]
            m += 1
    stack[m] = v
    m += 1
    for a in range(m - 1, 0, -1):
        b = np.int64(_rand(rng) * (a + 1))
        t = stack[a]
        stack[a] = stack[b]
        stack[b] = t
    for a in range(m):
        ln = cnt[C_NL]
        cnt[C_NL] += 1
        lpar[ln] = L
        lag[ln] = i
        lvx[ln] = stack[a]
        ldep[ln] = d + 1
        lnext[ln] = NIL
        tail = hlq[2 * H + 1]
        if tail == NIL:
            hlq[2 * H] = ln
        else:
            lnext[tail] = ln
        hlq[2 * H + 1] = ln


@njit(cache=True, nogil=True)
def search(max_iters, tree, gr, ws, rng, cnt, pibt_num, p_restart, p_random):
    """Run up to ``max_iters`` iterations of LaCAM*. Returns RUNNING (budget used), GROW (an array needs room;
    nothing was changed in this iteration), FIRST (the first solution was just found: ``cnt[C_GOAL]``) or
    EXHAUSTED (the stack is empty: with a solution it is optimal for the cost g, without one there is none,
    unless ``cnt[C_SKIPPED]`` > 0 says configurations were dropped for lack of memory)."""
    hC, hP, hO, hpar, hg, hh, hhash, hlq, hnb, eto, enext, lpar, lag, lvx, ldep, lnext, tab, opn, rq, inq = tree
    nbr, deg, dist, goals, emask, group, wt = gr[0], gr[1], gr[2], gr[3], gr[4], gr[5], gr[13]
    best, stack, bpull = ws[2], ws[10], ws[17]
    N = goals.size
    D1 = nbr.shape[1] + 1
    hcap = hg.size
    for _ in range(max_iters):
        nopen = cnt[C_NOPEN]
        if nopen == 0:
            return EXHAUSTED
        nh = cnt[C_NH]
        room = cnt[C_NL] + D1 + 1 <= lpar.size and cnt[C_NE] + 2 <= eto.size
        if (nh + 1 > hcap and cnt[C_NONEW] == 0) or (not room and cnt[C_FULL] == 0):
            return GROW
        if nopen + 2 > opn.size or 2 * (nh + 1) > tab.size:
            return GROW
        cnt[C_ITER] += 1
        goal = cnt[C_GOAL]
        top = opn[nopen - 1]
        H = top
        if goal != NIL and _rand(rng) < p_random:
            H = opn[np.int64(_rand(rng) * nopen)]
        if goal != NIL and hg[H] + hh[H] >= hg[goal]:
            if H == top:
                cnt[C_NOPEN] -= 1
            continue
        if goal == NIL and hh[H] == 0:
            cnt[C_GOAL] = H
            return FIRST
        L = hlq[2 * H]
        if L == NIL:
            if H == top:
                cnt[C_NOPEN] -= 1
            continue
        hlq[2 * H] = lnext[L]
        if lnext[L] == NIL:
            hlq[2 * H + 1] = NIL
        if ldep[L] < N and cnt[C_NL] + D1 + 1 > lpar.size:  # at the memory bound: this subtree is lost
            cnt[C_SKIPPED] += 1
        elif ldep[L] < N:
            _expand_low_level(H, L, hC, hO, hlq, lpar, lag, lvx, ldep, lnext, nbr, deg, emask, group, stack, rng, cnt)
        if not _generate(H, L, hC, hO, lpar, lag, lvx, gr, ws, rng, pibt_num, cnt):
            continue
        h = config_hash(best)
        found, slot = _find(tab, hhash, hC, N, best, h)
        if found != NIL:
            _rewrite(H, found, hC, hpar, hg, hh, hnb, eto, enext, opn, rq, inq, goals, cnt, nbr, deg, wt)
            if cnt[C_NOPEN] < opn.size:
                opn[cnt[C_NOPEN]] = found if _rand(rng) >= p_restart else 0
                cnt[C_NOPEN] += 1
        else:
            if cnt[C_NH] >= hcap:  # the table is at its memory bound: the search is no longer complete
                cnt[C_SKIPPED] += 1
                continue
            g = hg[H] + edge_cost(hC, H, N, best, goals, nbr, deg, wt)
            n = new_node(best, H, g, heuristic(dist, wt, best), hC, hP, hO, hpar, hg, hh, hhash, hlq, hnb, lpar, lag,
                         lvx, ldep, lnext, cnt, dist, bpull)  # fmt: skip
            tab[slot] = n
            _add_edge(H, n, hnb, eto, enext, cnt)
            opn[cnt[C_NOPEN]] = n
            cnt[C_NOPEN] += 1
    return RUNNING


@njit(cache=True, nogil=True)
def pibt_step(q, order, gr, ws, rng):
    """One step of PIBT alone (no search) from configuration ``q`` in agent ``order``; the next
    configuration is left in ``ws[1]``, the owed pulls in ``ws[16]``. False when PIBT fails or its result is not
    collision-free."""
    nbr, deg, dist, goals, emask, group, vx, vy, rad, woff, margin, mode, flg_swap, wt, scat = gr
    qf, qto, _, occ_now, occ_next, touched, cand, ncand, kidx, swp, stack, blk, nblk, bcur, keys, mark, pull, _ = ws
    N = q.size
    for i in range(N):
        qf[i] = q[i]
        occ_now[q[i]] = i
    qto[:] = NIL
    pull[:] = NIL
    code = _configure(order, mode, flg_swap, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, occ_next,
                      touched, 0, cand, ncand, kidx, swp, stack, keys, rng, blk, nblk, bcur, vx, vy, rad, woff,
                      margin, mark, pull)  # fmt: skip
    for i in range(N):
        occ_now[q[i]] = NIL
    return code == 0


@njit(cache=True, nogil=True)
def backtrack(node, hpar, hC, N):
    """``(T+1, N)`` configurations from the root to ``node``."""
    k = 0
    n = node
    while n != NIL:
        k += 1
        n = hpar[n]
    out = np.empty((k, N), dtype=np.int32)
    n = node
    for t in range(k - 1, -1, -1):
        out[t] = hC[n * N : (n + 1) * N]
        n = hpar[n]
    return out
