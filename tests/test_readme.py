"""The README's file workflow runs as it is written, with the installed ``robotcal`` entry point."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## Calibrating a real robot from files"


def readme_blocks(section: str = SECTION) -> list[str]:
    """The ```sh blocks of one README section (up to the next '## ' heading)."""
    text = README.read_text(encoding="utf-8")
    start = text.index(section)
    end = text.find("\n## ", start + len(section))
    body = text[start : end if end >= 0 else len(text)]
    return re.findall(r"```sh\n(.*?)```", body, flags=re.S)


def _entry_point() -> str | None:
    here = Path(sys.executable).parent / "robotcal"
    return str(here) if here.exists() else shutil.which("robotcal")


def test_the_file_workflow_block_runs_as_written(tmp_path):
    exe = _entry_point()
    if exe is None:
        pytest.fail("the robotcal entry point is not installed (pip install -e .)")
    blocks = readme_blocks()
    assert len(blocks) == 2, "the section should hold two shell blocks: the file workflow, planes and distances"
    script = blocks[0]
    assert "other.csv" in script and "robotcal validate" in script and "robotcal report" in script
    env = dict(
        os.environ, PATH=os.pathsep.join([str(Path(exe).parent), os.environ.get("PATH", "")]), OPENBLAS_NUM_THREADS="1"
    )
    run = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "Traceback" not in run.stderr and "warning: the calibrated model is" not in run.stdout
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


def test_the_plane_and_distance_block_runs_as_written(tmp_path):
    exe = _entry_point()
    if exe is None:
        pytest.fail("the robotcal entry point is not installed (pip install -e .)")
    script = readme_blocks()[1]
    assert "--kind plane" in script and "--kind distance" in script
    env = dict(
        os.environ, PATH=os.pathsep.join([str(Path(exe).parent), os.environ.get("PATH", "")]), OPENBLAS_NUM_THREADS="1"
    )
    run = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "Traceback" not in run.stderr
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
