"""Tiny ASCII-map fixtures and scenario builders for the planner tests."""

from __future__ import annotations

from planner import Robot, Scenario, grid_from_rows


def ascii_grid(*rows: str, resolution: float = 1.0, origin=(0.0, 0.0)):
    """Rows as drawn: rows[r] is grid row r (y grows downwards in the drawing)."""
    return grid_from_rows(list(rows), resolution=resolution, origin=origin)


def cell_xy(col: int, row: int, resolution: float = 1.0) -> tuple[float, float]:
    return ((col + 0.5) * resolution, (row + 0.5) * resolution)


def scenario(rows, robots, **kw) -> Scenario:
    """robots: (id, (col, row) start, (col, row) goal[, radius[, speed]])"""
    res = kw.pop("resolution", 1.0)
    grid = ascii_grid(*rows, resolution=res)
    rs = []
    for spec in robots:
        rid, s, g, *rest = spec
        radius = rest[0] if rest else 0.35 * res
        speed = rest[1] if len(rest) > 1 else 1.0
        rs.append(Robot(rid, cell_xy(*s, res), cell_xy(*g, res), radius, speed))
    return Scenario(name=kw.pop("name", "test"), grid=grid, robots=tuple(rs), **kw)
