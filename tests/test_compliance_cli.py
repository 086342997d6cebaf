"""The compliance options of the command line: ``--payload`` (identify, simulate) and ``--stiffness`` (simulate).

Bad values exit with status 2 and a message naming the option, never a traceback; an elastic
simulation states its payload in the measurement file, keeps its stiffnesses in the truth file,
and a calibration with ``--params ...,compliance`` states what it assumed in ``result.json``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robotcal.io import load_builtin, read_measurements, save_model

pytestmark = pytest.mark.pipeline

CLI = str(Path(sys.executable).with_name("robotcal"))


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=600, cwd=cwd, env=os.environ.copy())


@pytest.mark.parametrize(
    "payload, message",
    [
        ("-1,0,0,0", "--payload mass must be a finite non-negative number of kg, got -1.0"),
        ("10,0,0,20", "--payload com (0.0, 0.0, 20.0) is 20 m from the tool frame, more than 10 m: is it in mm?"),
        ("10,0,0", "--payload must be MASS,X,Y,Z (kg, then m in the tool frame), got '10,0,0'"),
        ("ten,0,0,0", "--payload must be MASS,X,Y,Z"),
    ],
)
def test_a_bad_payload_exits_2_naming_it(payload, message, tmp_path):
    run = _run(
        "identify", "--model", "kuka-kr210", "--data", "none.csv", "--payload", payload, "--out", "r", cwd=tmp_path
    )
    assert run.returncode == 2 and message in run.stderr, run.stderr
    assert "Traceback" not in run.stderr and not (tmp_path / "r").exists()


def test_compliance_on_a_robot_without_inertials_exits_2_naming_the_link(tmp_path):
    bare = load_builtin("ur5e")
    bare = replace(bare, joints=tuple(replace(j, inertial=None) for j in bare.joints))
    save_model(bare, tmp_path / "bare.yaml")
    run = _run(
        "identify", "--model", "bare.yaml", "--data", "none.csv", "--payload", "3,0,0,0.05", "--out", "r", cwd=tmp_path
    )
    assert run.returncode == 2 and "compliance needs the mass of every moving link" in run.stderr, run.stderr
    assert "joint 'shoulder_pan'" in run.stderr and "Traceback" not in run.stderr


def test_a_bad_stiffness_exits_2_naming_it(tmp_path):
    for value in ("4e6,5e6", "4e6,5e6,3e6,6e5,5e5,-1"):
        run = _run(
            "simulate", "--model", "kuka-kr210", "--random", "3", "--stiffness", value, "--out", "d.npz", cwd=tmp_path
        )
        assert run.returncode == 2 and "--stiffness must be 6 finite non-negative stiffnesses" in run.stderr, run.stderr
        assert "Traceback" not in run.stderr and not (tmp_path / "d.npz").exists()


@pytest.mark.study  # a minute on a loaded machine; docs/compliance.md's block runs the same pipeline in `make test`
def test_an_elastic_simulation_and_its_calibration(tmp_path):
    stiff = "4e6,5e6,3e6,6e5,5e5,3e5"
    sim = _run(
        "simulate", "--model", "kuka-kr210", "--random", "40", "--stiffness", stiff, "--payload", "150,0.05,0,0.2",
        "--servo-bandwidth", "5", "--noise-mm", "0.02", "--seed", "5", "--out", "d.npz", "--truth", "t.yaml",
        "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    data = read_measurements(tmp_path / "d.npz", load_builtin("kuka-kr210"))[0]
    assert data.meta["payload"] == {"mass_kg": 150.0, "com_m": [0.05, 0.0, 0.2], "frame": "tool"}
    assert "c2" not in json.dumps(data.meta) and "c2: 2.0e-07" in (tmp_path / "t.yaml").read_text()
    idf = _run(
        "identify", "--model", "kuka-kr210", "--data", "d.npz", "--params", "dh,compliance", "--frame", "known",
        "--out", "res", cwd=tmp_path,
    )  # fmt: skip
    assert idf.returncode == 0, idf.stderr
    said = " ".join(idf.stdout.split())
    assert "Compliance: deflection under gravity" in said  # the console states it too
    used = "d.npz: its metadata's payload 150 kg at [0.05, 0.0, 0.2] m (tool frame) is used (no --payload given)"
    assert used in said  # no --payload: the file's, said so
    doc = json.loads((tmp_path / "res" / "result.json").read_text())
    assert used in doc["warnings"]
    c = doc["compliance"]
    assert c["payload"]["mass_kg"] == 150.0 and c["gravity_frame"] == "robot base"
    k = np.array([c["stiffness"][f"c{i}"] for i in (2, 3)])
    np.testing.assert_allclose(k, [5e6, 3e6], rtol=0.1)  # the main axes, from 30 noisy poses
    assert c["heldout_ignored_mm"]["rms"] > 10 * c["heldout_after_mm"]["rms"]
    assert c["deflection_mm"]["samples"] == 400 and c["deflection_mm"]["max"] > 1.0
    rep = _run("report", "res", cwd=tmp_path)
    assert rep.returncode == 0, rep.stderr
    page = (tmp_path / "res" / "report.html").read_text(encoding="utf-8")
    assert "<h2>Joint compliance</h2>" in page and "Predicted tool deflection under gravity and payload" in page
