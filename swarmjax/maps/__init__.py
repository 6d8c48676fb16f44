"""Real city maps (OpenStreetMap through osmnx) and procedural ones, as padded graph tensors."""

from swarmjax.maps.citymap import ATTRIBUTION_OSM, CityMap, MapInfo, load_map, save_map, validate_map

__all__ = ["ATTRIBUTION_OSM", "CityMap", "MapInfo", "load_map", "save_map", "validate_map", "default_map"]


def default_map() -> tuple[CityMap, MapInfo]:
    """The embedded real map (central Helsinki, © OpenStreetMap contributors, ODbL)."""
    from importlib.resources import files

    return load_map(files("swarmjax.maps") / "data" / "default.npz")
