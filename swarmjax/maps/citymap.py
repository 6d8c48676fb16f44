"""The compiled city map: padded graph tensors that the simulator reads, and their ``.npz`` format.

A :class:`CityMap` is a pytree of fixed-shape arrays, so a jitted function compiled for one map runs
on any other map with the same ``N_max`` (nodes) and ``B_max`` (buildings) without retracing.
Memory is ``O(N_max^2)`` because edge lengths are stored densely (Floyd-Warshall needs them that
way): 128 nodes cost 64 KiB per float32 matrix, 512 nodes 1 MiB.

Coordinates are metres in a local metric frame (UTM for imported maps) shifted so that the map's
south-west corner is the origin. Padded nodes and buildings have their mask ``False``, zero
coordinates and no edges.
"""

from __future__ import annotations

import dataclasses
import json
import os
import zipfile
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from flax import struct

from swarmjax._compile import device_array
from swarmjax.errors import SwarmjaxError
from swarmjax.io import atomic_path

#: Version of the ``.npz`` layout; bump when fields change meaning.
FORMAT_VERSION = 1

ATTRIBUTION_OSM = "© OpenStreetMap contributors, ODbL 1.0 (https://www.openstreetmap.org/copyright)"


@struct.dataclass
class CityMap:
    """A street graph with buildings, padded to fixed sizes: ``N`` node slots and ``M`` building
    slots (a scenario's ``B`` suspect slots each name one of the ``M``).

    Attributes:
        node_xy: ``f32[N, 2]`` node positions in metres.
        node_mask: ``bool[N]`` which node slots are real.
        edge_len: ``f32[N, N]`` street length in metres from node i to node j; ``inf`` where there
            is no street, ``0`` on the diagonal of real nodes. Directed (one-way streets).
        bld_xy: ``f32[M, 2]`` building footprint centroids.
        bld_area: ``f32[M]`` footprint area in m^2.
        bld_perimeter: ``f32[M]`` footprint perimeter in m.
        bld_floors: ``f32[M]`` number of floors (>= 1).
        bld_entrance: ``i32[M]`` index of the street node nearest to the building.
        bld_mask: ``bool[M]`` which building slots are real.
        depot: ``i32[]`` node where the platoons start.
        extent: ``f32[2]`` width and height of the map in metres (for normalising coordinates).
    """

    node_xy: jnp.ndarray
    node_mask: jnp.ndarray
    edge_len: jnp.ndarray
    bld_xy: jnp.ndarray
    bld_area: jnp.ndarray
    bld_perimeter: jnp.ndarray
    bld_floors: jnp.ndarray
    bld_entrance: jnp.ndarray
    bld_mask: jnp.ndarray
    depot: jnp.ndarray
    extent: jnp.ndarray

    @property
    def n_max(self) -> int:
        return int(self.node_xy.shape[-2])

    @property
    def b_max(self) -> int:
        return int(self.bld_xy.shape[-2])

    @property
    def n_nodes(self) -> int:
        return int(np.asarray(self.node_mask).sum())

    @property
    def n_buildings(self) -> int:
        return int(np.asarray(self.bld_mask).sum())


@dataclasses.dataclass(frozen=True)
class MapInfo:
    """Host-side facts about a map that the simulator never reads."""

    name: str
    source: str
    crs: str
    attribution: str
    building_names: tuple[str, ...] = ()
    origin: tuple[float, float] = (0.0, 0.0)


_ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(CityMap))
_DTYPES = {
    "node_xy": np.float32,
    "node_mask": np.bool_,
    "edge_len": np.float32,
    "bld_xy": np.float32,
    "bld_area": np.float32,
    "bld_perimeter": np.float32,
    "bld_floors": np.float32,
    "bld_entrance": np.int32,
    "bld_mask": np.bool_,
    "depot": np.int32,
    "extent": np.float32,
}


def to_numpy(city: CityMap) -> dict[str, np.ndarray]:
    """The map's arrays as numpy, with their canonical dtypes."""
    return {k: np.asarray(getattr(city, k)).astype(_DTYPES[k]) for k in _ARRAY_FIELDS}


def from_numpy(arrays: dict[str, np.ndarray]) -> CityMap:
    """Build a :class:`CityMap` (as jax arrays) from numpy arrays with the canonical dtypes."""
    return CityMap(**{k: device_array(arrays[k], _DTYPES[k]) for k in _ARRAY_FIELDS})


def save_map(path: str | os.PathLike, city: CityMap, info: MapInfo) -> None:
    """Write ``city`` and ``info`` to a ``.npz`` bundle, atomically."""
    meta = dataclasses.asdict(info) | {"format_version": FORMAT_VERSION}
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **to_numpy(city))


def load_map(path: str | os.PathLike) -> tuple[CityMap, MapInfo]:
    """Read a compiled map; needs no osmnx. Raises :class:`SwarmjaxError` on a bad file."""
    p = Path(path)
    if p.is_dir():
        raise SwarmjaxError(f"map {str(p)!r} is a folder, not a map file (.npz)")
    if not p.is_file():
        raise SwarmjaxError(f"map file {str(p)!r} does not exist; compile one with `swarmjax map import`")
    if not zipfile.is_zipfile(p):
        raise SwarmjaxError(f"{str(p)!r} is not a swarmjax map bundle (.npz): not a zip archive")
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
        raise SwarmjaxError(f"{str(p)!r} is not a swarmjax map bundle (.npz): {err}") from None
    missing = [k for k in ("meta", *_ARRAY_FIELDS) if k not in data]
    if missing:
        raise SwarmjaxError(f"{str(p)!r} is not a swarmjax map bundle: missing {', '.join(missing)}")
    meta = _read_meta(p, data.pop("meta"))
    city = from_numpy(data)
    validate_map(city)
    return city, MapInfo(**meta)


#: JSON types of the metadata fields (``MapInfo``'s, and the format version).
_META_TYPES = {
    "name": (str, "a string"),
    "source": (str, "a string"),
    "crs": (str, "a string"),
    "attribution": (str, "a string"),
    "building_names": (list, "a list of strings"),
    "origin": (list, "a list of two numbers"),
    "format_version": (int, "an integer"),
}


def _read_meta(p: Path, raw: np.ndarray) -> dict:
    """A bundle's metadata as ``MapInfo`` keywords; a :class:`SwarmjaxError` says what is wrong with it."""
    bad = lambda why: SwarmjaxError(f"{str(p)!r} has bad map metadata: {why}; re-import the map")  # noqa: E731
    try:
        meta = json.loads(str(raw))
    except json.JSONDecodeError as err:
        raise bad(f"not JSON ({err})") from None
    if not isinstance(meta, dict):
        raise bad(f"a JSON {type(meta).__name__}, not an object")
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise SwarmjaxError(
            f"{str(p)!r} has map format version {version}, this swarmjax reads {FORMAT_VERSION}; re-import it"
        )
    fields = dataclasses.fields(MapInfo)
    unknown = sorted(set(meta) - {f.name for f in fields} - {"format_version"})
    if unknown:
        raise bad(f"unknown field(s) {', '.join(unknown)}")
    missing = [f.name for f in fields if f.default is dataclasses.MISSING and f.name not in meta]
    if missing:
        raise bad(f"missing field(s) {', '.join(missing)}")
    for key, (kind, what) in _META_TYPES.items():
        if key in meta and not isinstance(meta[key], kind):
            raise bad(f"{key} must be {what}, got {json.dumps(meta[key])[:60]}")
    names = meta.get("building_names", [])
    if not all(isinstance(n, str) for n in names):
        raise bad("building_names must be a list of strings")
    origin = meta.get("origin", [0.0, 0.0])
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)
    if len(origin) != 2 or not numbers or not all(np.isfinite(origin)):
        raise bad(f"origin must be a list of two finite numbers, got {json.dumps(origin)[:60]}")
    meta.pop("format_version")
    return meta | {"building_names": tuple(names), "origin": (float(origin[0]), float(origin[1]))}


def validate_map(city: CityMap) -> None:
    """Check the invariants every consumer relies on; raise :class:`SwarmjaxError` if one fails."""
    a = to_numpy(city)
    n, b = a["node_xy"].shape[0], a["bld_xy"].shape[0]
    if a["edge_len"].shape != (n, n):
        raise SwarmjaxError(f"edge_len has shape {a['edge_len'].shape}, expected ({n}, {n})")
    nm, bm = a["node_mask"], a["bld_mask"]
    if nm.sum() < 2:
        raise SwarmjaxError("the map has fewer than 2 street nodes")
    real = np.outer(nm, nm)
    e = a["edge_len"]
    if np.isfinite(e[~real]).any():
        raise SwarmjaxError("the map has edges touching padded node slots")
    off = e[real & ~np.eye(n, dtype=bool)]
    if (np.isfinite(off) & (off <= 0)).any():
        raise SwarmjaxError("the map has street edges of non-positive length")
    if not (0 <= a["depot"] < n and nm[a["depot"]]):
        raise SwarmjaxError("the map's depot is not a real street node")
    ent = a["bld_entrance"][bm]
    if ((ent < 0) | (ent >= n)).any() or not nm[ent].all():
        raise SwarmjaxError("a building's entrance is not a real street node")
    if (a["bld_area"][bm] <= 0).any() or (a["bld_perimeter"][bm] <= 0).any() or (a["bld_floors"][bm] < 1).any():
        raise SwarmjaxError("a building has non-positive area or perimeter, or fewer than one floor")
    if b and not np.isfinite(a["bld_xy"][bm]).all():
        raise SwarmjaxError("a building has a non-finite position")
