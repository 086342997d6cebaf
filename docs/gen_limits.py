"""Write the "Limits and safety" table of docs/limits.md from the cases that the tests run.

Every module ``tests/limits_cases_*.py`` defines ``CASES``, a list of dicts with the keys ``id``,
``input`` (what the user did), ``outcome`` (``refused``, ``warned``, ``untrusted`` or
``interrupted``), ``exit`` (the exit status) and ``message`` (a substring of what robotcal
prints); its tests run every case. This script puts one row per case between the markers
``<!-- limits-table:start -->`` and ``<!-- limits-table:end -->`` of docs/limits.md, so that the
table says what the tests check, and tests/test_limits_doc.py fails when the page is not what
this script writes.

Usage: ``python docs/gen_limits.py`` (rewrite the page) or ``python docs/gen_limits.py --check``
(exit 1 when the page is out of date).
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "limits.md"
TESTS = ROOT / "tests"
START, END = "<!-- limits-table:start -->", "<!-- limits-table:end -->"
KEYS = ("id", "input", "outcome", "exit", "message")
OUTCOMES = ("refused", "untrusted", "warned", "interrupted")


def load_cases(tests: Path = TESTS) -> Iterator[tuple[str, dict[str, Any]]]:
    """``(area, case)`` for every case of every ``tests/limits_cases_*.py``, in file order.

    Raises
    ------
    ValueError
        A case without one of the keys, or with an unknown outcome (naming the module and case).
    """
    if str(tests) not in sys.path:
        sys.path.insert(0, str(tests))  # the modules may import the tests' helpers
    for path in sorted(tests.glob("limits_cases_*.py")):
        spec = importlib.util.spec_from_file_location(path.stem, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        for case in module.CASES:
            missing = [k for k in KEYS if k not in case]
            if missing or case["outcome"] not in OUTCOMES:
                raise ValueError(f"{path.name}: case {case.get('id')!r}: missing {missing} or unknown outcome")
            yield path.stem.removeprefix("limits_cases_"), case


def _cell(text: Any) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def table(cases: list[tuple[str, dict[str, Any]]]) -> str:
    """The markdown table: one row per case, by area, then by outcome, in the order of the files."""
    rows = sorted(enumerate(cases), key=lambda ic: (ic[1][0], OUTCOMES.index(ic[1][1]["outcome"]), ic[0]))
    lines = [
        "| Area | What was done | Outcome | Exit | Message (contains) | Test case |",
        "|---|---|---|---|---|---|",
    ]
    for _, (area, c) in rows:
        message = _cell(c["message"]).replace("`", "'")
        lines.append(
            f"| {area} | {_cell(c['input'])} | {c['outcome']} | {int(c['exit'])} | `{message}` | `{_cell(c['id'])}` |"
        )
    return "\n".join(lines)


def render(page: str, cases: list[tuple[str, dict[str, Any]]]) -> str:
    """``page`` with the table between the markers replaced.

    Raises
    ------
    ValueError
        The page does not hold both markers, in order.
    """
    i, j = page.find(START), page.find(END)
    if i < 0 or j < i:
        raise ValueError(f"the page has no {START} ... {END} markers")
    return page[: i + len(START)] + "\n" + table(cases) + "\n" + page[j:]


def main(argv: list[str]) -> int:
    cases = list(load_cases())
    text = PAGE.read_text(encoding="utf-8")
    new = render(text, cases)
    if "--check" in argv:
        if new != text:
            print(f"{PAGE} is out of date: run python docs/gen_limits.py", file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(new, encoding="utf-8")
    print(f"wrote {len(cases)} cases to {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
