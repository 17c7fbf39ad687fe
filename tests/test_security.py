"""No pickle, no eval, no shell, no YAML object loading: a static check of every module of the
package.

The checker walks the syntax tree (not the text), so a comment or a string that mentions
``eval`` does not count and an aliased import does. It is tried on offending snippets
first, so a checker that finds nothing cannot pass unnoticed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "disk_flutter_ros"

#: Modules that deserialise code or arbitrary objects.
UNSAFE_MODULES = frozenset({"pickle", "cPickle", "dill", "marshal", "shelve", "jsonpickle"})
#: PyYAML is used to write YAML (the rosbag2 metadata); its loaders that build arbitrary
#: objects (and any loader at all: the package reads no YAML) are not.
UNSAFE_YAML = frozenset(
    {
        *("load", "load_all", "unsafe_load", "unsafe_load_all", "full_load", "full_load_all"),
        *("Loader", "UnsafeLoader", "FullLoader", "safe_load", "safe_load_all"),
    }
)
#: Builtins that run text as code.
UNSAFE_BUILTINS = frozenset({"eval", "exec", "compile", "__import__"})
#: Calls that run a shell.
SHELL_CALLS = frozenset({("os", "system"), ("os", "popen"), ("subprocess", "getoutput")})


def findings(source: str, name: str = "<snippet>") -> list[str]:
    """What in ``source`` loads objects, runs text as code or runs a shell."""
    out: list[str] = []
    tree = ast.parse(source, name)
    yaml_names = {"yaml"} | {
        a.asname or a.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for a in node.names
        if a.name == "yaml"
    }
    for node in ast.walk(tree):
        where = f"{name}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Import):
            out += [f"{where}: import {a.name}" for a in node.names if _unsafe_module(a.name)]
        elif isinstance(node, ast.ImportFrom) and node.module and _unsafe_module(node.module):
            out.append(f"{where}: from {node.module} import ...")
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "yaml":
            out += [
                f"{where}: from yaml import {a.name}" for a in node.names if _yaml_loader(a.name)
            ]
        elif (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in yaml_names
            and _yaml_loader(node.attr)
        ):
            out.append(f"{where}: yaml.{node.attr}")
        elif isinstance(node, ast.Call):
            func = node.func
            if isinstance(func, ast.Name) and func.id in UNSAFE_BUILTINS:
                out.append(f"{where}: {func.id}()")
            elif (
                isinstance(func, ast.Attribute)
                and isinstance(func.value, ast.Name)
                and (func.value.id, func.attr) in SHELL_CALLS
            ):
                out.append(f"{where}: {func.value.id}.{func.attr}()")
            for kw in node.keywords:
                if kw.arg == "shell" and not (
                    isinstance(kw.value, ast.Constant) and kw.value.value is False
                ):
                    out.append(f"{where}: shell={ast.unparse(kw.value)}")
    return out


def _unsafe_module(name: str) -> bool:
    return name.split(".")[0] in UNSAFE_MODULES


def _yaml_loader(name: str) -> bool:
    return name in UNSAFE_YAML or name == "*"


@pytest.mark.parametrize(
    "snippet",
    [
        "import pickle",
        "import pickle as p",
        "from yaml import load",
        "from yaml import *",
        "import yaml\nyaml.load(s)",
        "import yaml\nyaml.unsafe_load(s)",
        "yaml.load(s, Loader=yaml.SafeLoader)",
        "import yaml as y\ny.full_load(s)",
        "import marshal.x",
        "eval('1')",
        "exec(code)",
        "compile(s, 'f', 'exec')",
        "__import__('os')",
        "import os\nos.system('ls')",
        "os.popen('ls')",
        "subprocess.run('ls', shell=True)",
        "subprocess.Popen(args, shell=flag)",
    ],
)
def test_the_checker_finds_each_unsafe_construct(snippet):
    assert findings(snippet), snippet


@pytest.mark.parametrize(
    "snippet",
    [
        "# eval(x) in a comment",
        "text = 'import pickle'",
        "model.eval_speed(1.0)",
        "subprocess.Popen(['a', 'b'], shell=False)",
        "import json\njson.loads(s)",
        "import tomllib",
        "import yaml\nyaml.safe_dump(x)",
        "from yaml import SafeDumper",
    ],
)
def test_the_checker_passes_safe_code(snippet):
    assert findings(snippet) == []


def test_package_has_no_pickle_eval_or_shell():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 40  # the whole package is read, not an empty folder
    found = [f for p in files for f in findings(p.read_text(), str(p.relative_to(PACKAGE)))]
    assert found == []
