"""Compiled PIBT (Okumura et al., "Priority Inheritance with Backtracking for Iterative Multi-agent Path
Finding", AIJ 2022) for LaCAM*: one synchronous step for every agent not yet constrained, under the vertex and
swap conflicts of MAPF (:func:`_pibt_mapf`) or exact disc geometry (:func:`_pibt_disc`), with LaCAM3's swap
emulation, then an independent check of the result (:func:`_configure`).

Private: :mod:`planner._lacam_core` calls :func:`_configure` for every successor it generates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._spacetime_core import _too_close

NIL = np.int32(-1)


# ---------------------------------------------------------------------------------------------- random
@njit(cache=True, inline="always")
def _rand(rng):
    """xorshift64*: a float in [0, 1)."""
    x = rng[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[0] = x
    return float((x * np.uint64(0x2545F4914F6CDD1D)) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# ---------------------------------------------------------------------------------------------- PIBT
# gr = (nbr, deg, dist, goals, emask, group, vx, vy, rad, woff, margin, mode, flg_swap, wt, scat): the problem
# ws = (qf, qto, best, occ_now, occ_next, touched, cand, ncand, kidx, swp, stack, blk, nblk, bcur, keys, mark, pull,
#       bpull)
# The hot functions take these arrays one by one: unpacking a tuple in every call costs more than the work.
BMAX = 16  # unassigned robots one disc move may have to push away


@njit(cache=True, inline="always")
def _way_on(vp, vl, nbr, deg, occ_now, goals):
    """Walking a corridor from vp into vl: the number of ways on from vl (not back to vp, not into a dead end
    where an agent rests at its goal) and the last of them (NIL when none)."""
    n = deg[vl]
    tmp = NIL
    for k in range(deg[vl]):
        u = nbr[vl, k]
        a = occ_now[u]
        if u == vp or (deg[u] == 1 and a != NIL and goals[a] == u):
            n -= 1
        else:
            tmp = u
    return n, tmp


@njit(cache=True, nogil=True)
def _swap_required(pusher, puller, vp0, vl0, nbr, deg, dist, occ_now, goals):
    vp, vl = vp0, vl0
    guard = deg.size
    while dist[pusher, vl] < dist[pusher, vp] and guard > 0:
        guard -= 1
        n, tmp = _way_on(vp, vl, nbr, deg, occ_now, goals)
        if n >= 2:
            return False
        if n <= 0:
            break
        vp, vl = vl, tmp
    return dist[puller, vp] < dist[puller, vl] and (dist[pusher, vp] == 0 or dist[pusher, vl] < dist[pusher, vp])


@njit(cache=True, nogil=True)
def _swap_possible(vp0, vl0, nbr, deg, occ_now, goals):
    vp, vl = vp0, vl0
    guard = deg.size
    while vl != vp0 and guard > 0:
        guard -= 1
        n, tmp = _way_on(vp, vl, nbr, deg, occ_now, goals)
        if n >= 2:
            return True
        if n <= 0:
            return False
        vp, vl = vl, tmp
    return False


@njit(cache=True, inline="always")
def _swap_agent(i, nbr, deg, dist, goals, qf, qto, occ_now, cand):
    """LaCAM3's swap emulation: the agent that agent i should pull rather than push, or NIL."""
    c0 = cand[i * (nbr.shape[1] + 1)]
    aj = occ_now[c0]
    if aj != NIL and aj != i and qto[aj] == NIL:
        if _swap_required(i, aj, qf[i], qf[aj], nbr, deg, dist, occ_now, goals):
            if _swap_possible(qf[aj], qf[i], nbr, deg, occ_now, goals):
                return aj
    v = qf[i]
    for k in range(deg[v]):
        ak = occ_now[nbr[v, k]]
        if ak == NIL or c0 == qf[ak]:
            continue
        if _swap_required(ak, i, qf[i], c0, nbr, deg, dist, occ_now, goals):
            if _swap_possible(c0, qf[i], nbr, deg, occ_now, goals):
                return ak
    return NIL


@njit(cache=True, nogil=True)
def _weighted_candidates(i, v, base, m, nbr, deg, wt, cand, keys, rng):
    """Agent i's candidates at v and their keys on terrain (see :func:`_init_agent`), staying last; returns
    the index of staying. Not inlined: the time search's PIBT stays as lean as without terrain."""
    cost, wcost, wait = wt
    n = 0
    for k in range(deg[v]):
        if (m >> k) & 1:
            u = nbr[v, k]
            cand[base + n] = u
            keys[n] = wcost[v, k] + cost[i, u] + _rand(rng)
            n += 1
    cand[base + n] = v
    keys[n] = wait + cost[i, v] + _rand(rng)
    return n


@njit(cache=True, inline="always")
def _init_agent(
    i, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, cand, ncand, kidx, swp, keys, rng, flg_swap
):
    """Agent i's candidate next vertices: the neighbours it may enter and its own, nearest to its goal first
    (ties at random); reversed when a swap must be emulated. Weighted (``wt``, see :func:`step_cost`): a move's
    key is its cost plus the cost-to-go from where it leads, staying's the wait cost plus the cost-to-go."""
    D1 = nbr.shape[1] + 1
    v = qf[i]
    base = i * D1
    n = 0
    m = emask[group[i], v]
    if wt is not None:  # a compile-time branch: None compiles the time search alone
        n = _weighted_candidates(i, v, base, m, nbr, deg, wt, cand, keys, rng)
    else:
        guide = scat[i, v] if scat.shape[0] > 0 else -1  # SUO's guide move (planner._suo_core) goes first
        for k in range(deg[v]):
            if (m >> k) & 1:
                u = nbr[v, k]
                cand[base + n] = u
                keys[n] = -1.0 if k == guide else dist[i, u] + _rand(rng)
                n += 1
        cand[base + n] = v
        keys[n] = dist[i, v] + _rand(rng)
    n += 1
    for a in range(1, n):  # insertion sort, n <= 9
        kv, cv = keys[a], cand[base + a]
        b = a - 1
        while b >= 0 and keys[b] > kv:
            keys[b + 1] = keys[b]
            cand[base + b + 1] = cand[base + b]
            b -= 1
        keys[b + 1] = kv
        cand[base + b + 1] = cv
    ncand[i] = n
    kidx[i] = 0
    swp[i] = NIL
    if flg_swap:
        s = _swap_agent(i, nbr, deg, dist, goals, qf, qto, occ_now, cand)
        if s != NIL:
            swp[i] = s
            for a in range(n // 2):
                t = cand[base + a]
                cand[base + a] = cand[base + n - 1 - a]
                cand[base + n - 1 - a] = t


@njit(cache=True, inline="always")
def _may_move(i, a, b, nbr, deg, emask, group):
    """Agent i may move from vertex a to its neighbour b."""
    m = emask[group[i], a]
    for k in range(deg[a]):
        if nbr[a, k] == b:
            return (m >> k) & 1 == 1
    return False


@njit(cache=True, inline="always")
def _reserve(u, i, occ_next, touched, nt):
    occ_next[u] = i
    touched[nt] = u
    return nt + 1


@njit(cache=True, nogil=True)
def _pibt_mapf(order, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, occ_next, touched, nt, cand,
               ncand, kidx, swp, stack, keys, rng, flg_swap):  # fmt: skip
    """PIBT (priority inheritance with backtracking) under vertex and swap conflicts for every agent not yet in
    ``qto``, in ``order``, without recursion (an explicit stack). Returns (success, number of touched vertices).
    One function for the whole loop: a call per agent with this many arrays would cost more than its work."""
    D1 = nbr.shape[1] + 1
    for k0 in range(order.size):
        i0 = order[k0]
        if qto[i0] != NIL:
            continue
        _init_agent(i0, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, cand, ncand, kidx, swp,
                    keys, rng, flg_swap)  # fmt: skip
        sp = 1
        stack[0] = i0
        ret = -1  # result of the agent just popped: -1 none, 0 failed, 1 succeeded
        while sp > 0:
            i = stack[sp - 1]
            base = i * D1
            if ret == 0:
                kidx[i] += 1
            if ret != 1:
                ret = -1
                pushed = False
                while kidx[i] < ncand[i]:
                    u = cand[base + kidx[i]]
                    if occ_next[u] != NIL:
                        kidx[i] += 1
                        continue
                    j = occ_now[u]
                    if j != NIL and qto[j] == qf[i]:
                        kidx[i] += 1
                        continue
                    nt = _reserve(u, i, occ_next, touched, nt)
                    qto[i] = u
                    if j != NIL and u != qf[i] and qto[j] == NIL:
                        _init_agent(j, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, cand, ncand,
                                    kidx, swp, keys, rng, flg_swap)  # fmt: skip
                        stack[sp] = j
                        sp += 1
                        pushed = True
                        break
                    ret = 1
                    break
                if pushed:
                    continue
                if ret == -1:  # no candidate left: stay, and report failure to the pusher
                    nt = _reserve(qf[i], i, occ_next, touched, nt)
                    qto[i] = qf[i]
                    sp -= 1
                    ret = 0
                    continue
            # agent i succeeded at candidate kidx[i]: pull the swap partner into the vacated vertex
            s = swp[i]
            if (
                flg_swap
                and kidx[i] == 0
                and s != NIL
                and qto[s] == NIL
                and occ_next[qf[i]] == NIL
                and _may_move(s, qf[s], qf[i], nbr, deg, emask, group)
            ):
                nt = _reserve(qf[i], s, occ_next, touched, nt)
                qto[s] = qf[i]
            sp -= 1
            ret = 1
        if ret != 1:
            return False, nt
    return True, nt


@njit(cache=True, inline="always")
def _moves_clash(i, a, b, j, c, d, vx, vy, rad, margin):
    """Robot i driving a → b and robot j driving c → d during the same step come closer than
    r_i + r_j + margin (exact closest approach of two linear motions, the space-time planner's test)."""
    return _too_close(vx[a], vy[a], vx[b], vy[b], vx[c], vy[c], vx[d], vy[d], rad[i] + rad[j] + margin)


@njit(cache=True, nogil=True)
def clashes_assigned(i, u, qf, qto, occ_now, vx, vy, rad, woff, margin):
    """Robot i driving qf[i] → u clashes with the move of a robot already assigned one (exact geometry)."""
    a = qf[i]
    for o in range(woff.size):
        w = a + woff[o]
        j = occ_now[w]
        if j != NIL and j != i and qto[j] != NIL and _moves_clash(i, a, u, j, w, qto[j], vx, vy, rad, margin):
            return True
    return False


@njit(cache=True, nogil=True)
def _disc_check(i, u, qf, qto, occ_now, blk, vx, vy, rad, woff, margin):
    """Robot i driving qf[i] → u: -1 when it clashes with an assigned robot's move (or would push more than
    BMAX robots); otherwise the number of unassigned robots it clashes with if they stayed put, written to
    blk[i]."""
    a = qf[i]
    nb = 0
    for o in range(woff.size):
        w = a + woff[o]
        j = occ_now[w]
        if j == NIL or j == i:
            continue
        if qto[j] != NIL:
            if _moves_clash(i, a, u, j, w, qto[j], vx, vy, rad, margin):
                return -1
        elif _moves_clash(i, a, u, j, w, w, vx, vy, rad, margin):
            if nb >= BMAX:
                return -1
            blk[i * BMAX + nb] = j
            nb += 1
    return nb


@njit(cache=True, nogil=True)
def _pibt_disc(order, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, cand, ncand, kidx, swp, stack,
               keys, rng, blk, nblk, bcur, vx, vy, rad, woff, margin, flg_swap, trail, mark, pull):  # fmt: skip
    """PIBT for disc robots (every agent not yet in ``qto``, in ``order``): a move is checked against every
    assigned robot's move by exact geometry, and every unassigned robot that could not stay put beside it
    inherits the priority, in turn. A move may push several robots, so a candidate whose pushed robots cannot
    all move away is undone with everything planned below it (a trail of assignments) before the next
    candidate is tried; the work is bounded (then it fails). Explicit stack."""
    D1 = nbr.shape[1] + 1
    budget = 64 * order.size + 1024
    tl = 0
    for k0 in range(order.size):
        i0 = order[k0]
        if qto[i0] != NIL:
            continue
        _init_agent(i0, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, cand, ncand, kidx, swp,
                    keys, rng, flg_swap)  # fmt: skip
        sp = 1
        stack[0] = i0
        ret = -1
        while sp > 0:
            i = stack[sp - 1]
            if ret == 1:
                bcur[i] += 1
            elif ret == 0:  # a pushed robot could not move away: undo this candidate and all below it
                while tl > mark[i]:
                    tl -= 1
                    qto[trail[tl]] = NIL
                kidx[i] += 1
            ret = -1
            if qto[i] == NIL:
                while kidx[i] < ncand[i]:
                    budget -= 1
                    u = cand[i * D1 + kidx[i]]
                    nb = _disc_check(i, u, qf, qto, occ_now, blk, vx, vy, rad, woff, margin)
                    if nb < 0:
                        kidx[i] += 1
                        continue
                    mark[i] = tl
                    qto[i] = u
                    trail[tl] = i
                    tl += 1
                    nblk[i] = nb
                    bcur[i] = 0
                    break
                if qto[i] == NIL or budget < 0:
                    if sp == 1:  # the top agent cannot even stay (constraints, or the work bound)
                        return False
                    sp -= 1
                    ret = 0
                    continue
            pushed = False
            while bcur[i] < nblk[i]:
                j = blk[i * BMAX + bcur[i]]
                if qto[j] != NIL:  # planned meanwhile, against this move
                    bcur[i] += 1
                    continue
                _init_agent(j, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, cand, ncand, kidx,
                            swp, keys, rng, flg_swap)  # fmt: skip
                stack[sp] = j
                sp += 1
                pushed = True
                break
            if pushed:
                continue
            # success: pull the swap partner into the vacated cell when that move clashes with nobody
            # (a pull that clashes, typically following round a corner, is owed: ``pull`` lets s go first next)
            s = swp[i]
            if flg_swap and kidx[i] == 0 and s != NIL and qto[s] == NIL:
                if (
                    _may_move(s, qf[s], qf[i], nbr, deg, emask, group)
                    and _disc_check(s, qf[i], qf, qto, occ_now, blk, vx, vy, rad, woff, margin) == 0
                ):
                    qto[s] = qf[i]
                    trail[tl] = s
                    tl += 1
                else:
                    pull[s] = i
            sp -= 1
            ret = 1
    return True


@njit(cache=True, nogil=True)
def _valid(mode, qf, qto, occ_now, occ_next, vx, vy, rad, woff, margin):
    """The configuration qf → qto is collision-free: an independent check of PIBT's result."""
    N = qf.size
    if mode == 0:
        for i in range(N):
            if occ_next[qto[i]] != i:
                return False
            j = occ_now[qto[i]]
            if j != NIL and j != i and qto[j] == qf[i]:
                return False
        return True
    for i in range(N):
        a = qf[i]
        for o in range(woff.size):
            w = a + woff[o]
            j = occ_now[w]
            if j > i and _moves_clash(i, a, qto[i], j, w, qto[j], vx, vy, rad, margin):
                return False
    return True


@njit(cache=True, nogil=True)
def _configure(order, mode, flg_swap, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, occ_next,
               touched, nt, cand, ncand, kidx, swp, stack, keys, rng, blk, nblk, bcur, vx, vy, rad, woff, margin,
               mark, pull):  # fmt: skip
    """PIBT for every agent not yet in ``qto``, in ``order``, then the independent check; occ_next is cleared.
    Disc mode: ``pull[s] = i`` where robot i reversed to let s pass but s could not follow in the same step.
    Returns 0 when qto is a collision-free successor of qf, 1 when PIBT failed, 2 when its result was not
    collision-free (a bug the check caught)."""
    if mode == 0:
        ok, nt = _pibt_mapf(order, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, occ_next,
                            touched, nt, cand, ncand, kidx, swp, stack, keys, rng, flg_swap)  # fmt: skip
    else:
        ok = _pibt_disc(order, nbr, deg, dist, wt, scat, goals, emask, group, qf, qto, occ_now, cand, ncand, kidx,
                        swp, stack, keys, rng, blk, nblk, bcur, vx, vy, rad, woff, margin, flg_swap, touched,
                        mark, pull)  # fmt: skip
    code = 1
    if ok:
        code = 0 if _valid(mode, qf, qto, occ_now, occ_next, vx, vy, rad, woff, margin) else 2
    for k in range(nt):
        occ_next[touched[k]] = NIL
    return code
