"""The house rules of arrt_mav's imports (README *Layout*, DESIGN.md §1), read from the source.

Every `import` and `from ... import` in arrt_mav/ counts, wherever it stands: at the top, inside a
function or under `if TYPE_CHECKING:`. So a function-level import cannot hide a cycle or a
breach; lazy imports kept for start-up speed (cli.py loads a subcommand's modules only when it
runs) are fine because they point down the layers like any other import.

Rules:
- no import cycle between modules;
- a module imports only from its own layer or lower ones (LAYERS, lowest first);
- only mavlink/ and sim/ talk to a vehicle: elsewhere no `socket`, `serial`, `mavsdk` or
  pymavlink connection code (`pymavlink.dialects`, the message and enum tables, is fine);
- mavlink/ (the companion side) never imports sim/ (the simulated vehicle).

A module not named in LAYERS is an application module (layer "app", just under cli.py): it may
import every layer below it and nothing below may import it. Name it lower when it belongs there.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "arrt_mav"

#: Lowest first. A key is a module ("arrt_mav.world") or a package prefix ("arrt_mav.planners.").
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("arrt_mav.safe_yaml", "arrt_mav.resources", "arrt_mav.output_paths", "arrt_mav", "arrt_mav.kernel_cache",
                    "arrt_mav.autopilot_profile", "arrt_mav.flight_defaults")),
    ("optimisers", ("arrt_mav.metaheuristics.",)),
    ("geometry", ("arrt_mav.prism_geometry", "arrt_mav.broad_phase")),
    ("world", ("arrt_mav.world",)),
    ("checkers", ("arrt_mav.collision", "arrt_mav.obstacle_pieces")),
    ("frames", ("arrt_mav.frames", "arrt_mav.home_placement")),
    ("planners", ("arrt_mav.planners.",)),
    ("mission", ("arrt_mav.mission", "arrt_mav.airframe", "arrt_mav.plots")),
    ("routes", ("arrt_mav.flown_route", "arrt_mav.maps.")),
    ("compiler", ("arrt_mav.compiler.",)),  # request -> checked mission, transport-free
    ("app", ()),  # planning, qgc_plan, plan_export, report, importers, fleet/, bench/ ... (the default)
    ("companion", ("arrt_mav.mavlink.",)),
    ("simulator", ("arrt_mav.sim.",)),
    ("command line", ("arrt_mav.cli", "arrt_mav.__main__")),
)
_APP = next(i for i, (name, _) in enumerate(LAYERS) if name == "app")

#: Where the vehicle I/O may happen.
VEHICLE_IO_PACKAGES = ("arrt_mav.mavlink.", "arrt_mav.sim.")
#: Imports that are vehicle I/O (a module or a package prefix); pymavlink.dialects is not.
VEHICLE_IO_IMPORTS = ("socket", "serial", "mavsdk", "pymavlink.mavutil", "pymavlink.mavwp", "pymavlink.mavftp")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(path: Path, name: str, known: set[str]) -> list[tuple[str, int]]:
    """(imported name, line) for every import in the file: `from pkg import sub` gives pkg.sub when that
    is one of our modules or `pkg` is not ours (`from pymavlink import mavutil`: pymavlink.mavutil)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    found: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                own = target == "arrt_mav" or target.startswith("arrt_mav.")
                found.append((sub if sub in known or not own else target, node.lineno))
    return found


def import_graph(modules: dict[str, Path]) -> dict[str, list[tuple[str, int]]]:
    """Module -> the arrt_mav modules it imports (with lines), for every module of the package."""
    known = set(modules)
    graph: dict[str, list[tuple[str, int]]] = {}
    for name, path in modules.items():
        edges = []
        for target, line in imports_of(path, name, known):
            while target and target not in known and target.startswith("arrt_mav."):
                target = target.rsplit(".", 1)[0]  # `import arrt_mav.x.y.Name`-style: the module that holds it
            if target in known and target != name:
                edges.append((target, line))
        graph[name] = edges
    return graph


def cycles(graph: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:  # the package is small: recursion depth stays far below the limit
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w, _ in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layer_of(module: str) -> int:
    for i, (_, keys) in enumerate(LAYERS):
        for key in keys:
            if module == key or (key.endswith(".") and module.startswith(key)) or module == key.rstrip("."):
                return i
    return _APP


def layer_breaches(graph: dict[str, list[tuple[str, int]]]) -> list[str]:
    out = []
    for module, edges in sorted(graph.items()):
        for target, line in edges:
            if layer_of(target) > layer_of(module):
                out.append(f"{module}:{line} imports {target} "
                           f"({LAYERS[layer_of(module)][0]} must not import {LAYERS[layer_of(target)][0]})")
            elif module.startswith("arrt_mav.mavlink.") and target.startswith("arrt_mav.sim."):
                out.append(f"{module}:{line} imports {target} (the companion side must not need the simulated vehicle)")
    return out


def vehicle_io_breaches(modules: dict[str, Path]) -> list[str]:
    known = set(modules)
    out = []
    for name, path in sorted(modules.items()):
        if name.startswith(VEHICLE_IO_PACKAGES):
            continue
        for target, line in imports_of(path, name, known):
            if any(target == io or target.startswith(io + ".") for io in VEHICLE_IO_IMPORTS):
                out.append(f"{name}:{line} imports {target} (vehicle I/O belongs in mavlink/ or sim/)")
    return out


# ------------------------------------------------------------------------------ the rules


def test_the_package_has_no_import_cycle():
    found = cycles(import_graph(package_modules()))
    assert not found, "import cycles (every import counts, function-level ones too): " + "; ".join(
        " <-> ".join(c) for c in found)


def test_no_module_imports_from_a_higher_layer():
    breaches = layer_breaches(import_graph(package_modules()))
    assert not breaches, "imports up the layers (LAYERS in this file):\n" + "\n".join(breaches)


def test_only_mavlink_and_sim_do_vehicle_io():
    breaches = vehicle_io_breaches(package_modules())
    assert not breaches, "\n".join(breaches)


def test_every_layer_key_names_a_module_or_package_that_exists():
    modules = set(package_modules())
    optional = {"arrt_mav.__main__", "arrt_mav.autopilot_profile", "arrt_mav.flight_defaults"}  # named ahead of their arrival
    for _, keys in LAYERS:
        for key in keys:
            if key in optional:
                continue
            assert any(m == key.rstrip(".") or m.startswith(key) for m in modules), key


# ------------------------------------------------------------------ the checks can fail


def _fake_package(tmp_path: Path, files: dict[str, str]) -> dict[str, Path]:
    root = tmp_path / "arrt_mav"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    global PACKAGE
    saved, PACKAGE = PACKAGE, root
    try:
        return {module_name(p): p for p in sorted(root.rglob("*.py"))}
    finally:
        PACKAGE = saved


def test_a_cycle_hidden_in_a_function_is_found(tmp_path):
    modules = _fake_package(tmp_path, {
        "__init__.py": "",
        "bench/__init__.py": "",
        "bench/runner.py": "def write():\n    from arrt_mav.bench import tables\n",
        "bench/tables.py": "from arrt_mav.bench.runner import write\n",
        "world.py": "",
    })
    assert cycles(import_graph(modules)) == [["arrt_mav.bench.runner", "arrt_mav.bench.tables"]]


def test_an_upward_import_is_a_breach(tmp_path):
    modules = _fake_package(tmp_path, {
        "__init__.py": "",
        "world.py": "def f():\n    from arrt_mav.planners.registry import get\n",
        "planners/__init__.py": "",
        "planners/registry.py": "from arrt_mav.world import World\n",
        "metaheuristics/__init__.py": "",
        "metaheuristics/gwo.py": "from ..collision import GridChecker\n",
        "collision.py": "",
        "mavlink/__init__.py": "",
        "mavlink/daemon.py": "from arrt_mav.sim.vehicle import MockVehicle\n",
        "sim/__init__.py": "",
        "sim/vehicle.py": "",
    })
    breaches = layer_breaches(import_graph(modules))
    assert [b.split(" (")[0] for b in breaches] == [
        "arrt_mav.mavlink.daemon:1 imports arrt_mav.sim.vehicle",
        "arrt_mav.metaheuristics.gwo:1 imports arrt_mav.collision",
        "arrt_mav.world:2 imports arrt_mav.planners.registry",
    ]


def test_a_socket_outside_mavlink_is_a_breach(tmp_path):
    modules = _fake_package(tmp_path, {
        "__init__.py": "",
        "mission.py": "from pymavlink.dialects.v20 import common\nimport socket\n",
        "qgc_plan.py": "from pymavlink import mavutil\n",
        "mavlink/__init__.py": "",
        "mavlink/links.py": "import socket\nfrom pymavlink import mavutil\n",
    })
    assert [b.split(" (")[0] for b in vehicle_io_breaches(modules)] == [
        "arrt_mav.mission:2 imports socket", "arrt_mav.qgc_plan:1 imports pymavlink.mavutil"]


@pytest.mark.parametrize("module, layer", [
    ("arrt_mav.world", "world"), ("arrt_mav.planners.checker", "planners"), ("arrt_mav.metaheuristics.gwo", "optimisers"),
    ("arrt_mav.planning", "app"), ("arrt_mav.fleet.resolve", "app"), ("arrt_mav.mavlink.daemon", "companion"),
    ("arrt_mav.sim.vehicle", "simulator"), ("arrt_mav.cli", "command line"),
])
def test_layer_of(module, layer):
    assert LAYERS[layer_of(module)][0] == layer
