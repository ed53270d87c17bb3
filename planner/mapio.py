"""Reading and writing maps: MovingAI ``.map``/``.scen``, ROS map_server ``.yaml`` + PGM/PNG, heightmaps
(``.npy``, 8/16-bit PNG with a height scale), inline ASCII rows, and the scenario's ``map`` object.

Conventions (../shared/interfaces.md): a MovingAI row r is the r-th line after ``map`` and becomes grid
row r; images (ROS maps and PNG heightmaps) follow ROS, so the image's bottom row becomes grid row 0;
``.npy`` heightmaps are indexed ``[row, col]`` like the grid.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import InputError, MapFormatError
from .limits import MAX_HEIGHT
from .maps import GridMap

__all__ = [
    "MOVINGAI_FREE",
    "MOVINGAI_OBSTACLE",
    "ScenEntry",
    "default_map_dirs",
    "grid_from_rows",
    "load_heightmap",
    "load_map",
    "load_movingai_map",
    "load_movingai_scen",
    "load_ros_map",
    "map_from_spec",
    "resolve_map_path",
    "rows_from_grid",
    "write_movingai_map",
]

MOVINGAI_FREE = frozenset(".GS")
MOVINGAI_OBSTACLE = frozenset("@OTW")


def default_map_dirs() -> tuple[Path, ...]:
    """The shipped ``static_maps/`` folder of this source tree."""
    return (Path(__file__).resolve().parent.parent / "static_maps",)


# ---------------------------------------------------------------------------------------------- MovingAI
def _parse_ascii_rows(rows: Sequence[str], where: str, first_line: int = 1) -> npt.NDArray[np.bool_]:
    if len(rows) == 0:
        raise MapFormatError(where, "the map has no rows")
    width = len(rows[0])
    occ = np.zeros((len(rows), width), dtype=bool)
    for r, row in enumerate(rows):
        if len(row) != width:
            raise MapFormatError(where, f"row {r} has {len(row)} cells, the first row has {width}", line=first_line + r)
        for c, ch in enumerate(row):
            if ch in MOVINGAI_OBSTACLE:
                occ[r, c] = True
            elif ch not in MOVINGAI_FREE:
                raise MapFormatError(
                    where,
                    f"unknown cell character {ch!r} at row {r}, col {c} (free: . G S; obstacle: @ O T W)",
                    line=first_line + r,
                )
    return occ


def grid_from_rows(
    rows: Sequence[str],
    *,
    resolution: float = 1.0,
    origin: Sequence[float] = (0.0, 0.0),
    heightmap: npt.ArrayLike | None = None,
) -> GridMap:
    """A grid from inline ASCII rows (MovingAI characters); ``rows[r]`` is grid row r."""
    if isinstance(rows, str) or not all(isinstance(r, str) for r in rows):
        raise InputError("rows must be a list of strings", field="map.rows")
    occ = _parse_ascii_rows(list(rows), "map.rows", first_line=0)
    return _grid(occ, resolution, origin, heightmap, "map")


def rows_from_grid(grid: GridMap | npt.ArrayLike) -> list[str]:
    """Inline ASCII rows (``.`` free, ``@`` obstacle) of a grid: the inverse of :func:`grid_from_rows`."""
    occ = np.asarray(grid.occupancy if isinstance(grid, GridMap) else grid, dtype=bool)
    return ["".join("@" if v else "." for v in row) for row in occ]


def load_movingai_map(path: str | Path) -> npt.NDArray[np.bool_]:
    """Occupancy ``(H, W)`` of a MovingAI ``.map`` file (header ``type``/``height``/``width``/``map``)."""
    p = Path(path)
    lines = _read_text(p).splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) == 2:
            header[parts[0].lower()] = parts[1]
        elif parts:
            raise MapFormatError(str(p), f"unexpected header line {lines[i]!r}", line=i + 1)
        i += 1
    if i == len(lines):
        raise MapFormatError(str(p), "no 'map' line: not a MovingAI .map file")
    try:
        height, width = int(header["height"]), int(header["width"])
    except (KeyError, ValueError):
        raise MapFormatError(str(p), "the header needs integer 'height' and 'width' lines") from None
    rows = [ln.rstrip("\r\n") for ln in lines[i + 1 : i + 1 + height]]
    if len(rows) != height:
        raise MapFormatError(str(p), f"header says height {height}, file has {len(rows)} map rows")
    occ = _parse_ascii_rows(rows, str(p), first_line=i + 2)
    if occ.shape[1] != width:
        raise MapFormatError(str(p), f"header says width {width}, rows have {occ.shape[1]} cells")
    return occ


def write_movingai_map(grid: GridMap | npt.ArrayLike, path: str | Path) -> None:
    """Write a MovingAI octile ``.map`` (``.`` free, ``@`` obstacle); row r is the r-th map line."""
    rows = rows_from_grid(grid)
    body = "\n".join(rows)
    Path(path).write_text(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")


@dataclass(frozen=True)
class ScenEntry:
    """One agent of a MovingAI ``.scen`` file; cells are (row, col)."""

    bucket: int
    map_name: str
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def load_movingai_scen(path: str | Path, agents: int | None = None) -> list[ScenEntry]:
    """The first ``agents`` entries (all when None) of a MovingAI ``.scen`` file.

    Lines give (col, row) of start and goal; they are returned as (row, col).
    """
    p = Path(path)
    lines = _read_text(p).splitlines()
    out: list[ScenEntry] = []
    for n, line in enumerate(lines, start=1):
        if not line.strip() or line.lower().startswith("version"):
            continue
        parts = line.split("\t") if "\t" in line else line.split()
        if len(parts) != 9:
            raise MapFormatError(str(p), f"expected 9 fields, got {len(parts)}", line=n)
        try:
            bucket = int(parts[0])
            sc, sr, gc, gr = (int(v) for v in parts[4:8])
            opt = float(parts[8])
        except ValueError:
            raise MapFormatError(str(p), "non-numeric start, goal or length field", line=n) from None
        out.append(ScenEntry(bucket, parts[1], (sr, sc), (gr, gc), opt))
        if agents is not None and len(out) >= agents:
            break
    if agents is not None and len(out) < agents:
        raise InputError(f"{p} has only {len(out)} agents, {agents} were asked for", field="agents")
    return out


# ---------------------------------------------------------------------------------------------- ROS
def load_ros_map(path: str | Path) -> GridMap:
    """A ROS map_server map: ``.yaml`` (image, resolution, origin, negate, occupied_thresh, free_thresh,
    mode) and its PGM/PNG. Unknown cells (between the thresholds) are treated as obstacles."""
    import yaml

    p = Path(path)
    try:
        meta = yaml.safe_load(_read_text(p))
    except yaml.YAMLError as exc:
        raise MapFormatError(str(p), f"not valid YAML ({exc.__class__.__name__})") from None
    if not isinstance(meta, dict):
        raise MapFormatError(str(p), "expected a YAML mapping with image, resolution and origin")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapFormatError(str(p), f"missing key {key!r}")
    mode = str(meta.get("mode", "trinary")).lower()
    if mode not in ("trinary", "scale"):
        raise MapFormatError(str(p), f"mode {mode!r} is not supported (trinary or scale)")
    origin = meta["origin"]
    if not isinstance(origin, list) or len(origin) not in (2, 3):
        raise MapFormatError(str(p), "origin must be [x, y, yaw]")
    if len(origin) == 3 and abs(float(origin[2])) > 1e-9:
        raise MapFormatError(str(p), f"a rotated map origin (yaw {origin[2]}) is not supported")
    img = _read_image(p.parent / str(meta["image"]))
    if img.ndim == 3:
        img = img[..., :3].mean(axis=2) if img.shape[2] >= 3 else img[..., 0]
    # Normalise 16-bit images too: map_server works on the 0..1 range.
    peak = 65535.0 if img.max(initial=0) > 255 else 255.0
    v = img.astype(np.float64) / peak
    p_occ = v if int(meta.get("negate", 0)) else 1.0 - v
    free_thresh = float(meta.get("free_thresh", 0.196))
    # map_server: free below free_thresh, occupied above occupied_thresh, unknown between; a planner
    # must not drive into the unknown, so everything that is not free is an obstacle here.
    occupied = p_occ >= free_thresh
    return _grid(np.flipud(occupied), float(meta["resolution"]), origin[:2], None, str(p))


# ---------------------------------------------------------------------------------------------- terrain
def load_heightmap(path: str | Path, *, height_scale: float = 1.0, height_offset: float = 0.0) -> np.ndarray:
    """``(H, W)`` heights (m) from ``.npy`` (metres, ``[row, col]``) or an 8/16-bit PNG
    (``value · height_scale + height_offset``, image bottom row = grid row 0)."""
    p = Path(path)
    if p.suffix.lower() == ".npy":
        try:
            z = np.load(p, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise MapFormatError(str(p), f"not a readable .npy array ({exc})") from None
        z = np.asarray(z, dtype=np.float64)
    elif p.suffix.lower() in (".png", ".pgm", ".tif", ".tiff"):
        img = _read_image(p)
        if img.ndim == 3:
            img = img[..., 0]
        z = np.flipud(img.astype(np.float64)) * height_scale + height_offset
    else:
        raise MapFormatError(str(p), "a heightmap must be .npy or a grayscale PNG")
    if z.ndim != 2:
        raise MapFormatError(str(p), f"a heightmap must be 2-D, got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise MapFormatError(str(p), "the heightmap holds non-finite heights")
    return z


def _terrain_map(path: Path, spec: Mapping[str, Any]) -> GridMap:
    z = load_heightmap(path, height_scale=_num(spec, "height_scale", 1.0), height_offset=0.0)
    return _grid(np.zeros(z.shape, dtype=bool), _num(spec, "resolution", 1.0), _origin(spec), z, "map")


# ---------------------------------------------------------------------------------------------- the spec
_FILE_LOADERS: dict[str, Callable[[Path, Mapping[str, Any]], GridMap]] = {
    ".map": lambda p, s: _grid(load_movingai_map(p), _num(s, "resolution", 1.0), _origin(s), None, "map"),
    ".yaml": lambda p, s: _ros_from_spec(p, s),
    ".yml": lambda p, s: _ros_from_spec(p, s),
    ".npy": _terrain_map,
    ".png": _terrain_map,
}


def _ros_from_spec(path: Path, spec: Mapping[str, Any]) -> GridMap:
    for key in ("resolution", "origin"):
        if key in spec:
            raise InputError(f"{key} comes from the ROS .yaml file; remove it from the scenario", field="map")
    return load_ros_map(path)


def resolve_map_path(name: str | Path, search_dirs: Sequence[Path]) -> Path:
    """The first existing ``dir / name`` (an absolute name is taken as is)."""
    p = Path(name)
    if p.is_absolute():
        if p.is_file():
            return p
    else:
        for d in search_dirs:
            if (Path(d) / p).is_file():
                return Path(d) / p
    raise InputError(f"map file {str(name)!r} not found (looked in {', '.join(map(str, search_dirs))})")


def load_map(path: str | Path, **spec: Any) -> GridMap:
    """A grid from a file: ``.map``, ``.yaml``/``.yml`` (ROS), ``.npy``/``.png`` (terrain only).
    ``spec`` holds the scenario ``map`` object's other keys (resolution, origin, heightmap, ...)."""
    return map_from_spec({"path": str(path), **spec}, base_dir=Path(path).parent, map_dirs=())


def map_from_spec(
    spec: Mapping[str, Any], *, base_dir: Path | None = None, map_dirs: Sequence[Path] | None = None
) -> GridMap:
    """The scenario's ``map`` object → GridMap.

    ``{"path": ...}`` is looked up relative to ``base_dir`` and then ``map_dirs`` (default: the shipped
    ``static_maps/``); ``{"rows": [...]}`` is inline. Optional keys: ``resolution`` (m/cell),
    ``origin`` ([x, y]), ``heightmap`` (a ``.npy``/PNG path or inline rows of heights in metres),
    ``height_scale`` (m per PNG unit), ``max_slope`` (rad: steeper cells become obstacles).
    """
    if not isinstance(spec, Mapping):
        raise InputError("map must be an object with 'path' or 'rows'", field="map")
    dirs = tuple(d for d in ([base_dir] if base_dir else []) + list(map_dirs or default_map_dirs()))
    known = {"path", "rows", "resolution", "origin", "heightmap", "height_scale", "max_slope"}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise InputError(f"unknown key(s) {unknown}; expected some of {sorted(known)}", field="map")
    if ("path" in spec) == ("rows" in spec):
        raise InputError("give exactly one of 'path' or 'rows'", field="map")
    if "rows" in spec:
        rows = spec["rows"]
        if not isinstance(rows, list) or not rows or not all(isinstance(r, str) for r in rows):
            raise InputError("rows must be a non-empty list of strings", field="map.rows")
        grid = grid_from_rows(rows, resolution=_num(spec, "resolution", 1.0), origin=_origin(spec))
    else:
        if not isinstance(spec["path"], str) or not spec["path"]:
            raise InputError("path must be a file name", field="map.path")
        path = resolve_map_path(spec["path"], dirs)
        loader = _FILE_LOADERS.get(path.suffix.lower())
        if loader is None:
            raise InputError(
                f"unsupported map file type {path.suffix!r} (supported: {', '.join(sorted(_FILE_LOADERS))})",
                field="map.path",
            )
        with _named_as_given(path, spec["path"], "map.path"):
            grid = loader(path, spec)
    if "heightmap" in spec:
        grid = _with_heightmap(grid, spec["heightmap"], spec, dirs)
    if "max_slope" in spec:
        max_slope = _num(spec, "max_slope", 0.0)
        if not 0 < max_slope < math.pi / 2:
            raise InputError("max_slope must be an angle in (0, π/2) radians", field="map.max_slope")
        grid = grid.with_occupancy(grid.occupancy | (grid.slope() > math.tan(max_slope)))
    return grid


@contextlib.contextmanager
def _named_as_given(path: Path, given: str, field: str) -> Iterator[None]:
    """A file's format errors name it as the scenario did, not by where it was found: an answer of a service
    must not tell a client the installation's folders (``/opt/.../static_maps/indoor.map``)."""
    try:
        yield
    except MapFormatError as exc:
        detail = exc.detail
        for where in dict.fromkeys((str(path.resolve()), str(path))):
            detail = detail.replace(where, given)
        err = MapFormatError(given, detail, line=exc.line)
        err.field = field
        raise err from None


def _with_heightmap(grid: GridMap, hm: Any, spec: Mapping[str, Any], dirs: Sequence[Path]) -> GridMap:
    if isinstance(hm, str):
        path = resolve_map_path(hm, dirs)
        with _named_as_given(path, hm, "map.heightmap"):
            z = load_heightmap(path, height_scale=_num(spec, "height_scale", 1.0))
    elif isinstance(hm, list):
        try:
            z = np.asarray(hm, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("heightmap rows must be lists of numbers", field="map.heightmap") from None
    else:
        raise InputError("heightmap must be a file path or a list of rows", field="map.heightmap")
    if z.shape != grid.shape:
        raise InputError(f"heightmap shape {z.shape} differs from the map's {grid.shape}", field="map.heightmap")
    if not np.all(np.isfinite(z)):
        raise InputError("heightmap holds non-finite heights", field="map.heightmap")
    if z.size and float(np.abs(z).max()) > MAX_HEIGHT:
        raise InputError(f"heights must be within ±{MAX_HEIGHT:g} m", field="map.heightmap")
    return GridMap(grid.occupancy, grid.resolution, grid.origin, z)


# ---------------------------------------------------------------------------------------------- helpers
def _grid(occ: np.ndarray, resolution: float, origin: Any, heightmap: Any, where: str) -> GridMap:
    try:
        return GridMap(np.ascontiguousarray(occ, dtype=bool), resolution, np.asarray(origin, float), heightmap)
    except (ValueError, TypeError) as exc:
        raise InputError(str(exc), field=where) from None


def _num(spec: Mapping[str, Any], key: str, default: float) -> float:
    v = spec.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(f"must be a finite number, got {v!r}", field=f"map.{key}")
    if key in ("resolution", "height_scale") and v <= 0:
        raise InputError(f"must be positive, got {v!r}", field=f"map.{key}")
    return float(v)


def _origin(spec: Mapping[str, Any]) -> tuple[float, float]:
    o = spec.get("origin", (0.0, 0.0))
    if (
        not isinstance(o, list | tuple)
        or len(o) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in o)
    ):
        raise InputError(f"must be a finite [x, y] pair, got {o!r}", field="map.origin")
    return (float(o[0]), float(o[1]))


def _read_text(p: Path) -> str:
    try:
        return p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise MapFormatError(str(p), f"cannot read ({exc.__class__.__name__}: {exc})") from None


def _read_image(p: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(p) as im:
            return np.asarray(im)
    except (OSError, UnidentifiedImageError) as exc:
        raise MapFormatError(str(p), f"cannot read the image ({exc})") from None
