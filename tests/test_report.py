"""The HTML report: self-contained, complete, and rendering in a real browser."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from robotcal.apps.cli import main

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("rep")
    assert (
        main(
            [
                "simulate",
                "--model",
                "ur5e",
                "--errors",
                "1,1",
                "--trajectory",
                "heldout",
                "--noise-mm",
                "0.05",
                "--device-frame",
                "1,2,0.5,0,180,30",
                "--out",
                str(d / "traj.npz"),
                "--quiet",
            ]
        )
        == 0
    )
    assert main(["identify", "--model", "ur5e", "--data", str(d / "traj.npz"), "--out", str(d / "res"), "--quiet"]) == 0
    assert main(["report", str(d / "res"), "--quiet"]) == 0
    return d / "res" / "report.html"


@pytest.mark.slow
def test_report_is_self_contained_and_complete(report):
    text = report.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:)""", text), "the report must not load anything"
    assert "http://" not in text and "https://" not in text
    for section in (
        "Warnings",
        "Accuracy on held-out poses",
        "Identified parameters",
        "Identifiability",
        "Parameter choice (cross-validation)",
        "Residuals of the fit",
        "Trajectory",
        "Task-space accuracy map",
    ):
        assert f"<h2>{section}" in text, section
    assert len(re.findall(r'<img src="data:image/png;base64,', text)) >= 6
    assert "Residuals per fit pose and per axis" in text  # points: x, y, z in mm (a torque fit's are per joint)
    assert "not identifiable by any poses" in text or "cannot be identified" in text  # the warnings are shown


def test_report_needs_a_result(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no result.json" in capsys.readouterr().err


def _browser() -> str | None:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.mark.slow
def test_report_renders_in_headless_chromium(report):
    browser = _browser()
    if browser is None:
        if os.environ.get("ROBOTCAL_REQUIRE_BROWSER"):
            pytest.fail("Chromium is required here (ROBOTCAL_REQUIRE_BROWSER is set) but is not installed")
        pytest.skip("Chromium is not installed here (Debian package 'chromium'); .ci/run installs it")
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
            "--dump-dom",
            Path(report).as_uri(),
        ]
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    console = [l for l in run.stderr.splitlines() if ":CONSOLE" in l]
    assert not console, console
    m = re.search(r"figures rendered: (\d+)/(\d+)", run.stdout)
    assert m, "the page's load handler did not run"
    ok, total = int(m.group(1)), int(m.group(2))
    assert total >= 6 and ok == total
