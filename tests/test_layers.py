"""The package's layers: a module imports only from the layers below its own.

map -> scenario -> env <- policy -> train -> bench -> study -> cli -> commands and the top-level API;
design stands beside env and
imports neither the simulator nor the map. The foundation (config, errors, io, compilation, random
numbers, devices) imports only itself. Every import counts, the ones inside a function included.
"""

import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "swarmjax"

LAYERS = [
    {"config", "errors", "io", "_compile", "rng", "devices", "runlock", "figures"},
    {"maps"},
    {"scenario"},
    {"env", "design"},
    {"policy"},
    {"train"},
    {"bench"},
    {"study"},
    {"cli"},
    {"api", "commands"},
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def swarmjax_imports(path: pathlib.Path) -> set[str]:
    """The top-level ``swarmjax`` subpackages and modules that one source file imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        found.update(name.split(".")[1] for name in names if name.startswith("swarmjax."))
    return found


def layer_of(path: pathlib.Path) -> str:
    return path.relative_to(PACKAGE).with_suffix("").parts[0]


SOURCES = sorted(path for path in PACKAGE.rglob("*.py") if layer_of(path) in RANK)


def test_a_module_imports_only_from_the_layers_below():
    upward = []
    for path in SOURCES:
        own = layer_of(path)
        for target in sorted(swarmjax_imports(path) - {own}):
            assert target in RANK, f"swarmjax.{target} has no layer: add it to LAYERS in {__file__}"
            if not (RANK[target] < RANK[own] or RANK[target] == RANK[own] == 0):
                upward.append(f"{path.relative_to(PACKAGE)} imports swarmjax.{target}")
    assert not upward, upward


def test_the_scenario_and_map_layers_import_neither_the_simulator_nor_training():
    upper = {"env", "train", "study", "policy", "design"}
    for path in SOURCES:
        if layer_of(path) in {"scenario", "maps"}:
            assert not swarmjax_imports(path) & upper, path


def test_the_walk_sees_imports_inside_functions(tmp_path):
    source = tmp_path / "module.py"
    source.write_text("import swarmjax.maps\n\ndef f():\n    from swarmjax.env.types import State\n    import numpy\n")
    assert swarmjax_imports(source) == {"maps", "env"}
