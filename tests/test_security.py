"""No pickle, no eval, no shell: a static check of every module of the package.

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
UNSAFE_MODULES = frozenset({"pickle", "cPickle", "dill", "marshal", "shelve", "yaml", "jsonpickle"})
#: Builtins that run text as code.
UNSAFE_BUILTINS = frozenset({"eval", "exec", "compile", "__import__"})
#: Calls that run a shell.
SHELL_CALLS = frozenset({("os", "system"), ("os", "popen"), ("subprocess", "getoutput")})


def findings(source: str, name: str = "<snippet>") -> list[str]:
    """What in ``source`` loads objects, runs text as code or runs a shell."""
    out: list[str] = []
    for node in ast.walk(ast.parse(source, name)):
        where = f"{name}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Import):
            out += [f"{where}: import {a.name}" for a in node.names if _unsafe_module(a.name)]
        elif isinstance(node, ast.ImportFrom) and node.module and _unsafe_module(node.module):
            out.append(f"{where}: from {node.module} import ...")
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


@pytest.mark.parametrize(
    "snippet",
    [
        "import pickle",
        "import pickle as p",
        "from yaml import load",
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
    ],
)
def test_the_checker_passes_safe_code(snippet):
    assert findings(snippet) == []


def test_package_has_no_pickle_eval_or_shell():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 40  # the whole package is read, not an empty folder
    found = [f for p in files for f in findings(p.read_text(), str(p.relative_to(PACKAGE)))]
    assert found == []
