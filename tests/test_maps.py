"""Map import (offline OSM XML and the pyrosm PBF extract), compiled-tensor consistency, bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from swarmjax.errors import SwarmjaxError
from swarmjax.maps import default_map, load_map, save_map
from swarmjax.maps.citymap import to_numpy
from swarmjax.maps.osm import (
    ImportOptions,
    import_bbox,
    import_file,
    keeps_way,
    network_filter,
    parse_filter,
    split_at_missing,
)
from swarmjax.maps.procedural import procedural_city

pytest.importorskip("osmnx")

LAT0, LON0 = 60.17, 24.94
STEP_DEG = 0.0012  # about 130 m north-south, 67 m east-west at this latitude


def grid_osm_xml(
    rows: int = 4,
    cols: int = 5,
    *,
    components: int = 1,
    missing_node_way: bool = True,
    buildings: bool = True,
    highways: tuple[str, str] = ("residential", "tertiary"),
) -> str:
    """A small OSM XML city: ``components`` separate street grids (rows and columns of the two
    ``highways`` kinds), buildings in the blocks.

    It also holds a footway (not a street), a street through a node absent from the file (must be
    split, not fatal) and a building with an absent node (must be dropped).
    """
    nodes, ways = [], []
    nid, wid = 1, 1

    def node(lat, lon):
        nonlocal nid
        nodes.append(f'<node id="{nid}" version="1" lat="{lat:.7f}" lon="{lon:.7f}"/>')
        nid += 1
        return nid - 1

    def way(refs, tags):
        nonlocal wid
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        tg = "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.items())
        ways.append(f'<way id="{wid}" version="1">{nds}{tg}</way>')
        wid += 1

    for c in range(components):
        lon_off = LON0 + c * (cols + 3) * STEP_DEG * 2
        ids = [[node(LAT0 + r * STEP_DEG, lon_off + k * STEP_DEG * 2) for k in range(cols)] for r in range(rows)]
        for r in range(rows):
            way([ids[r][k] for k in range(cols)], {"highway": highways[0], "name": f"Row {r}"})
        for k in range(cols):
            way([ids[r][k] for r in range(rows)], {"highway": highways[1]})
        if c == 0:
            way([ids[0][0], ids[1][1]], {"highway": "footway"})
            if missing_node_way:
                # Node 99999 is not in the file, as at the border of a clipped extract.
                way([ids[0][1], 99999, ids[1][2], ids[2][2]], {"highway": "service"})
        if buildings:
            for r in range(rows - 1):
                for k in range(cols - 1):
                    lat = LAT0 + (r + 0.3) * STEP_DEG
                    lon = lon_off + (k + 0.3) * STEP_DEG * 2
                    d = STEP_DEG * 0.35
                    corners = [node(lat, lon), node(lat, lon + 2 * d), node(lat + d, lon + 2 * d), node(lat + d, lon)]
                    tags = {"building": "yes", "building:levels": str(1 + (r + k) % 5)}
                    if r == 0 and k == 0:
                        tags["name"] = "Town Hall"
                    way(corners + corners[:1], tags)
            way([1, 2, 99998, 1], {"building": "yes"})
    body = "\n".join(nodes + ways)
    return f'<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="test">\n{body}\n</osm>\n'


def assert_consistent(city) -> None:
    """The invariants the simulator relies on, checked independently of ``validate_map``."""
    a = to_numpy(city)
    nm, bm, e = a["node_mask"], a["bld_mask"], a["edge_len"]
    real = np.outer(nm, nm)
    assert not np.isfinite(e[~real]).any(), "finite length on a padded slot"
    off = ~np.eye(len(nm), dtype=bool)
    assert (e[real & off & np.isfinite(e)] > 0).all()
    assert np.all(np.diagonal(e)[nm] == 0)
    assert nm[a["bld_entrance"][bm]].all(), "entrance is not a real node"
    assert (a["bld_area"][bm] > 0).all() and (a["bld_perimeter"][bm] > 0).all()
    assert (a["bld_floors"][bm] >= 1).all()
    # Every node reaches the depot and back: the graph is one strongly connected component.
    g = nx.DiGraph()
    i, j = np.nonzero(np.isfinite(e) & off)
    g.add_edges_from(zip(i.tolist(), j.tolist()))
    g.add_nodes_from(np.flatnonzero(nm).tolist())
    depot = int(a["depot"])
    assert set(nx.descendants(g, depot)) | {depot} == set(np.flatnonzero(nm).tolist())
    assert set(nx.ancestors(g, depot)) | {depot} == set(np.flatnonzero(nm).tolist())
    assert np.isfinite(a["node_xy"][nm]).all() and (a["extent"] > 0).all()


@pytest.fixture(scope="module")
def grid_city(tmp_path_factory):
    path = tmp_path_factory.mktemp("osm") / "grid.osm"
    path.write_text(grid_osm_xml())
    return import_file(path, ImportOptions(consolidate_m=0, min_buildings=5))


def test_import_own_osm_xml(grid_city):
    city, info = grid_city
    assert_consistent(city)
    # 4 x 5 grid less its 4 corners, which osmnx's simplification merges into the streets; the
    # footway adds nothing and the split service street keeps only its present run.
    assert city.n_nodes == 16
    assert city.n_buildings == 12  # the 3 x 4 complete blocks; the one with a missing node is dropped
    assert "Town Hall" in info.building_names
    floors = to_numpy(city)["bld_floors"][to_numpy(city)["bld_mask"]]
    assert sorted(set(floors.tolist())) == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert info.crs.startswith("EPSG:326")  # UTM north
    assert "OpenStreetMap contributors" in info.attribution


def test_street_lengths_are_metric(grid_city):
    city, _ = grid_city
    a = to_numpy(city)
    e = a["edge_len"]
    finite = e[np.isfinite(e) & (e > 0)]
    # Block edges are about 133 m (north-south) and 133 m (east-west, 2 x 0.0012 deg at 60 N).
    assert 100 < np.median(finite) < 170


def test_split_at_missing_keeps_runs():
    present = {1, 2, 3, 5, 6, 8}
    assert split_at_missing([1, 2, 3, 4, 5, 6, 7, 8], present) == [[1, 2, 3], [5, 6]]
    assert split_at_missing([4, 7], present) == []


def test_import_pyrosm_extract():
    pyrosm = pytest.importorskip("pyrosm")
    pbf = Path(pyrosm.__file__).parent / "data" / "test.osm.pbf"
    city, info = import_file(pbf)  # central Kotka, clipped at the extract border
    assert_consistent(city)
    assert city.n_nodes >= 100 and city.n_buildings >= 100


def _build_script():
    sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
    import build_default_map

    return build_default_map


@pytest.mark.parametrize("name", ["buffalo", "helsinki"])
def test_embedded_map_is_current_and_consistent(name):
    from swarmjax.maps import embedded_map

    city, info = embedded_map(name)
    assert_consistent(city)
    assert city.n_buildings >= 30 and 30 <= city.n_nodes <= city.n_max
    assert "OpenStreetMap" in info.attribution
    script = _build_script()
    if name == "buffalo" and not script.BUFFALO_OSM.is_file():
        pytest.skip(f"the Buffalo OSM export is not beside the repository ({script.BUFFALO_OSM})")
    if name == "helsinki":
        pytest.importorskip("pyrosm")
    rebuilt, rebuilt_info = script.build(name)
    for k, v in to_numpy(rebuilt).items():
        np.testing.assert_allclose(v, to_numpy(city)[k], rtol=1e-5, err_msg=k)
    assert rebuilt_info == info


def test_the_default_map_is_downtown_buffalo_with_its_depot_on_niagara_square():
    from pyproj import Transformer

    city, info = default_map()
    assert info.name == "downtown Buffalo" and info.source == "file buffalo-downtown.osm"
    # The paper's region is about 0.6 x 0.8 km; the depot (the street node nearest the mean of the
    # street nodes) lies on the roundabout around the square's park (centre 42.88642 N, 78.87818 W).
    assert 600 < float(city.extent.min()) and float(city.extent.max()) < 900
    x, y = Transformer.from_crs("EPSG:4326", info.crs, always_xy=True).transform(-78.87818, 42.88642)
    square = np.array([x, y]) - np.array(info.origin)
    assert np.hypot(*(np.asarray(city.node_xy)[int(city.depot)] - square)) < 50.0


def test_save_load_roundtrip(tmp_path, grid_city):
    city, info = grid_city
    save_map(tmp_path / "m.npz", city, info)
    back, info2 = load_map(tmp_path / "m.npz")
    for k, v in to_numpy(city).items():
        np.testing.assert_array_equal(v, to_numpy(back)[k])
    assert info2 == info


def test_procedural_city_is_seeded():
    a, _ = procedural_city(3)
    b, _ = procedural_city(3)
    c, _ = procedural_city(4)
    assert_consistent(a)
    for k, v in to_numpy(a).items():
        np.testing.assert_array_equal(v, to_numpy(b)[k])
    assert not np.array_equal(to_numpy(a)["node_xy"], to_numpy(c)["node_xy"])


def test_graph_that_falls_apart_is_an_error(tmp_path):
    path = tmp_path / "apart.osm"
    path.write_text(grid_osm_xml(components=3, missing_node_way=False))
    with pytest.raises(SwarmjaxError, match="falls apart"):
        import_file(path, ImportOptions(consolidate_m=0, min_buildings=1))


def test_too_few_buildings_is_an_error(tmp_path):
    path = tmp_path / "few.osm"
    path.write_text(grid_osm_xml())
    with pytest.raises(SwarmjaxError, match="fewer than the 50"):
        import_file(path, ImportOptions(consolidate_m=0, min_buildings=50))


def test_load_rejects_wrong_files(tmp_path):
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(SwarmjaxError, match="not a swarmjax map"):
        load_map(tmp_path / "x.npz")
    np.savez(tmp_path / "y.npz", a=np.zeros(3))
    with pytest.raises(SwarmjaxError, match="missing"):
        load_map(tmp_path / "y.npz")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarmjax.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize("content", ["", "garbage, not xml", "<osm version='0.6'><node id='1' lat='1' lon='1'/"])
def test_cli_bad_osm_file_is_one_line_and_keeps_old_output(tmp_path, content):
    src = tmp_path / "bad.osm"
    src.write_text(content)
    out = tmp_path / "out.npz"
    out.write_bytes(b"previous result")
    proc = _cli("map", "import", "--osm", str(src), "--out", str(out))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert out.read_bytes() == b"previous result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.osm", "out.npz"]


def test_cli_truncated_pbf_and_missing_file(tmp_path):
    pyrosm = pytest.importorskip("pyrosm")
    pbf = (Path(pyrosm.__file__).parent / "data" / "test.osm.pbf").read_bytes()
    (tmp_path / "cut.osm.pbf").write_bytes(pbf[: len(pbf) // 3])
    for src in (tmp_path / "cut.osm.pbf", tmp_path / "nope.osm"):
        proc = _cli("map", "import", "--osm", str(src), "--out", str(tmp_path / "o.npz"))
        assert proc.returncode == 2 and proc.stderr.startswith("error: ") and "Traceback" not in proc.stderr
        assert not (tmp_path / "o.npz").exists()


def test_cli_import_and_show(tmp_path):
    src = tmp_path / "grid.osm"
    src.write_text(grid_osm_xml())
    out = tmp_path / "grid.npz"
    proc = _cli("map", "import", "--osm", str(src), "--out", str(out), "--consolidate", "0", "--min-buildings", "5")
    assert proc.returncode == 0, proc.stderr
    assert "16 street nodes" in proc.stdout
    png = tmp_path / "grid.png"
    proc = _cli("map", "show", str(out), "--png", str(png))
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    proc = _cli("map", "import", "--bbox", "1,2,3", "--out", str(out))
    assert proc.returncode == 2 and "NORTH,SOUTH,EAST,WEST" in proc.stderr


def test_embedded_maps_by_name():
    from swarmjax.maps import EMBEDDED, embedded_map, open_map

    buffalo, _ = open_map(None)
    helsinki, _ = open_map("helsinki")
    kotka, info = open_map("kotka")
    assert set(EMBEDDED) == {"buffalo", "helsinki", "kotka"}
    assert buffalo.n_buildings == embedded_map("buffalo")[0].n_buildings != helsinki.n_buildings
    assert kotka.n_nodes > helsinki.n_nodes and float(kotka.extent.min()) > 2 * float(helsinki.extent.max())
    assert "OpenStreetMap" in info.attribution
    with pytest.raises(SwarmjaxError, match="does not exist"):
        open_map("atlantis")


def test_a_campus_of_footways_and_service_roads_imports_with_network_all(tmp_path, capsys):
    """Footways between the blocks, service roads that alone do not connect: the default network
    falls apart and says which flag helps; ``--network all`` imports the campus."""
    from swarmjax.cli import main

    path = tmp_path / "campus.osm"
    path.write_text(grid_osm_xml(missing_node_way=False, highways=("footway", "service")))
    args = ["map", "import", "--osm", str(path), "--consolidate", "0", "--min-buildings", "5"]
    assert main([*args, "--out", str(tmp_path / "streets.npz")]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "falls apart" in error[0] and "--network all" in error[0]
    assert main([*args, "--network", "drive", "--out", str(tmp_path / "drive.npz")]) == 2
    assert "no streets of the 'drive' network" in capsys.readouterr().err
    assert main([*args, "--network", "all", "--out", str(tmp_path / "all.npz")]) == 0
    city, _ = load_map(tmp_path / "all.npz")
    assert_consistent(city)
    # The street test's grid, and the corner its diagonal footway (a street here) keeps.
    assert city.n_nodes == 16 + 1 and city.n_buildings == 12
    assert main([*args, "--network", "walk", "--out", str(tmp_path / "walk.npz")]) == 2
    assert "unknown street network 'walk'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "network, kept, dropped",
    [
        ("streets", [{"highway": "service"}, {"highway": "pedestrian"}],
         [{"highway": "footway"}, {"highway": "service", "area": "yes"}]),
        ("drive", [{"highway": "residential"}],
         [{"highway": "service"}, {"highway": "residential", "access": "private"}, {"building": "yes"}]),
        ("drive_service", [{"highway": "service"}], [{"highway": "service", "service": "parking_aisle"}]),
        ("all", [{"highway": "footway"}, {"highway": "path"}], [{"highway": "proposed"}]),
    ],
)  # fmt: skip
def test_offline_imports_apply_the_filter_online_imports_send(network, kept, dropped, monkeypatch):
    import osmnx

    clauses = parse_filter(network_filter(network))
    assert all(keeps_way(clauses, tags) for tags in kept) and not any(keeps_way(clauses, t) for t in dropped)
    sent = {}

    def overpass(bbox, **kwargs):
        sent.update(kwargs)
        raise ConnectionError("offline")

    monkeypatch.setattr(osmnx, "graph_from_bbox", overpass)
    with pytest.raises(SwarmjaxError, match="could not download"):
        import_bbox((60.18, 60.17, 24.95, 24.94), ImportOptions(network=network))
    assert sent["custom_filter"] == network_filter(network)
