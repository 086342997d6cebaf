"""The package's layers: a module imports only from its own layer or a lower one, and no cycles.

The order follows the paper's flow, description to report, with the applications on top. The
top-level ``robotcal/__init__.py`` is the public facade and may import from any layer.
"""

from __future__ import annotations

import ast
import functools
import shutil
from pathlib import Path

import pytest

LAYERS = (
    "core",
    "model",
    "params",
    "kinematics",
    "measure",
    "io",
    "simulation",
    "identification",
    "design",
    "validation",
    "workflow",
    "report",
    "apps",
)
PACKAGE = Path(__file__).resolve().parents[1] / "src" / "robotcal"


@functools.cache
def _tree(text: str, filename: str) -> ast.Module:
    """The parsed module: the tests below parse the same 140 sources (and copies of them) many times."""
    return ast.parse(text, filename)


def _parse(path: Path) -> ast.Module:
    return _tree(path.read_text(encoding="utf-8"), path.name)


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str) -> set[str]:
    """Every ``robotcal`` module that ``path`` imports, at module level or inside functions."""
    return set(_imports_of(path.read_text(encoding="utf-8"), path.name, module))


@functools.cache
def _imports_of(text: str, filename: str, module: str) -> frozenset[str]:
    tree = _tree(text, filename)
    package = module if filename == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "robotcal")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "robotcal":
                found.add(target)
    return frozenset(found)


def layer_violations(root: Path) -> list[str]:
    """Upward imports and import cycles in the package at ``root``, as readable lines."""
    graph: dict[str, set[str]] = {}
    for path in sorted(root.rglob("*.py")):
        graph[_module_name(path, root)] = _imports(path, _module_name(path, root))
    problems = []

    def layer(name: str) -> int | None:
        parts = name.split(".")
        if len(parts) < 2:
            return None  # the facade
        if parts[1] not in LAYERS:
            return -1  # a new top-level module: must be placed in a layer
        return LAYERS.index(parts[1])

    for mod, targets in sorted(graph.items()):
        here = layer(mod)
        if here == -1:
            problems.append(f"{mod} is not in any layer ({', '.join(LAYERS)})")
            continue
        for t in sorted(targets):
            there = layer(t)
            if here is not None and (there is None or (there > here)):
                problems.append(f"{mod} ({LAYERS[here]}) imports {t} from a higher layer")
    return problems + _cycles(graph)


def _cycles(graph: dict[str, set[str]]) -> list[str]:
    """Import cycles among the modules of ``graph`` (packages resolved to their __init__)."""
    problems: list[str] = []
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for t in sorted(graph.get(m, ())):
            if t not in graph or t == m:
                continue
            if state.get(t) == 1:
                problems.append("import cycle: " + " -> ".join(stack[stack.index(t) :] + [t]))
            elif t not in state:
                visit(t, stack + [t])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    return problems


def test_the_package_respects_its_layers():
    assert layer_violations(PACKAGE) == []


def test_every_subpackage_declares_its_public_names():
    for name in LAYERS:
        init = PACKAGE / name / "__init__.py"
        tree = ast.parse(init.read_text(encoding="utf-8"))
        declared = [
            n
            for n in tree.body
            if isinstance(n, (ast.Assign, ast.AnnAssign))
            and any(
                getattr(t, "id", None) == "__all__" for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
            )
        ]
        assert declared, f"{name}/__init__.py declares no __all__"


@pytest.mark.parametrize(
    "where, line, expected",
    [
        (
            "model/_robot.py",
            "from robotcal.identification import identify",
            "robotcal.model._robot (model) imports robotcal.identification",
        ),
        (
            "kinematics/_chain.py",
            "    from robotcal.io._yaml import load_model",
            "robotcal.kinematics._chain (kinematics) imports robotcal.io._yaml",
        ),
        (
            "core/_transforms.py",
            "from .. import calibrate",
            "robotcal.core._transforms (core) imports robotcal from a higher layer",
        ),
        (
            "measure/_limits.py",
            "import robotcal.apps.cli",
            "robotcal.measure._limits (measure) imports robotcal.apps.cli",
        ),
    ],
)
def test_an_upward_import_is_found(tmp_path, where, line, expected):
    copy = tmp_path / "robotcal"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "data"))
    target = copy / where
    text = target.read_text(encoding="utf-8")
    if line.startswith("    "):
        text += "\n\ndef _late():\n" + line + "\n"
    else:
        text += "\n" + line + "\n"
    target.write_text(text, encoding="utf-8")
    problems = layer_violations(copy)
    assert any(p.startswith(expected) for p in problems), problems


def test_a_cycle_within_a_layer_is_found(tmp_path):
    copy = tmp_path / "robotcal"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "data"))
    (copy / "io" / "_xml.py").write_text(
        (copy / "io" / "_xml.py").read_text(encoding="utf-8") + "\nfrom robotcal.io._urdf import read_urdf\n",
        encoding="utf-8",
    )
    problems = layer_violations(copy)
    assert any(
        p.startswith("import cycle:") and "robotcal.io._xml" in p and "robotcal.io._urdf" in p for p in problems
    ), problems


def test_a_module_outside_the_layers_is_found(tmp_path):
    copy = tmp_path / "robotcal"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "data"))
    (copy / "helpers.py").write_text("X = 1\n", encoding="utf-8")
    assert "robotcal.helpers is not in any layer" in layer_violations(copy)[0]


# ----------------------------------------------------------------------------- function length

MAX_FUNCTION_LINES = 60
"""No function in the library is longer than this, from its ``def`` line to its last line."""

MAX_MODULE_LINES = 800
"""No module in the library is longer than this."""


def long_functions(root: Path, limit: int = MAX_FUNCTION_LINES) -> dict[tuple[str, str], int]:
    """Every function (methods and nested ones too) over ``limit`` lines: (file, name) -> lines."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(_parse(path)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > limit:
                    found[(path.relative_to(root).as_posix(), node.name)] = lines
    return found


def test_no_function_is_over_60_lines():
    too_long = long_functions(PACKAGE)
    assert too_long == {}, "split these: " + ", ".join(f"{f}:{name} ({n} lines)" for (f, name), n in too_long.items())


def test_a_long_function_is_found(tmp_path):
    (tmp_path / "m.py").write_text(
        "def short():\n    return 1\n\n\ndef long():\n"
        + "    x = 1\n" * 60
        + "\n\nclass C:\n    def f(self):\n"
        + "        pass\n" * 59,
        encoding="utf-8",
    )
    assert long_functions(tmp_path) == {("m.py", "long"): 61}


def long_modules(root: Path, limit: int = MAX_MODULE_LINES) -> dict[str, int]:
    """Every module over ``limit`` lines: file -> lines."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > limit:
            found[path.relative_to(root).as_posix()] = n
    return found


def test_no_module_is_over_800_lines(tmp_path):
    assert long_modules(PACKAGE) == {}, "split these: " + ", ".join(
        f"{f} ({n} lines)" for f, n in long_modules(PACKAGE).items()
    )
    (tmp_path / "big.py").write_text("x = 1\n" * 801, encoding="utf-8")
    (tmp_path / "small.py").write_text("x = 1\n" * 800, encoding="utf-8")
    assert long_modules(tmp_path) == {"big.py": 801}


# ----------------------------------------------------------------------------- public imports


def private_imports(root: Path) -> list[str]:
    """Imports of another subpackage's private module, and ``importlib.import_module`` calls.

    Between subpackages a module imports the other's public names through its ``__init__``
    (``from robotcal.kinematics import compile_chain``), never ``robotcal.kinematics._chain``; the
    facade ``robotcal/__init__.py`` is the exception. A string import would hide an edge from the
    layer check, so ``importlib.import_module`` is refused everywhere.
    """
    problems = []
    for path in sorted(root.rglob("*.py")):
        module = _module_name(path, root)
        parts = module.split(".")
        if len(parts) < 2:
            continue
        for target in sorted(_imports(path, module)):
            t = target.split(".")
            if len(t) > 2 and t[1] != parts[1] and any(p.startswith("_") for p in t[2:]):
                problems.append(f"{module} imports the private module {target}")
        problems += [f"{module}:{line} calls import_module" for line in _import_module_calls(path)]
    return problems


def _import_module_calls(path: Path) -> tuple[int, ...]:
    return _import_module_lines(path.read_text(encoding="utf-8"), path.name)


@functools.cache
def _import_module_lines(text: str, filename: str) -> tuple[int, ...]:
    lines = []
    for node in ast.walk(_tree(text, filename)):
        func = node.func if isinstance(node, ast.Call) else None
        name = getattr(func, "attr", None) or getattr(func, "id", None)
        if name == "import_module":
            lines.append(node.lineno)
    return tuple(lines)


def test_subpackages_import_each_other_through_their_init():
    assert private_imports(PACKAGE) == []


@pytest.mark.parametrize(
    "line, expected",
    [
        (
            "from robotcal.kinematics._chain import compile_chain",
            "imports the private module robotcal.kinematics._chain",
        ),
        ("import importlib\nimportlib.import_module('robotcal.io')", "calls import_module"),
    ],
)
def test_a_private_import_is_found(tmp_path, line, expected):
    copy = tmp_path / "robotcal"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "data"))
    target = copy / "workflow" / "_validate.py"
    target.write_text(target.read_text(encoding="utf-8") + "\n" + line + "\n", encoding="utf-8")
    assert any(expected in p for p in private_imports(copy)), private_imports(copy)


# ----------------------------------------------------------------------------- dispatch on data types


def type_dispatch(root: Path, names: set[str]) -> list[str]:
    """``isinstance`` calls on one of ``names`` (the registered data types and measurement models) outside
    the registry module: the layers ask the registry what a data set is (``type_of``), so that a
    plug-in's type goes where a built-in one goes."""
    problems = []
    for path in sorted(root.rglob("*.py")):
        if path.relative_to(root).as_posix() == "identification/_registry.py":
            continue
        for node in ast.walk(_parse(path)):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance" and len(node.args) == 2:
                classes = node.args[1].elts if isinstance(node.args[1], ast.Tuple) else [node.args[1]]
                hit = sorted({getattr(c, "id", None) or getattr(c, "attr", "") for c in classes} & names)
                if hit:
                    problems.append(f"{path.relative_to(root).as_posix()}:{node.lineno} isinstance on {', '.join(hit)}")
    return problems


def _data_types() -> set[str]:
    from robotcal.identification import measurement_types

    models = {"PointModel", "PoseModel", "DistanceModel", "PlaneModel", "TorqueModel"}
    return {t.data_type.__name__ for t in measurement_types()} | models


def test_no_layer_dispatches_on_a_data_type():
    names = _data_types()
    assert {"Measurements", "DistanceData", "PlaneContacts", "TorqueData"} <= names
    assert type_dispatch(PACKAGE, names) == []


def test_a_dispatch_on_a_data_type_is_found(tmp_path):
    (tmp_path / "m.py").write_text("def f(d):\n    return isinstance(d, (int, rc.PlaneContacts))\n", encoding="utf-8")
    assert type_dispatch(tmp_path, _data_types()) == ["m.py:2 isinstance on PlaneContacts"]
