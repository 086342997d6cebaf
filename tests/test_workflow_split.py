"""The workflow layer within issue 15's limits (800 lines a module, 60 a function), its names where they were."""

import ast
from pathlib import Path

import pytest

import robotcal
import robotcal.workflow
import robotcal.workflow._calibrate as calibrate_module

WORKFLOW = Path(robotcal.workflow.__file__).parent
MAX_MODULE_LINES = 800
MAX_FUNCTION_LINES = 60


def _function_lengths(path: Path) -> dict[str, int]:
    """Each function's (methods and nested ones too) lines, from its ``def`` line to its last line."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    return {
        node.name: node.end_lineno - node.lineno + 1
        for node in ast.walk(tree)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
    }


@pytest.mark.parametrize("path", sorted(WORKFLOW.glob("*.py")), ids=lambda p: p.name)
def test_every_workflow_module_and_function_is_within_the_limits(path):
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.name}: {lines} lines"
    long = {name: n for name, n in _function_lengths(path).items() if n > MAX_FUNCTION_LINES}
    assert long == {}, f"{path.name}: {long}"


def test_the_functions_split_to_size_are_the_ones_named():
    """The four that were over 60 lines (75, 67, 64 and 72) are still there, and now within the limit."""
    lengths = {p.name: _function_lengths(p) for p in WORKFLOW.glob("*.py")}
    for module, name in [
        ("_calibrate.py", "calibrate"),
        ("_result.py", "to_dict"),
        ("_points.py", "_calibrate_points"),
        ("_bundle.py", "bundle_files"),
    ]:
        assert 20 < lengths[module][name] <= MAX_FUNCTION_LINES, (module, name)


def test_the_public_names_are_those_of_the_modules_that_define_them():
    """robotcal.workflow names each object of the split modules once, where it is defined (no re-export
    shim in _calibrate), and the facade, the bundle and the package name the same record class."""
    import importlib

    for name in robotcal.workflow.__all__:
        value = getattr(robotcal.workflow, name)
        home = getattr(value, "__module__", None)
        if home and home.startswith("robotcal.workflow."):
            assert getattr(importlib.import_module(home), name) is value, name
    assert not hasattr(calibrate_module, "__all__")  # the split module re-exports nothing
    from robotcal.workflow._bundle import CalibrationResult as in_bundle

    assert robotcal.CalibrationResult is robotcal.workflow.CalibrationResult is in_bundle
    assert robotcal.workflow.CalibrationResult.__module__ == "robotcal.workflow._result"
    assert robotcal.workflow.calibrate is calibrate_module.calibrate
