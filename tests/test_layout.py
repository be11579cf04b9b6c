"""
The layout: every import arrow (function-level imports included) points one way.

Read from the sources with `ast`, as written: an import inside a function counts as much as one
at the top. The floors, lowest first: hydro_common (errors, the safe YAML loader), hydro_ros
(the ROS plumbing), hydro_plant, hydro_observer, hydro_controller, then hydro_bringup's shared
modules and its wings (bag < live < launch < commands; bench beside commands), and the test
helpers (hydro_testing) on top. A module may import its own floor or any floor below it.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = {"hydro_common": "hydro_common/hydro_common", "hydro_ros": "hydro_ros/hydro_ros",
           "hydro_plant": "hydro_plant/hydro_plant",
           "hydro_observer": "hydro_observer/hydro_observer",
           "hydro_controller": "hydro_controller/hydro_controller",
           "hydro_bringup": "ros_ws/src/hydro_bringup/hydro_bringup",
           "hydro_testing": "hydro_testing"}
# floor of each package or bringup wing; equal floors may not import each other
FLOORS = {"hydro_common": 0, "hydro_ros": 1, "hydro_plant": 2, "hydro_observer": 3,
          "hydro_controller": 4, "hydro_bringup": 5, "hydro_bringup.bag": 6,
          "hydro_bringup.live": 7, "hydro_bringup.launch": 8, "hydro_bringup.commands": 9,
          "hydro_bringup.bench": 9, "hydro_testing": 10}
# the ROS side of the physics packages: the nodes and their message adapters; every other
# module of hydro_common, hydro_plant, hydro_observer and hydro_controller imports no ROS
ROS_ADAPTERS = {"hydro_plant.plant_node", "hydro_plant.plant_messages",
                "hydro_observer.observer_node", "hydro_observer.observer_inputs",
                "hydro_controller.controller_node", "hydro_controller.controller_inputs",
                "hydro_controller.observer_switch", "hydro_controller.trajectory_node"}
ROS_MODULES = ("rclpy", "rosidl", "rcl_interfaces", "std_msgs", "sensor_msgs", "geometry_msgs",
               "trajectory_msgs", "rosgraph_msgs", "diagnostic_msgs", "builtin_interfaces",
               "std_srvs", "lifecycle_msgs", "hydro_ros")


def _modules() -> dict[str, tuple[Path, bool]]:
    """Return module name -> (file, is a package's __init__) of every source module."""
    found = {}
    for package, folder in SOURCES.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            parts = [package, *path.relative_to(REPO / folder).with_suffix("").parts]
            is_package = parts[-1] == "__init__"
            found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


MODULES = _modules()


def _imports(module: str) -> tuple[set[str], set[str]]:
    """Return (the project's modules it imports, every top-level package it imports)."""
    path, is_package = MODULES[module]
    package = module if is_package else module.rsplit(".", 1)[0]
    ours, tops = set(), set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [(a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            targets = [(source, a.name) for a in node.names]
        else:
            continue
        for source, name in targets:
            tops.add(source.split(".")[0])
            if name and f"{source}.{name}" in MODULES:
                ours.add(f"{source}.{name}")
            elif source in MODULES:
                ours.add(source)
    ours.discard(module)
    return ours, tops


IMPORTS = {m: _imports(m) for m in MODULES}


def floor_of(module: str) -> str:
    """Return the package, or bringup wing, a module is in."""
    parts = module.split(".")
    wing = ".".join(parts[:2])
    return wing if wing in FLOORS else parts[0]


def _cycles() -> list[list[str]]:
    """Return the import graph's strongly connected components of more than one module."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in IMPORTS[v][0]:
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

    for v in MODULES:
        if v not in index:
            visit(v)
    return found


def test_the_reader_sees_the_whole_tree():
    """The check reads what it is meant to: every package, and the imports the layout is about."""
    assert {floor_of(m) for m in MODULES} == set(FLOORS)
    assert "hydro_ros.ros_interface" in IMPORTS["hydro_plant.plant_node"][0]
    # a function-level import is read too (the skeleton's, inside its observer's __init__)
    assert "hydro_observer.factory" in IMPORTS["hydro_bringup.bench.skeleton"][0]


def test_no_import_cycle_function_level_imports_included():
    assert _cycles() == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_import_points_down(module):
    here = floor_of(module)
    wrong = sorted(t for t in IMPORTS[module][0] if floor_of(t) != here
                   and FLOORS[floor_of(t)] >= FLOORS[here])
    assert not wrong, f"{module} (floor {here}) imports {wrong}, on a floor not below it"


def test_no_production_module_imports_a_benchmark_or_a_test_helper():
    production = [m for m in MODULES if floor_of(m) not in ("hydro_bringup.bench",
                                                            "hydro_testing")]
    for module in production:
        reached = {t for t in IMPORTS[module][0]
                   if floor_of(t) in ("hydro_bringup.bench", "hydro_testing")}
        assert not reached, f"{module} imports {sorted(reached)}"
        assert not IMPORTS[module][1] & {"tests", "conftest", "pytest"}, module


def test_the_physics_and_numerics_import_no_ros():
    """Plant, observers, laws and their step cores (the controller's too) import no ROS."""
    numeric = [m for m in MODULES if floor_of(m) in ("hydro_common", "hydro_plant",
                                                     "hydro_observer", "hydro_controller")]
    assert ROS_ADAPTERS <= set(numeric)
    for module in sorted(set(numeric) - ROS_ADAPTERS):
        ros = sorted(IMPORTS[module][1] & set(ROS_MODULES))
        assert not ros, f"{module} imports {ros}"


DOTTED = r"\b(hydro_(?:common|ros|plant|observer|controller|bringup|testing)(?:\.[A-Za-z_]\w*)+)"
MOVED_TABLE = "## Executables and module paths"      # docs/cli.md: its "before" column is history


def _resolves(name: str) -> bool:
    """Whether a dotted name is a module, or an attribute of one, of the tree."""
    import importlib

    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attribute in parts[i:]:
            if not hasattr(obj, attribute):
                return False
            obj = getattr(obj, attribute)
        return True
    return False


def _referenced_names() -> dict[str, set[str]]:
    """Return every dotted hydro name the sources and docs mention -> the files mentioning it."""
    import re
    import subprocess

    files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                           check=True).stdout.split()
    found: dict[str, set[str]] = {}
    for name in files:
        if not name.endswith((".py", ".md", ".yaml", ".cfg", ".toml", ".ini")) \
                and name != "Makefile" or not (REPO / name).is_file():
            continue
        text = (REPO / name).read_text(errors="replace")
        if name == "docs/cli.md" and MOVED_TABLE in text:
            head, table = text.split(MOVED_TABLE, 1)
            text = head + "\n".join(line.split(" | ", 1)[-1] for line in table.splitlines())
        for match in re.finditer(DOTTED, text):
            found.setdefault(match.group(1), set()).add(name)
    return found


def test_every_module_and_name_the_tree_mentions_exists():
    """A docstring, a doc or a test naming hydro_x.module(.name) names one that exists."""
    names = _referenced_names()
    assert "hydro_ros.ros_interface" in names and "hydro_bringup.launch.run" in names
    missing = {n: sorted(f)[:3] for n, f in names.items() if not _resolves(n)}
    assert not missing, missing
