"""Compiled space utilisation optimisation (SUO) for LaCAM's PIBT, after LaCAM3 (Okumura, "Engineering
LaCAM*: Towards Real-time, Large-scale, and Near-optimal Multi-agent Pathfinding", AAMAS 2024): before the
search, every agent gets a guide path, at most ``margin`` steps longer than its shortest, that meets the
other agents' guide paths as rarely as possible in space and time; PIBT then tries the guide's next move
first (:mod:`planner._pibt_core`). Agents that would all queue through one corridor at once are spread over
parallel ones and over time, so the first solution waits less.

A guide path is found by A* over (vertex, step) states ordered by (collisions, steps + distance to go),
deeper first among equals. A collision is entering a vertex at a step another guide occupies it (``ct``:
per vertex and step, the count in the low ``_CBITS`` bits and the last agent entered above them), swapping
with that agent along an edge, or entering another agent's goal once it rests there (``rest``). Rounds
replan every agent against the others' current guides.
Private: :mod:`planner.suo` calls :func:`suo_round` and :func:`guidance`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._pibt_core import _rand
from ._spacetime_core import _heap_pop, _heap_push

NO_GUIDE = np.int8(-1)
_CBITS = 12  # ct: count bits (agents at one vertex and step); the agent id + 1 above them
_CMASK = (1 << _CBITS) - 1
MAX_AGENTS = (1 << (31 - _CBITS)) - 1


@njit(cache=True, nogil=True)
def shortest_path(s, nbr, deg, m_of, dist_i, rng, out):
    """A shortest path from vertex ``s`` down ``dist_i`` (ties at random) into ``out``; returns its number of
    steps. ``m_of[v]``: the agent's allowed moves from v (bit k: to ``nbr[v, k]``)."""
    v = s
    out[0] = v
    t = 0
    while dist_i[v] > 0:
        best = -1
        seen = 0
        m = m_of[v]
        for k in range(deg[v]):
            u = nbr[v, k]
            if (m >> k) & 1 and dist_i[u] == dist_i[v] - 1:
                seen += 1
                if _rand(rng) * seen < 1.0:
                    best = u
        v = best
        t += 1
        out[t] = v
    return t


@njit(cache=True, inline="always")
def _mark(ct, T, i, path, n, add):
    """Enter (``add``) or remove agent i's guide ``path[0..n]`` in the collision table."""
    for t in range(n + 1):
        s = path[t] * T + t
        c = ct[s] & _CMASK
        if add:
            ct[s] = (c + 1) | ((i + 1) << _CBITS)
        else:
            who = ct[s] >> _CBITS
            ct[s] = (c - 1) | ((0 if who == i + 1 else who) << _CBITS)


@njit(cache=True, nogil=True)
def mark_all(ct, T, paths, plen, goals, rest):
    """Enter every agent's guide path in the collision table, and its rest at its goal."""
    for i in range(plen.size):
        _mark(ct, T, i, paths[i], plen[i], True)
        rest[goals[i]] = plen[i]


@njit(cache=True, inline="always")
def _collisions(v, u, t, T, ct, rest, paths, plen):
    """Collisions of the move v → u during step t → t + 1 with the other guides (see the module)."""
    s = u * T + t + 1
    c = ct[s] & _CMASK
    if t + 1 >= rest[u]:
        c += 1
    if u != v:
        j = (ct[u * T + t] >> _CBITS) - 1  # an agent at u at t: does it go to v?
        if j >= 0 and t + 1 <= plen[j] and paths[j, t + 1] == v:
            c += 1
    return c


@njit(cache=True, nogil=True)
def _guide(s, nbr, deg, m_of, dist_i, margin, cw, ct, rest, paths, plen, T, max_exp, nv, nt, npar, ncl, hkeys, hsubs,
           hvals, stamp, gen, out):  # fmt: skip
    """One agent's guide (see the module) into ``out``: returns (steps, collisions), steps -1 when
    ``max_exp`` expansions did not reach the goal. ``stamp[v * T + t] == gen``: state closed."""
    L = dist_i[s]
    tmax = min(L + margin, T - 1)
    w = np.int64(T + 1) if cw <= 0 else np.int64(cw)  # a collision's weight (T + 1: fewest collisions first)
    n_nodes = 1
    nv[0], nt[0], npar[0], ncl[0] = s, 0, -1, 0
    size = _heap_push(hkeys, hsubs, hvals, 0, np.int64(L), np.int64(0), 0)
    exp = 0
    while size > 0:
        node, size = _heap_pop(hkeys, hsubs, hvals, size)
        v, t = nv[node], nt[node]
        st = v * T + t
        if stamp[st] == gen:
            continue
        stamp[st] = gen
        coll = ncl[node]
        if dist_i[v] == 0:
            n = t
            while node >= 0:
                out[nt[node]] = nv[node]
                node = npar[node]
            return n, coll
        exp += 1
        if exp > max_exp or n_nodes + deg[v] + 1 > nv.size or size + deg[v] + 1 > hkeys.size:
            return -1, coll
        m = m_of[v]
        for k in range(deg[v] + 1):
            u = v if k == deg[v] else nbr[v, k]
            if k < deg[v] and not (m >> k) & 1:
                continue
            t2 = t + 1
            if t2 + dist_i[u] > tmax or stamp[u * T + t2] == gen:
                continue
            c2 = coll + _collisions(v, u, t, T, ct, rest, paths, plen)
            nv[n_nodes], nt[n_nodes], npar[n_nodes], ncl[n_nodes] = u, t2, node, c2
            size = _heap_push(hkeys, hsubs, hvals, size, c2 * w + t2 + dist_i[u], np.int64(-t2), n_nodes)
            n_nodes += 1
    return -1, np.int64(0)


@njit(cache=True, nogil=True)
def suo_round(order, nbr, deg, emask, group, dist, starts, goals, margin, cw, ct, rest, T, paths, plen, max_exp,
              work, stamp, gen):  # fmt: skip
    """Replan the guide of every agent in ``order`` against the others' (kept when no better in collisions,
    or when its search ran out of expansions); returns (collisions of all guides, next ``gen``). A guide's
    resting at its goal counts for the others, not for itself."""
    nv, nt, npar, ncl, hkeys, hsubs, hvals, buf = work
    total = np.int64(0)
    for i in order:
        m_of = emask[group[i]]
        _mark(ct, T, i, paths[i], plen[i], False)
        g = goals[i]
        rest[g] = T
        old = np.int64(0)
        for t in range(plen[i]):
            old += _collisions(paths[i, t], paths[i, t + 1], t, T, ct, rest, paths, plen)
        n, coll = -1, old
        if old > 0:  # a guide without collisions stays
            n, coll = _guide(starts[i], nbr, deg, m_of, dist[i], margin, cw, ct, rest, paths, plen, T, max_exp, nv, nt,
                             npar, ncl, hkeys, hsubs, hvals, stamp, gen, buf)  # fmt: skip
            gen += 1
        if n >= 0 and coll < old:
            paths[i, : n + 1] = buf[: n + 1]
            plen[i] = n
            total += coll
        else:
            total += old
        _mark(ct, T, i, paths[i], plen[i], True)
        rest[g] = plen[i]
    return total, gen


@njit(cache=True, nogil=True)
def guidance(nbr, deg, paths, plen, out):
    """``out[i, v]``: the index k of agent i's guide move from v (to ``nbr[v, k]``), NO_GUIDE where its guide
    does not leave v (never there, or it waits there last)."""
    for i in range(plen.size):
        for t in range(plen[i]):
            v, u = paths[i, t], paths[i, t + 1]
            if u == v:
                continue
            for k in range(deg[v]):
                if nbr[v, k] == u:
                    out[i, v] = k
                    break
