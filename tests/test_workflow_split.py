"""The workflow layer within issue 15's limits (800 lines a module, 60 a function), its names where they were."""

import ast
from pathlib import Path

import pytest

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


def test_every_name_of_the_split_module_is_importable_from_it_and_the_package():
    for name in calibrate_module.__all__:
        value = getattr(calibrate_module, name)
        assert value is not None
        if name in robotcal.workflow.__all__:
            assert getattr(robotcal.workflow, name) is value, name
    assert {"CalibrationResult", "calibrate", "calibrate_blocks", "candidate_sets", "position_errors"} <= set(
        calibrate_module.__all__
    )
    # the record is defined once: the package, the split module and the bundle name the same class
    from robotcal.workflow import CalibrationResult
    from robotcal.workflow import CalibrationResult as in_bundle

    assert robotcal.workflow.CalibrationResult is CalibrationResult is in_bundle is calibrate_module.CalibrationResult
    assert CalibrationResult.__module__ == "robotcal.workflow._result"
