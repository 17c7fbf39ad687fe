"""The package's layering, enforced: an AST walk over every module of disk_flutter_ros.

Each subpackage may import only the subpackages written down for it in LAYERS (the one
place the layering is written; README "Layout" describes it). Third-party packages owned
by one layer (OWNED): ROS (rclpy and message packages) only from ros/, matplotlib only
from plots/, rosbags, PyYAML and mcap only from bag/, Dask only from fleet/, aiohttp only
from dashboard/. The composition roots (cli.py, the dashboard's app) may import anything.
The check is tried on offending snippets first, so it is known to fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "disk_flutter_ros"

BASE = {"errors", "vocabulary", "threads", "__init__"}
#: Subpackage (or top-level module) -> the subpackages it may import.
LAYERS: dict[str, set[str]] = {
    "__init__": set(),
    "data": set(),
    "errors": set(),
    "vocabulary": set(),
    "threads": {"errors"},
    "solver": BASE,
    "monitor": BASE | {"solver"},
    "bag": BASE,
    "sim": BASE | {"solver", "bag"},
    "replay": BASE | {"solver", "monitor", "bag"},
    "plots": BASE | {"solver", "monitor", "replay"},
    "fleet": BASE | {"solver", "monitor", "bag", "sim", "replay", "plots"},
    "dashboard": BASE | {"solver"},
    "ros": BASE | {"solver", "monitor", "bag", "sim", "replay", "plots", "dashboard"},
}
#: Modules that wire the layers together: they may import any subpackage.
ROOTS = {"cli", "dashboard.app", "dashboard.__main__"}
#: Third-party packages that only one subpackage may import.
OWNED = {
    "ros": {
        "rclpy",
        "rcl_interfaces",
        "builtin_interfaces",
        "std_msgs",
        "diagnostic_msgs",
        "rosgraph_msgs",
        "disk_flutter_msgs",
        "rosidl_runtime_py",
        "rosbag2_py",
    },
    "plots": {"matplotlib"},
    "bag": {"rosbags", "yaml", "mcap"},
    "fleet": {"dask", "distributed"},
    "dashboard": {"aiohttp"},
}


def imports(tree: ast.AST, module: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``tree`` (``module``: the dotted
    name below disk_flutter_ros of the file, e.g. ``ros.node``)."""
    parts = ["disk_flutter_ros", *module.split(".")]
    here = parts if is_package else parts[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from . import x: x is a submodule or a name
                    found += [
                        (node.lineno, _submodule_or_package(name, a.name)) for a in node.names
                    ]
                    continue
                found.append((node.lineno, name))
            else:
                found.append((node.lineno, str(node.module)))
    return found


def _submodule_or_package(package: str, name: str) -> str:
    """``package.name`` if that is a module or subpackage of ours, else ``package``."""
    rel = Path(*package.split(".")[1:], name)
    is_module = (PACKAGE / rel).is_dir() or (PACKAGE / rel).with_suffix(".py").is_file()
    return f"{package}.{name}" if is_module else package


def layer_of(module: str) -> str:
    return module.split(".")[0]


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """What ``source`` (the text of ``module``) imports that the layering forbids."""
    tree = ast.parse(source)
    layer = layer_of(module)
    bad = []
    for line, name in imports(tree, module, is_package):
        top = name.split(".")[0]
        if top == "disk_flutter_ros":
            target = name.split(".")[1] if "." in name else "__init__"
            if target == layer or module in ROOTS:
                continue
            if target not in LAYERS.get(layer, set()):
                bad.append(f"{module}:{line} imports {name} ({layer} may not import {target})")
        else:
            owner = next((o for o, pkgs in OWNED.items() if top in pkgs), None)
            if owner is not None and owner != layer and module not in ROOTS:
                bad.append(f"{module}:{line} imports {name} (only {owner}/ may)")
    return bad


def modules() -> list[tuple[str, Path, bool]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        if is_package and len(parts) > 1:
            parts = parts[:-1]
        out.append((".".join(parts), path, is_package))
    return out


def test_every_module_keeps_to_its_layer():
    bad = []
    for module, path, is_package in modules():
        assert layer_of(module) in LAYERS or module in ROOTS, f"{module}: no layer written down"
        bad += violations(path.read_text(), module, is_package)
    assert not bad, "\n".join(bad)


def test_the_layers_form_no_cycle():
    """A subpackage never depends, through others, on itself."""

    def reach(start: str) -> set[str]:
        seen: set[str] = set()
        todo = [start]
        while todo:
            for nxt in LAYERS[todo.pop()]:
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    for layer in LAYERS:
        assert layer not in reach(layer), layer


@pytest.mark.parametrize(
    ("module", "source", "what"),
    [
        ("dashboard.bridge", "import rclpy\n", "only ros/ may"),
        ("monitor.node", "from ..ros import qos\n", "monitor may not import ros"),
        ("replay.report", "from ..plots.replay import plot_timeline\n", "may not import plots"),
        ("ros.demo", "    from ..cli import _summary\n".strip() + "\n", "may not import cli"),
        ("solver.x", "from disk_flutter_ros.monitor import Monitor\n", "may not import monitor"),
        ("fleet.report", "import matplotlib.pyplot as plt\n", "only plots/ may"),
        ("solver.y", "def f():\n    from ..bag import BagWriter\n", "solver may not import bag"),
        ("sim.z", "from .. import cli\n", "may not import cli"),
    ],
)
def test_the_check_catches_a_forbidden_import(module, source, what):
    found = violations(source, module)
    assert found and what in found[0], found


def test_allowed_imports_pass():
    assert violations("from ..solver.model import DiskModel\n", "monitor.x") == []
    assert violations("from . import qos\n", "ros.node") == []
    assert violations("from ..ros.dashboard_bridge import RosBridge\n", "dashboard.app") == []
    assert violations("import numpy as np\nimport scipy.linalg\n", "solver.eigen") == []
