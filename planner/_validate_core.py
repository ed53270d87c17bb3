"""Compiled broad phase of the independent validator: candidate (robot pair, time window)s by sweep and prune.

Private: use :mod:`planner.validate`. Shares nothing with the planners' collision code. Each robot's box per
window (axis-aligned, over its samples in the window, already grown by its radius and a margin) bounds the
disc over the whole window, because a robot moves linearly between samples. Two robots whose boxes do not
overlap in a window cannot touch in it; every other (pair, window) is a candidate for the exact narrow phase.
Per window the boxes are sorted by their low x and swept (Baraff 1992, "Dynamic simulation of non-penetrating
rigid bodies", sort and sweep), O(N log N + candidates).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def candidate_windows(lo, hi, active, out):  # pragma: no cover - compiled
    """Candidates ``(i, j, w)`` with ``i < j`` and boxes overlapping in window ``w``.

    lo, hi: ``(W, N, 2)`` box corners per window and robot; active: ``(N,)`` bool, a pair is kept when one
    of its robots is active; out: ``(C, 3)`` int64 buffer. Returns the number of candidates, which may
    exceed C (then only the first C are written: call again with a buffer that large).
    """
    nw, n = lo.shape[0], lo.shape[1]
    c = 0
    for w in range(nw):
        order = np.argsort(lo[w, :, 0])
        for a in range(n):
            p = order[a]
            xp, ylo, yhi = hi[w, p, 0], lo[w, p, 1], hi[w, p, 1]
            for b in range(a + 1, n):
                q = order[b]
                if lo[w, q, 0] > xp:
                    break
                if lo[w, q, 1] > yhi or hi[w, q, 1] < ylo:
                    continue
                if not (active[p] or active[q]):
                    continue
                if c < out.shape[0]:
                    out[c, 0] = min(p, q)
                    out[c, 1] = max(p, q)
                    out[c, 2] = w
                c += 1
    return c
