"""Regenerate the shipped maps and scenarios in static_maps/ (deterministic; run from the repo root).

python tools/make_static_maps.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from planner import GridMap
from planner.instances import random_instance
from planner.mapio import load_movingai_scen, write_movingai_map

OUT = Path(__file__).resolve().parent.parent / "static_maps"


def _save(name: str, scenario: dict) -> None:
    (OUT / f"{name}.json").write_text(json.dumps(scenario, indent=2) + "\n")


def indoor() -> None:
    """Paper-like indoor scene (Guo & Parker 2002, Sec. V): a 15 m x 10 m room with furniture; three
    robots whose shortest paths cross in the middle."""
    h, w = 20, 30  # 0.5 m cells
    occ = np.zeros((h, w), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[3:6, 5:9] = True  # table
    occ[14:17, 5:8] = True  # cabinet
    occ[3:5, 21:26] = True  # desk
    occ[13:17, 22:24] = True  # shelf
    occ[9:11, 13:17] = True  # pillar block in the middle
    write_movingai_map(occ, OUT / "indoor.map")
    _save(
        "crossing",
        {
            "name": "crossing",
            "map": {"path": "indoor.map", "resolution": 0.5},
            "robots": [
                {"id": "r1", "start": [1.25, 4.75], "goal": [13.75, 5.25], "radius": 0.3, "speed": 1.0},
                {"id": "r2", "start": [7.25, 1.25], "goal": [7.75, 8.75], "radius": 0.3, "speed": 0.8},
                {"id": "r3", "start": [13.75, 1.25], "goal": [1.75, 8.75], "radius": 0.3, "speed": 1.0},
            ],
            "method": "auto",
            "time_limit_s": 10.0,
            "seed": 0,
        },
    )


def office() -> None:
    """An office floor: a central corridor, rooms on both sides with doors, an open-plan area."""
    h, w = 32, 48  # 0.5 m cells: 24 m x 16 m
    occ = np.zeros((h, w), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    # corridor rows 14..17 free; walls above and below it
    occ[13, :] = True
    occ[18, :] = True
    for x in range(0, 36, 9):  # room walls on both sides (the east part is open plan)
        occ[:13, x] = True
        occ[19:, x] = True
    occ[:13, 36] = True
    occ[19:, 36] = True
    for x0 in range(0, 36, 9):  # doors (1.5 m) into each room
        occ[13, x0 + 3 : x0 + 6] = False
        occ[18, x0 + 3 : x0 + 6] = False
    occ[13:19, 36] = True
    occ[14:18, 36] = False  # corridor continues into the open plan
    occ[13, 37:47] = False
    occ[18, 37:47] = False
    occ[5:8, 40:44] = True  # desks in the open plan
    occ[24:27, 40:44] = True
    write_movingai_map(occ, OUT / "office.map")
    c = lambda col, row: [round((col + 0.5) * 0.5, 3), round((row + 0.5) * 0.5, 3)]  # noqa: E731
    _save(
        "office",
        {
            "name": "office",
            "map": {"path": "office.map", "resolution": 0.5},
            "robots": [
                {"id": "mail", "start": c(4, 6), "goal": c(42, 28), "radius": 0.3},
                {"id": "coffee", "start": c(42, 2), "goal": c(13, 24), "radius": 0.3},
                {"id": "cleaner", "start": c(22, 24), "goal": c(30, 6), "radius": 0.35, "speed": 0.6},
                {"id": "guide", "start": c(2, 16), "goal": c(45, 15), "radius": 0.3},
            ],
            # A trolley left in the corridor, not on the robots' map: found by sensing during playback.
            "hidden_obstacles": [c(col, 14) for col in (20, 21)],
            "sensor_range": 2.0,
            "method": "auto",
            "time_limit_s": 10.0,
            "seed": 0,
        },
    )


def warehouse() -> None:
    """A warehouse with shelf rows and aisles (1 m cells), robots crossing between aisles."""
    h, w = 20, 32
    occ = np.zeros((h, w), dtype=bool)
    for r0 in (2, 7, 12):  # shelf blocks, two rows thick, with cross-aisles
        for c0 in (3, 12, 21):
            occ[r0 : r0 + 2, c0 : c0 + 7] = True
    occ[16:18, 3:28] = True
    occ[16:18, 14:17] = False
    write_movingai_map(occ, OUT / "warehouse.map")
    _save(
        "warehouse",
        {
            "name": "warehouse",
            "map": {"path": "warehouse.map"},
            "robots": [
                {"id": "r1", "start": [1.5, 4.5], "goal": [9.5, 4.5], "radius": 0.35, "speed": 1.0},
                {"id": "r2", "start": [10.5, 4.5], "goal": [1.5, 10.5]},
                {"id": "r3", "start": [30.5, 1.5], "goal": [11.5, 15.5]},
                {"id": "r4", "start": [11.5, 0.5], "goal": [29.5, 10.5]},
                {"id": "r5", "start": [20.5, 18.5], "goal": [19.5, 0.5]},
                {"id": "r6", "start": [0.5, 18.5], "goal": [30.5, 18.5]},
            ],
            "method": "auto",
            "time_limit_s": 10.0,
            "seed": 0,
        },
    )


def warehouse_100() -> None:
    """A large warehouse (60 m x 36 m, 1 m cells) with 25 shelf blocks and 100 robots on seeded random
    starts and goals (``planner.instances.random_instance``, seed 7): the scene's large-fleet demo."""
    h, w = 36, 60
    occ = np.zeros((h, w), dtype=bool)
    for r0 in range(3, h - 3, 5):
        for c0 in range(3, w - 3, 11):
            occ[r0 : r0 + 2, c0 : c0 + 8] = True
    write_movingai_map(occ, OUT / "warehouse-100.map")
    inst = random_instance(GridMap(occ, 1.0), 100, seed=7)
    _save(
        "warehouse-100",
        {
            "name": "warehouse-100",
            "map": {"path": "warehouse-100.map"},
            "robots": [
                {"id": r.id, "start": list(r.start), "goal": list(r.goal), "radius": r.radius, "speed": r.speed}
                for r in inst.robots
            ],
            "method": "auto",
            "time_limit_s": 40.0,
            "seed": 0,
        },
    )


def arena() -> None:
    """The blog's arena: starts at (1, 5) and (1, 10), nine goals grouped in the middle among four black
    boxes (cells (col, row); 1 m cells)."""
    n = 17
    occ = np.zeros((n, n), dtype=bool)
    for r0 in (4, 11):
        for c0 in (4, 11):
            occ[r0 : r0 + 2, c0 : c0 + 2] = True
    write_movingai_map(occ, OUT / "arena.map")
    goals = [(c, r) for r in (7, 8, 9) for c in (7, 8, 9)]
    cc = lambda col, row: [col + 0.5, row + 0.5]  # noqa: E731
    _save(
        "arena",
        {
            "name": "arena",
            "map": {"path": "arena.map"},
            "robots": [
                {"id": "a", "start": cc(1, 5), "goal": cc(9, 9)},
                {"id": "b", "start": cc(1, 10), "goal": cc(9, 7)},
            ],
            "method": "auto",
            "time_limit_s": 10.0,
            "seed": 0,
        },
    )
    starts = [(1, 5), (1, 10), (1, 2), (1, 14), (15, 5), (15, 10), (15, 2), (15, 14), (8, 1)]
    _save(
        "arena-9",
        {
            "name": "arena-9",
            "map": {"path": "arena.map"},
            "robots": [
                {"id": f"r{i + 1}", "start": cc(*s), "goal": cc(*g)}
                for i, (s, g) in enumerate(zip(starts, goals, strict=True))
            ],
            "method": "auto",
            "time_limit_s": 20.0,
            "seed": 0,
        },
    )


def hills() -> None:
    """Outdoor terrain: 32 m x 32 m of rolling hills (0.5 m cells). Straight across is shortest but climbs
    the big hill; with the slope weight the path goes round through the saddle."""
    n = 64
    res = 0.5
    y, x = (np.mgrid[0:n, 0:n] + 0.5) * res
    z = 6.0 * np.exp(-((x - 16) ** 2 + (y - 16) ** 2) / (2 * 4.5**2))
    z += 3.0 * np.exp(-((x - 8) ** 2 + (y - 27) ** 2) / (2 * 3.5**2))
    z += 2.5 * np.exp(-((x - 25) ** 2 + (y - 6) ** 2) / (2 * 3.0**2))
    z += 0.15 * np.sin(x / 2.3) * np.cos(y / 3.1)
    np.save(OUT / "hills.npy", z.astype(np.float64))
    _save(
        "hills",
        {
            "name": "hills",
            "map": {"path": "hills.npy", "resolution": res},
            "robots": [
                {"id": "rover1", "start": [2.25, 16.25], "goal": [30.25, 16.25], "radius": 0.5, "speed": 1.0},
                {"id": "rover2", "start": [16.25, 1.25], "goal": [16.25, 30.75], "radius": 0.5, "speed": 1.0},
            ],
            "weights": {"alpha": [1.0, 6.0, 0.0]},
            "method": "auto",
            "time_limit_s": 10.0,
            "seed": 0,
        },
    )


def corridor_bay() -> None:
    """A one-lane corridor with a single side bay (1 m cells): two robots swap ends. Fixed paths admit no
    schedule; a robot has to duck into the bay to let the other pass."""
    occ = np.ones((4, 12), dtype=bool)
    occ[1, 1:11] = False
    occ[2, 2] = False  # the bay
    write_movingai_map(occ, OUT / "corridor-bay.map")
    _save(
        "corridor-bay",
        {
            "name": "corridor-bay",
            "map": {"path": "corridor-bay.map"},
            "robots": [
                {"id": "west", "start": [1.5, 1.5], "goal": [9.5, 1.5], "radius": 0.35, "speed": 1.0},
                {"id": "east", "start": [10.5, 1.5], "goal": [1.5, 1.5], "radius": 0.35, "speed": 1.0},
            ],
            "method": "auto",
            "time_limit_s": 10.0,
            "seed": 0,
        },
    )


def warehouse_fleet() -> None:
    """A warehouse-scale disc scenario for method ``lacam``: 150 robots of mixed radii (0.2–0.45 m) on the
    MovingAI warehouse-20-40-10-2-1 map (1 m cells, 8-connected), starts and goals of its ``gen-1`` scen."""
    n = 150
    entries = load_movingai_scen(OUT / "movingai" / "warehouse-20-40-10-2-1-gen-1.scen", n)
    rng = np.random.default_rng(7)
    radii = np.round(rng.uniform(0.2, 0.45, n), 2)
    robots = [
        {
            "id": f"w{i}",
            "start": [e.start[1] + 0.5, e.start[0] + 0.5],
            "goal": [e.goal[1] + 0.5, e.goal[0] + 0.5],
            "radius": float(radii[i]),
            "speed": 1.0,
        }
        for i, e in enumerate(entries)
    ]
    _save(
        "warehouse-fleet",
        {
            "name": "warehouse-fleet",
            "map": {"path": "movingai/warehouse-20-40-10-2-1.map"},
            "robots": robots,
            "method": "lacam",
            "time_limit_s": 30.0,
            "seed": 0,
        },
    )


if __name__ == "__main__":
    OUT.mkdir(exist_ok=True)
    for make in (indoor, office, warehouse, warehouse_100, arena, hills, corridor_bay, warehouse_fleet):
        make()
