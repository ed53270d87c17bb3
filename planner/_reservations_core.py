"""Compiled core of the reservation table that space-time searches plan against, and its exact collision tests.

Private: used by :mod:`planner._spacetime_core` (prioritized's A*), :mod:`planner.prioritized` (filing the
reservations) and the LNS / SIPP cores. Everything lives in arrays owned by the caller (no jitclass, so that
``cache=True`` works); the kernels release the GIL (``nogil``).

Reservations (the higher-priority robots' trajectories) are stored as positions at every lattice step
``tpos[toff[j] + k]`` for k = 0..K_j (K_j its arrival step; it rests at its goal afterwards, forever), in
open-addressing hash tables of int64 keys (:func:`hget`, :func:`hput`, :func:`hrehash`; the searches keep
their visited states in the same tables). Past ``t_static`` every reserved robot rests.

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

from .grid import jit_padded_index

INF_STEPS = np.int64(1) << np.int64(40)  # a step never reached
EMPTY = np.int64(-1)
_MULT = np.uint64(0x9E3779B97F4A7C15)
_SHIFT = np.uint64(29)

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


@njit(cache=True, nogil=True)
def _grow(a, n):
    b = np.empty(n, dtype=a.dtype)
    b[: a.size] = a
    return b


# ---------------------------------------------------------------------------------------------- geometry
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
