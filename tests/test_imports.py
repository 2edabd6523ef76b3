"""The architecture: every module imports on its own (no import circle), down the floors."""

import ast
import importlib
import pathlib
import pkgutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The floors, lowest first: a package may import only from its own floor and those below.
FLOORS = ("gym_morph", "codesign", "baselines")


def _modules():
    for package in FLOORS:
        yield package
        for info in pkgutil.walk_packages(importlib.import_module(package).__path__, package + "."):
            yield info.name


MODULES = sorted(_modules())


@pytest.mark.heavy
def test_every_module_imports_alone_in_a_fresh_interpreter():
    # A module that is part of an import circle fails when it is the first one imported.
    code = (
        "import importlib, sys\n"
        "failed = []\n"
        "for name in sys.argv[1:]:\n"
        "    for loaded in [m for m in sys.modules if m.split('.')[0] in %r]:\n"
        "        del sys.modules[loaded]\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except Exception as err:\n"
        "        failed.append(f'{name}: {err!r}')\n"
        "print('\\n'.join(failed))\n"
        "sys.exit(1 if failed else 0)\n"
    ) % (FLOORS,)
    done = subprocess.run(
        [sys.executable, "-c", code, *MODULES], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize("module", MODULES)
def test_imports_run_down_the_floors_and_never_hide_in_functions(module):
    path = pathlib.Path(importlib.import_module(module).__file__)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    floor = FLOORS.index(module.split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for name in names:
            top = name.split(".")[0]
            if top in FLOORS:
                assert FLOORS.index(top) <= floor, f"{module} imports {name}, a floor above it"
    # An import inside a function is for an optional or heavy dependency, never for our own
    # modules (that would hide a circle); the command-line entry points may defer theirs, and a
    # package's module-level ``__getattr__`` (PEP 562) may hand on a moved name lazily, so that
    # an old import keeps working without importing what the new home needs (STYLE: public
    # names are a promise).
    if module.endswith(".cli"):
        return
    lazy = {n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "__getattr__"}
    for func in (
        n
        for n in ast.walk(tree)
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n not in lazy
    ):
        for node in ast.walk(func):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module.split(".")[0] not in FLOORS, (
                    f"{module}.{func.name} imports {node.module} inside the function"
                )
            if isinstance(node, ast.Import):
                for alias in node.names:
                    assert alias.name.split(".")[0] not in FLOORS, (
                        f"{module}.{func.name} imports {alias.name} inside the function"
                    )
