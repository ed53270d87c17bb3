"""Map and benchmark file formats: MovingAI, ROS map_server, heightmaps, the scenario's map object."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from planner import (
    InputError,
    MapFormatError,
    load_heightmap,
    load_map,
    load_movingai_map,
    load_movingai_scen,
    load_ros_map,
    map_from_spec,
    write_movingai_map,
)

SHARED = Path(__file__).resolve().parents[2] / "static_maps" / "movingai"
STATIC = Path(__file__).resolve().parents[2] / "static_maps"


def _write_map(path: Path, rows: list[str]) -> Path:
    path.write_text(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows) + "\n")
    return path


def test_movingai_characters_and_row_order(tmp_path):
    # ' ' is not a MovingAI character: the loader must say so with the line number
    with pytest.raises(MapFormatError, match=r"m2.map:6: unknown cell character ' '"):
        load_movingai_map(_write_map(tmp_path / "m2.map", [".G.S", ".. ."]))
    occ = load_movingai_map(_write_map(tmp_path / "m3.map", [".GS.", "@OTW", "..@."]))
    assert occ.tolist() == [
        [False, False, False, False],
        [True, True, True, True],
        [False, False, True, False],
    ]


def test_movingai_header_errors(tmp_path):
    p = tmp_path / "bad.map"
    p.write_text("type octile\nheight 3\nwidth 2\nmap\n..\n..\n")
    with pytest.raises(MapFormatError, match="height 3"):
        load_movingai_map(p)
    p.write_text("type octile\nwidth 2\nmap\n..\n")
    with pytest.raises(MapFormatError, match="height"):
        load_movingai_map(p)
    p.write_text("just text\n")
    with pytest.raises(MapFormatError):
        load_movingai_map(p)
    with pytest.raises(MapFormatError, match="cannot read"):
        load_movingai_map(tmp_path / "missing.map")


def test_movingai_write_read_roundtrip(tmp_path):
    occ = np.random.default_rng(3).random((7, 11)) < 0.3
    write_movingai_map(occ, tmp_path / "rt.map")
    np.testing.assert_array_equal(load_movingai_map(tmp_path / "rt.map"), occ)


def test_shared_benchmark_maps_and_scen_files_load():
    occ = load_movingai_map(SHARED / "random-32-32-10.map")
    assert occ.shape == (32, 32) and 0.05 < occ.mean() < 0.15
    entries = load_movingai_scen(SHARED / "random-32-32-10-random-1.scen", agents=4)
    # first line: "3 random-32-32-10.map 32 32 11 6 7 18 13.65685425" gives (col, row) = (11, 6) -> (7, 18)
    assert entries[0].start == (6, 11) and entries[0].goal == (18, 7)
    assert entries[0].optimal_length == pytest.approx(13.65685425)
    assert len(entries) == 4
    for e in load_movingai_scen(SHARED / "random-32-32-10-random-1.scen"):
        assert not occ[e.start] and not occ[e.goal]
    with pytest.raises(InputError, match="only"):
        load_movingai_scen(SHARED / "random-32-32-10-random-1.scen", agents=100000)


def _ros(tmp_path: Path, pixels: np.ndarray, **meta) -> Path:
    Image.fromarray(pixels.astype(np.uint8)).save(tmp_path / "map.pgm")
    doc = {"image": "map.pgm", "resolution": 0.05, "origin": [-1.0, 2.0, 0.0], **meta}
    (tmp_path / "map.yaml").write_text(json.dumps(doc))  # JSON is YAML
    return tmp_path / "map.yaml"


def test_ros_map_server_convention(tmp_path):
    # image rows top to bottom: the bottom row becomes grid row 0.
    px = np.array([[0, 254, 205], [254, 254, 254]])  # black = occupied, white = free, 205 = unknown
    g = load_ros_map(_ros(tmp_path, px))
    assert g.resolution == 0.05 and g.origin.tolist() == [-1.0, 2.0]
    assert g.occupancy.tolist() == [[False, False, False], [True, False, True]]
    neg = load_ros_map(_ros(tmp_path, px, negate=1))
    assert neg.occupancy.tolist() == [[True, True, True], [False, True, True]]
    with pytest.raises(MapFormatError, match="rotated"):
        load_ros_map(_ros(tmp_path, px, origin=[0.0, 0.0, 0.5]))
    with pytest.raises(MapFormatError, match="missing key 'image'"):
        (tmp_path / "x.yaml").write_text("resolution: 1\norigin: [0, 0, 0]\n")
        load_ros_map(tmp_path / "x.yaml")


def test_heightmaps_from_npy_and_16bit_png(tmp_path):
    z = np.arange(12, dtype=np.float64).reshape(3, 4)
    np.save(tmp_path / "z.npy", z)
    np.testing.assert_array_equal(load_heightmap(tmp_path / "z.npy"), z)
    img = np.array([[0, 1000], [60000, 65535]], dtype=np.uint16)
    Image.fromarray(img).save(tmp_path / "z.png")
    hz = load_heightmap(tmp_path / "z.png", height_scale=0.001)
    np.testing.assert_allclose(hz, [[60.0, 65.535], [0.0, 1.0]])  # bottom image row is row 0
    np.save(tmp_path / "bad.npy", np.zeros(3))
    with pytest.raises(MapFormatError, match="2-D"):
        load_heightmap(tmp_path / "bad.npy")


def test_map_spec_inline_rows_paths_and_terrain(tmp_path):
    g = map_from_spec({"rows": ["..@", "..."], "resolution": 0.5, "origin": [1, 2]})
    assert g.shape == (2, 3) and g.occupancy[0, 2] and g.resolution == 0.5
    _write_map(tmp_path / "local.map", ["...", ".@."])
    assert map_from_spec({"path": "local.map"}, base_dir=tmp_path).occupancy[1, 1]
    assert map_from_spec({"path": "warehouse.map"}, base_dir=tmp_path).shape == (20, 32)  # static_maps
    g = map_from_spec({"rows": ["...", "..."], "heightmap": [[0, 1, 2], [0, 1, 2]]})
    np.testing.assert_allclose(g.slope(), 1.0)
    terrain = map_from_spec({"path": "hills.npy", "resolution": 0.5})
    assert terrain.heightmap is not None and not terrain.occupancy.any()
    steep = map_from_spec({"path": "hills.npy", "resolution": 0.5, "max_slope": 0.5})
    assert steep.occupancy.any() and np.all(steep.slope()[steep.occupancy] > np.tan(0.5))


@pytest.mark.parametrize(
    "spec, field",
    [
        ({"rows": ["..", "."]}, "map.rows"),
        ({"rows": []}, "map.rows"),
        ({"path": "nope.map"}, None),
        ({"path": "a.map", "rows": [".."]}, "map"),
        ({"rows": [".."], "resolution": -1}, "map.resolution"),
        ({"rows": [".."], "origin": [0]}, "map.origin"),
        ({"rows": [".."], "heightmap": [[1, 2, 3]]}, "map.heightmap"),
        ({"rows": [".."], "colour": "red"}, "map"),
        ({"rows": [".."], "max_slope": 2.0}, "map.max_slope"),
        ({"path": "crossing.json"}, "map.path"),
    ],
)
def test_map_spec_errors_name_the_field(spec, field):
    with pytest.raises(InputError) as err:
        map_from_spec(spec)
    if field is not None:
        assert err.value.field == field or field in str(err.value)


def test_load_map_by_suffix():
    assert load_map(STATIC / "office.map", resolution=0.5).resolution == 0.5
    assert load_map(STATIC / "hills.npy").heightmap is not None
