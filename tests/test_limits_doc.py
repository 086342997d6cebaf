"""docs/limits.md: its table is what docs/gen_limits.py writes from tests/limits_cases_*.py, and its examples run."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "limits.md"


def _generator():
    spec = importlib.util.spec_from_file_location("gen_limits", ROOT / "docs" / "gen_limits.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_table_is_what_the_generator_writes():
    gen = _generator()
    cases = list(gen.load_cases())
    text = PAGE.read_text(encoding="utf-8")
    assert gen.render(text, cases) == text, "docs/limits.md is out of date: run python docs/gen_limits.py"
    table = text.split(gen.START)[1].split(gen.END)[0]
    rows = [l for l in table.splitlines() if l.startswith("| ") and not l.startswith("| Area")]
    assert len(rows) == len(cases) >= 30  # one row per case, every module's
    for area, c in cases:
        assert f"| {area} |" in table and f"`{c['id']}`" in table
    assert {c["outcome"] for _, c in cases} >= {"refused", "untrusted", "warned", "interrupted"}


def test_the_generator_notices_a_stale_table_and_a_missing_marker(tmp_path):
    gen = _generator()
    cases = [("x", {"id": "a", "input": "did a | b", "outcome": "refused", "exit": 2, "message": "no `a`"})]
    page = f"# t\n{gen.START}\nold\n{gen.END}\nend\n"
    new = gen.render(page, cases)
    assert new.startswith("# t\n") and new.endswith(f"{gen.END}\nend\n") and "old" not in new
    assert "| x | did a \\| b | refused | 2 | `no 'a'` | `a` |" in new
    with pytest.raises(ValueError, match="markers"):
        gen.render("# no markers\n", cases)
    check = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_limits.py"), "--check"], capture_output=True)
    assert check.returncode == 0, check.stderr


def test_the_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, str(PAGE), "exec"), {})
