"""Compiled core of trajectories stored together: a fleet's samples ``[t, x, y]`` in one ``(S, 3)`` array, robot
i's rows ``off[i]:off[i + 1]`` (times strictly increasing). Private: used by plan repair
(:mod:`planner.replan.states`) and the prioritized planner's reservations (:mod:`planner.prioritized`).

Positions between samples are computed with the very arithmetic of ``numpy.interp`` (the largest sample time
<= t, then ``slope · (t - t_j) + v_j`` with ``slope = (v_{j+1} - v_j) / (t_{j+1} - t_j)``, held at the ends),
so a result equals :meth:`planner.result.Trajectory.position_at` bit for bit: the bulk paths of plan repair
reproduce the per-robot ones exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _interp(t, times, vals, lo, hi, j):
    """``numpy.interp`` of ``vals[lo:hi]`` at ``t``, ``j`` the largest index with ``times[j] <= t`` (lo - 1:
    none)."""
    if j < lo:
        return vals[lo]
    if j >= hi - 1 or times[j] == t:
        return vals[j]
    slope = (vals[j + 1] - vals[j]) / (times[j + 1] - times[j])
    r = slope * (t - times[j]) + vals[j]
    if math.isnan(r):
        r = slope * (t - times[j + 1]) + vals[j + 1]
        if math.isnan(r) and vals[j] == vals[j + 1]:
            r = vals[j]
    return r


@njit(cache=True, inline="always")
def _last_at_or_before(t, times, lo, hi):
    """The largest index j in [lo, hi) with ``times[j] <= t`` (lo - 1 when there is none)."""
    a, b = lo, hi  # invariant: times[a - 1] <= t < times[b] (sentinels)
    while a < b:
        m = (a + b) >> 1
        if times[m] <= t:
            a = m + 1
        else:
            b = m
    return a - 1


@njit(cache=True, inline="always")
def position(samples, lo, hi, t):
    """Robot position ``(x, y)`` at ``t`` on rows ``lo:hi`` of ``samples`` (held at the ends)."""
    j = _last_at_or_before(t, samples[:, 0], lo, hi)
    return _interp(t, samples[:, 0], samples[:, 1], lo, hi, j), _interp(t, samples[:, 0], samples[:, 2], lo, hi, j)


@njit(cache=True, nogil=True)
def sample_steps(samples, off, tau, out, out_off):
    """Every robot's position at the lattice times ``k·τ``, k = 0..K_i, into ``out[out_off[i] + k]``
    (``out_off`` (N + 1,) from :func:`steps_to_sample`). Segment by segment, its slope computed once (the
    value ``numpy.interp`` computes; a hot loop without a division)."""
    times, xs, ys = samples[:, 0], samples[:, 1], samples[:, 2]
    for i in range(off.size - 1):
        lo, hi = off[i], off[i + 1]
        base, n = out_off[i], out_off[i + 1] - out_off[i]
        k = 0
        while k < n and k * tau < times[lo]:  # before the first sample: held there
            out[base + k, 0], out[base + k, 1] = xs[lo], ys[lo]
            k += 1
        for j in range(lo, hi - 1):
            t0, t1 = times[j], times[j + 1]
            if k >= n or k * tau >= t1:
                continue
            sx = (xs[j + 1] - xs[j]) / (t1 - t0)
            sy = (ys[j + 1] - ys[j]) / (t1 - t0)
            finite = math.isfinite(sx) and math.isfinite(sy)
            while k < n and k * tau < t1:
                t = k * tau
                if t == t0:
                    out[base + k, 0], out[base + k, 1] = xs[j], ys[j]
                elif finite:
                    out[base + k, 0], out[base + k, 1] = sx * (t - t0) + xs[j], sy * (t - t0) + ys[j]
                else:
                    out[base + k, 0] = _interp(t, times, xs, lo, hi, j)
                    out[base + k, 1] = _interp(t, times, ys, lo, hi, j)
                k += 1
        while k < n:  # at and after the last sample: held there
            out[base + k, 0], out[base + k, 1] = xs[hi - 1], ys[hi - 1]
            k += 1


def steps_to_sample(samples: np.ndarray, off: np.ndarray, tau: float, step_eps: float) -> np.ndarray:
    """``(N + 1,)`` offsets of :func:`sample_steps`'s output rows: K_i + 1 rows per robot, K_i =
    ``ceil(t_last / τ - step_eps)`` (the first lattice step at or after its last sample)."""
    last = samples[off[1:] - 1, 0]
    k = np.ceil(last / tau - step_eps).astype(np.int64)
    out = np.zeros(len(k) + 1, dtype=np.int64)
    np.cumsum(k + 1, out=out[1:])
    return out


@njit(cache=True, inline="always")
def _is_centre(x, y, ox, oy, res, tol):
    cx = ox + (math.floor((x - ox) / res) + 0.5) * res
    cy = oy + (math.floor((y - oy) / res) + 0.5) * res
    return abs(cx - x) <= tol and abs(cy - y) <= tol


@njit(cache=True, nogil=True)
def states_at(samples, off, t, eps_t, ox, oy, res):
    """Every robot's state at ``t``: position ``(N, 2)``, the cell (row, col) of the next cell centre of its
    trajectory after t when it is between centres (``(N, 2)``, -1: at a centre or none ahead), and the index
    of its first sample later than ``t + eps_t`` (``(N,)``; ``off[i + 1]``: none)."""
    n = off.size - 1
    pos = np.empty((n, 2))
    entry = np.full((n, 2), -1, dtype=np.int64)
    first = np.empty(n, dtype=np.int64)
    tol = 1e-9 * max(1.0, res)
    after = t + eps_t
    times = samples[:, 0]
    for i in range(n):
        lo, hi = off[i], off[i + 1]
        x, y = position(samples, lo, hi, t)
        pos[i, 0] = x
        pos[i, 1] = y
        f = _last_at_or_before(after, times, lo, hi) + 1
        first[i] = f
        if _is_centre(x, y, ox, oy, res, tol):
            continue
        for k in range(f, hi):
            qx, qy = samples[k, 1], samples[k, 2]
            if math.hypot(qx - x, qy - y) > 1e-9 and _is_centre(qx, qy, ox, oy, res, tol):
                entry[i, 0] = math.floor((qy - oy) / res)
                entry[i, 1] = math.floor((qx - ox) / res)
                break
    return pos, entry, first


@njit(cache=True, nogil=True)
def cut_at(samples, off, first, pos, t, keep):
    """The robots ``keep`` (indices) from ``t`` on, with t as time 0: a first row ``[0, pos]``, then their
    samples later than t (from ``first``) shifted by -t. Returns the rows ``(M, 3)`` and ``(len(keep) + 1,)``
    offsets."""
    out_off = np.zeros(keep.size + 1, dtype=np.int64)
    for a in range(keep.size):
        i = keep[a]
        out_off[a + 1] = out_off[a] + 1 + off[i + 1] - first[i]
    out = np.empty((out_off[-1], 3))
    for a in range(keep.size):
        i = keep[a]
        r = out_off[a]
        out[r, 0] = 0.0
        out[r, 1] = pos[i, 0]
        out[r, 2] = pos[i, 1]
        for k in range(first[i], off[i + 1]):
            r += 1
            out[r, 0] = samples[k, 0] - t
            out[r, 1] = samples[k, 1]
            out[r, 2] = samples[k, 2]
    return out, out_off


@njit(cache=True, nogil=True)
def splice_at(samples, off, rows, t, eps_t, pos, new, new_off):
    """Robots ``rows[a]`` (indices into ``off``): their samples earlier than ``t - eps_t``, then ``[t, pos]``
    (their position at t), then ``new[new_off[a] + 1 : new_off[a + 1]]`` (trajectories from t, whose time 0
    is t) shifted by +t. Returns the rows ``(M, 3)`` and ``(len(rows) + 1,)`` offsets."""
    before = t - eps_t
    head = np.empty(rows.size, dtype=np.int64)
    out_off = np.zeros(rows.size + 1, dtype=np.int64)
    for a in range(rows.size):
        i = rows[a]
        head[a] = _last_at_or_before(before, samples[:, 0], off[i], off[i + 1]) + 1 - off[i]
        if head[a] > 0 and samples[off[i] + head[a] - 1, 0] >= before:  # strictly earlier only
            head[a] -= 1
        out_off[a + 1] = out_off[a] + head[a] + 1 + max(new_off[a + 1] - new_off[a] - 1, 0)
    out = np.empty((out_off[-1], 3))
    for a in range(rows.size):
        i = rows[a]
        r = out_off[a]
        for k in range(head[a]):
            out[r, 0], out[r, 1], out[r, 2] = samples[off[i] + k, 0], samples[off[i] + k, 1], samples[off[i] + k, 2]
            r += 1
        out[r, 0], out[r, 1], out[r, 2] = t, pos[i, 0], pos[i, 1]
        r += 1
        for k in range(new_off[a] + 1, new_off[a + 1]):
            out[r, 0], out[r, 1], out[r, 2] = new[k, 0] + t, new[k, 1], new[k, 2]
            r += 1
    return out, out_off
