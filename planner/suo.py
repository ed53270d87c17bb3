"""Space utilisation optimisation (SUO) for LaCAM's PIBT, after LaCAM3 (Okumura, AAMAS 2024): guide paths
that meet each other as rarely as possible, computed before the search (the kernels and the method are in
:mod:`planner._suo_core`; docs/lacam.md has the measurements).

Private to :mod:`planner.lacam`, which calls :func:`guides` once, at its first run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _suo_core as core

__all__ = ["SHARE", "Guides", "guides", "no_guidance"]

#: A guide is at most MARGIN steps longer than the shortest path (LaCAM3's SCATTER_MARGIN); ROUNDS rounds over
#: the agents that still collide; EXPANSIONS A* expansions per guide; MAX_STATES (vertex, step) states at most
#: (the collision table and the closed set, 4 bytes each; above it no guides).
MARGIN = 10
ROUNDS = 2
EXPANSIONS = 50_000
MAX_STATES = 40_000_000
#: a collision's weight in steps (0: fewest collisions first, as LaCAM3). Measured on warehouse-20-40-10-2-1
#: with 1000 agents (CPU s of SUO, first solution's SOC; 292317 without guides): fewest first, one round
#: 4.4 s, 210378; weight 2, one round 2.0 s, 210711; two rounds 2.9 s, 202580
WEIGHT = 2
SHARE = 0.25  # of the time to the deadline, at most (checked between chunks of agents)
_CHUNK = 64


@dataclass(frozen=True)
class Guides:
    """SUO's result. ``guidance[i, v]``: agent i's guide move from vertex v (the index k of ``nbr[v, k]``, or
    ``NO_GUIDE``), None when SUO was skipped; ``paths[i, :steps[i] + 1]``: agent i's guide; ``stats``: the
    collisions after each round, seconds, whether the deadline cut it short (or why it was skipped)."""

    guidance: npt.NDArray[np.int8] | None
    paths: npt.NDArray[np.int32] | None
    steps: npt.NDArray[np.int64] | None
    stats: dict[str, Any]


def no_guidance() -> npt.NDArray[np.int8]:
    """The guidance PIBT reads when there is none (an empty table)."""
    return np.zeros((0, 0), dtype=np.int8)


def guides(nbr, deg, emask, group, dist, starts, goals, start_distance, xs, seed: int, until: float) -> Guides:
    """Guide paths on LaCAM's graph (``nbr``, ``deg``, the moves ``emask[group[i]]`` of each agent, BFS
    distances ``dist[i]`` to its goal): random shortest paths first, then ``ROUNDS`` rounds replanning every
    agent that still collides, in a random order (seeded), until ``until`` (``time.monotonic()``), no collision
    left or a round that does not help. ``xs``: the xorshift state for the shortest paths' ties."""
    t0 = time.monotonic()
    N, V = int(goals.size), int(nbr.shape[0])
    T = int(start_distance.max()) + MARGIN + 1
    if V * T > MAX_STATES or N > core.MAX_AGENTS:
        return Guides(None, None, None, {"skipped": f"{N} agents, {V} vertices x {T} steps: above SUO's bounds"})
    ct = np.zeros(V * T, dtype=np.int32)
    paths = np.zeros((N, T), dtype=np.int32)
    plen = np.zeros(N, dtype=np.int64)
    for i in range(N):
        plen[i] = core.shortest_path(starts[i], nbr, deg, emask[group[i]], dist[i], xs, paths[i])
    rest = np.full(V, T, dtype=np.int64)  # the step from which an agent rests at this vertex, its goal
    core.mark_all(ct, T, paths, plen, goals, rest)
    cap = EXPANSIONS * (nbr.shape[1] + 1) + 1
    work = (
        np.empty(cap, np.int32), np.empty(cap, np.int64), np.empty(cap, np.int32), np.empty(cap, np.int64),
        np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(T, np.int32),
    )  # fmt: skip
    stamp = np.zeros(V * T, dtype=np.int32)
    gen = np.int32(1)
    order_rng = np.random.default_rng(seed)
    history: list[int] = []
    late = False
    for _ in range(ROUNDS):
        order = order_rng.permutation(N).astype(np.int64)
        total = 0
        for c0 in range(0, N, _CHUNK):  # the deadline is checked between chunks of agents
            part, gen = core.suo_round(
                order[c0 : c0 + _CHUNK], nbr, deg, emask, group, dist, starts, goals, MARGIN, WEIGHT, ct, rest, T,
                paths, plen, EXPANSIONS, work, stamp, gen,
            )  # fmt: skip
            total += int(part)
            if time.monotonic() >= until:
                late = True
                break
        if late:
            break
        history.append(total)
        if total == 0 or (len(history) > 1 and history[-1] >= history[-2]):
            break
    guidance = np.full((N, V), core.NO_GUIDE, dtype=np.int8)
    core.guidance(nbr, deg, paths, plen, guidance)
    stats = {"collisions": history, "seconds": round(time.monotonic() - t0, 3), "cut_short": late}
    return Guides(guidance, paths, plen, stats)
