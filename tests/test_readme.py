"""The README's and the documentation pages' examples run as they are written.

Every fenced ```bash and ```python block of README.md and of docs/**/*.md runs, on its own, in a
fresh temporary folder: bash with ``-euo pipefail`` and the installed ``robotcal`` entry point on
the PATH, python in a fresh namespace in this process. A block whose first line is
``# not run: <why>`` is shown but not run. Blocks of other languages (yaml, text, csv) are not run.
A block that appears on several pages (the README's worked example is also the user guide's)
runs once; the tests below that check what a block wrote share that run. Under xdist the tests of
one page run on one worker (tests/conftest.py groups this file's tests by the page in their id), so
the pages spread over the workers and a check test, which names its page, finds its block's run. The bash blocks are marked ``pipeline`` (``make test`` runs them, ``make test-fast`` does not).
"""

from __future__ import annotations

import ast
import contextlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
NOT_RUN = "# not run:"
_FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", flags=re.S | re.M)


@dataclass(frozen=True)
class Block:
    """One fenced block: the page (relative to the repository), its first line number, language and code."""

    page: str
    line: int
    lang: str
    code: str

    @property
    def runs(self) -> bool:
        return self.lang in ("bash", "python") and not self.code.lstrip().startswith(NOT_RUN)

    @property
    def name(self) -> str:
        return f"{self.page}:{self.line}"


def pages() -> list[Path]:
    return [README, *sorted(DOCS.rglob("*.md"))]


def page_blocks(page: Path) -> list[Block]:
    """Every fenced block of a markdown page, in order."""
    text = page.read_text(encoding="utf-8")
    rel = page.relative_to(ROOT).as_posix()
    return [Block(rel, text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2)) for m in _FENCE.finditer(text)]


def runnable_blocks() -> list[Block]:
    """The blocks that run, each text once (its first occurrence)."""
    seen: set[str] = set()
    out = []
    for page in pages():
        for b in page_blocks(page):
            if b.runs and b.code not in seen:
                seen.add(b.code)
                out.append(b)
    return out


def find_block(page: Path, lang: str, *needles: str) -> str:
    """The code of the one block of `page` in `lang` that contains every needle."""
    found = [b.code for b in page_blocks(page) if b.lang == lang and all(n in b.code for n in needles)]
    assert len(found) == 1, f"{page.name}: {len(found)} {lang} blocks hold {needles}"
    return found[0]


def _entry_point() -> str | None:
    here = Path(sys.executable).parent / "robotcal"
    return str(here) if here.exists() else shutil.which("robotcal")


def _block_folder(factory: pytest.TempPathFactory) -> Path:
    """A fresh folder for one block, where ``tests/`` and ``bench/`` are the checkout's (as from its root)."""
    folder = factory.mktemp("block")
    for name in ("tests", "bench"):
        (folder / name).symlink_to(ROOT / name, target_is_directory=True)
    return folder


class Runner:
    """Runs blocks in fresh folders; the same bash text runs once per test session."""

    def __init__(self, factory: pytest.TempPathFactory) -> None:
        self.factory = factory
        self.done: dict[str, Path] = {}
        self.printed: dict[str, str] = {}

    def bash(self, code: str) -> Path:
        if code in self.done:
            return self.done[code]
        exe = _entry_point()
        if exe is None:
            pytest.fail("the robotcal entry point is not installed (pip install -e .)")
        folder = _block_folder(self.factory)
        path = os.pathsep.join([str(Path(exe).parent), os.environ.get("PATH", "")])
        env = dict(os.environ, PATH=path, OPENBLAS_NUM_THREADS="1")
        run = subprocess.run(
            ["bash", "-euo", "pipefail", "-c", code], cwd=folder, env=env, capture_output=True, text=True, timeout=600
        )
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
        assert "Traceback" not in run.stderr, run.stderr[-3000:]
        self.done[code] = folder
        return folder

    def python(self, code: str, name: str) -> str:
        """Run the block in a fresh namespace, in a fresh folder; return what it printed."""
        if code in self.printed:
            return self.printed[code]
        folder = _block_folder(self.factory)
        out = io.StringIO()
        here = Path.cwd()
        os.chdir(folder)
        try:
            with contextlib.redirect_stdout(out):
                exec(compile(code, name, "exec"), {"__name__": "__doc_block__"})
        finally:
            os.chdir(here)
        self.printed[code] = out.getvalue()
        return self.printed[code]


@pytest.fixture(scope="session")
def runner(tmp_path_factory: pytest.TempPathFactory) -> Runner:
    return Runner(tmp_path_factory)


def block_marks(b: Block) -> list[pytest.MarkDecorator]:
    """A bash block runs the command line in subprocesses, most of them a whole pipeline (simulate,
    identify, validate, report): ``pipeline``, with the tests of what it wrote. A python block is ``slow``
    (most fit or simulate a robot), out of the inner loop of ``pytest -m "not slow"``."""
    return [pytest.mark.pipeline] if b.lang == "bash" else [pytest.mark.slow]


@pytest.mark.parametrize(
    "block", [pytest.param(b, marks=block_marks(b)) for b in runnable_blocks()], ids=lambda b: b.name
)
def test_documented_block_runs(block: Block, runner: Runner) -> None:
    if block.lang == "bash":
        runner.bash(block.code)
    else:
        runner.python(block.code, block.name)


def test_blocks_are_found_and_marked():
    """The block finder sees what the pages hold: no runnable block is lost to a fence it misreads."""
    for page in pages():
        text = page.read_text(encoding="utf-8")
        blocks = page_blocks(page)
        assert text.count("\n```") + text.startswith("```") == 2 * len(blocks), page
        for b in blocks:
            if b.lang == "python" and b.runs:
                ast.parse(b.code)  # a python block is python, not a fragment
            if b.lang in ("sh", "shell", "console", "py"):
                pytest.fail(f"{b.name}: write ```bash or ```python (they run), or ```text (it does not)")
    assert any(b.page == "README.md" for b in runnable_blocks())


def test_readme_is_short():
    assert README.stat().st_size <= 15 * 1024
    text = README.read_text(encoding="utf-8")
    assert not re.search(r"\b\d+ tests\b", text), "test counts belong to CI's output, not to prose"
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    assert links and all((ROOT / link).is_file() for link in links if "://" not in link), links


@pytest.mark.pipeline
@pytest.mark.parametrize("page", ["README.md"])
def test_the_file_workflow_block_runs_as_written(runner: Runner, page: str) -> None:
    script = find_block(README, "bash", "robotcal validate")
    assert script == find_block(DOCS / "guide.md", "bash", "robotcal validate"), "the guide shows the README's example"
    assert "other.csv" in script and "robotcal report" in script
    tmp_path = runner.bash(script)
    for f in (
        "poses.csv",
        "meas.npz",
        "truth.yaml",
        "other.csv",
        "res/result.json",
        "res/manifest.json",
        "res/validation.json",
        "res/report.html",
    ):
        assert (tmp_path / f).exists(), f
    s = json.loads((tmp_path / "res" / "result.json").read_text())
    v = json.loads((tmp_path / "res" / "validation.json").read_text())
    assert s["status"] == "converged" and s["quantities"] == ["position"] and s["holdout"]["verdict"] == "better"
    # the validation data come from the same robot: the calibration carries over, down to the noise
    assert v["verdict"] == "better" and v["after_mm"]["rms"] < 0.2 < 1.0 < v["before_mm"]["rms"]
    assert (tmp_path / "other.csv").read_text().startswith("# units: length=mm angle=deg")
    c = json.loads((tmp_path / "comp" / "result.json").read_text())  # the compensate step: 30 targets of other.csv
    assert c["status"] == ["reached"] * 30 and c["verification"]["compared"] == 30
    assert c["verification"]["compensated_mm"]["mean_mm"] < 0.1 * c["verification"]["nominal_mm"]["mean_mm"]


@pytest.mark.pipeline
@pytest.mark.parametrize("page", ["docs/measurement-types.md"])
def test_the_plane_and_distance_block_runs_as_written(runner: Runner, page: str) -> None:
    script = find_block(ROOT / page, "bash", "--kind plane", "--kind distance")
    tmp_path = runner.bash(script)
    for folder, kind in (("res-planes", "plane"), ("res-bar", "distance")):
        s = json.loads((tmp_path / folder / "result.json").read_text())
        (block,) = s["holdout"]["blocks"]
        assert s["status"] == "converged" and block["kind"] == kind and block["verdict"] == "better"
        assert block["after_mm"]["rms"] < 0.05 < 0.5 < block["before_mm"]["rms"], (kind, block)
    # the bar's 0.01 mm noise is what is left on held-out pairs
    bar = json.loads((tmp_path / "res-bar" / "result.json").read_text())["holdout"]["blocks"][0]
    assert 0.005 < bar["after_mm"]["rms"] < 0.02
    v = json.loads((tmp_path / "res-planes" / "validation.json").read_text())
    assert v["blocks"][0]["kind"] == "plane" and v["verdict"] == "better" and v["after_mm"]["rms"] < 1e-6
    setup = (tmp_path / "planes.yaml").read_text().splitlines()[0]
    assert setup.startswith("# robotcal simulate set-up") and '"planes"' in setup


@pytest.mark.parametrize("page", ["docs/measurement-types.md"])
def test_the_measurement_types_example_prints_what_it_says(runner: Runner, page: str) -> None:
    code = find_block(ROOT / page, "python", "DistanceData", "PlaneContacts")
    out = runner.python(code, "docs/measurement-types.md").splitlines()
    assert out[0].startswith("converged distance")
    assert out[1] == str([f"base_{f}" for f in ("x", "y", "z", "rx", "ry", "rz")])
    assert out[2].startswith("converged ['point', 'plane']") and "plane_table_d" in out[2]
    assert out[3].startswith("distance") and float(out[3].split()[1]) < 1e-9
    assert float(out[4]) < 1e-12


def test_every_public_subpackage_has_an_api_page():
    import robotcal

    packages = sorted(p.name for p in (ROOT / "src" / "robotcal").iterdir() if (p / "__init__.py").exists())
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for name in packages:
        module = __import__(f"robotcal.{name}", fromlist=["__all__"])
        if not getattr(module, "__all__", None):
            continue  # robotcal.apps: the command line, documented by the generated cli.md
        page = DOCS / "api" / f"{name}.md"
        assert page.read_text(encoding="utf-8").strip().endswith(f"::: robotcal.{name}"), page
        assert f"api/{name}.md" in nav, f"api/{name}.md is not in mkdocs.yml's nav"
    assert robotcal.__all__


def _hooks():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import docs_hooks
    finally:
        sys.path.remove(str(ROOT / "tools"))
    return docs_hooks


def test_nav_leaves_out_absent_pages_and_keeps_the_rest():
    hooks = _hooks()
    nav = [
        {"Home": "index.md"},
        {"Guide": [{"Files": "guide.md"}, {"Intervals": "intervals.md"}]},
        {"Later": [{"Limits": "limits.md"}]},
        {"Site": "https://example.org/"},
    ]
    pruned = hooks._prune(nav, {"index.md", "guide.md", "cli.md"})
    assert pruned == [{"Home": "index.md"}, {"Guide": [{"Files": "guide.md"}]}, {"Site": "https://example.org/"}]
    assert hooks._nav_paths(pruned) == ["index.md", "guide.md", "https://example.org/"]
    assert hooks._prune(["limits.md"], set()) is None


def test_cli_reference_lists_every_command_and_option():
    """The generated command-line page names every sub-command and every option string of the parser."""
    cli_reference = _hooks().cli_reference
    import argparse

    from robotcal.apps.cli import build_parser

    parser = build_parser()
    page = cli_reference(parser)
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        section = page.split(f"## robotcal {name}\n", 1)[1].split("\n## ", 1)[0]
        for action in command._actions:
            for option in action.option_strings:
                assert f"`{option}`" in section, (name, option)
            for choice in action.choices or ():
                assert f"`{choice}`" in section, (name, action.dest, choice)
    assert page.count("\n## robotcal ") == len(sub.choices)
    # help text is escaped: a pattern such as 'd*' cannot open emphasis across the page
    assert "d\\*" in page
