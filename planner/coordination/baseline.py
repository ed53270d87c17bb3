"""A baseline for tests and benchmarks only: the whole coordination diagram as an explicit sparse graph.

scipy's Dijkstra on it gives the optimum the search must match; it allocates the full lattice, so it is for
small instances and never used by the planner.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from .problem import CoordinationProblem

__all__ = ["explicit_lattice_graph"]


def explicit_lattice_graph(problem: CoordinationProblem, owner: int = -1) -> tuple[sparse.csr_matrix, int, int]:
    """The whole diagram as a ``scipy.sparse`` graph with the search's exact f_vp edge costs:
    ``(graph, start node, goal node)``, nodes numbered by ``np.ravel_multi_index`` over ``K + 1``.
    Region nodes have no edges. For baselines and tests only: it allocates the full lattice."""
    lat = problem.lattice
    k_goal = lat.steps
    shape = tuple(int(k) + 1 for k in k_goal)
    n = lat.n_robots
    free = np.ones(shape, dtype=bool)
    for r in problem.regions.nonempty():
        idx: list[slice] = [slice(None)] * n
        idx[r.i] = slice(int(r.lo[0]), int(r.hi[0]))
        idx[r.j] = slice(int(r.lo[1]), int(r.hi[1]))
        view = [1] * n
        view[r.i], view[r.j] = r.mask.shape
        free[tuple(idx)] &= ~r.mask.reshape(view)
    flat_free = free.ravel()
    coords = np.indices(shape).reshape(n, -1)
    active = coords < k_goal[:, None]
    steps = [np.diff(a) for a in lat.arcs]
    w = problem.idle_weights(owner)
    b1 = problem.weights.beta[0]
    src_all, dst_all, cost_all = [], [], []
    for action in range(1, 1 << n):
        mv = np.array([(action >> r) & 1 for r in range(n)], dtype=bool)
        ok = flat_free & np.all(active[mv], axis=0)
        src = np.flatnonzero(ok)
        kk = coords[:, src]
        dst = np.ravel_multi_index(tuple(kk + mv[:, None]), shape)
        keep = flat_free[dst]
        src, dst, kk = src[keep], dst[keep], kk[:, keep]
        d2 = sum(steps[r][kk[r]] ** 2 for r in range(n) if mv[r])
        idle = sum(w[r] * active[r, src] for r in range(n) if not mv[r])
        src_all.append(src)
        dst_all.append(dst)
        cost_all.append(b1 * np.sqrt(d2) + idle)
    size = int(np.prod(shape))
    graph = sparse.csr_matrix(
        (np.concatenate(cost_all), (np.concatenate(src_all), np.concatenate(dst_all))), shape=(size, size)
    )
    return graph, 0, size - 1
