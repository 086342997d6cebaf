"""Every case of ``limits_cases_units.CASES`` from the command line: its exit status, its message, what it wrote."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import measure, perturbed
from limits_cases_units import CASES
from robotcal.design import candidate_poses
from robotcal.io import load_builtin, read_urdf, write_csv
from robotcal.kinematics import forward_kinematics, joint_values
from robotcal.measure import DistanceData
from robotcal.simulation import bar_poses
from test_mimic import ARM

UR5E = load_builtin("ur5e")


def _points(d: Path, unit: str, scale: float) -> Path:
    """ur5e points in metres times ``scale``, declared in ``unit``."""
    data = measure(perturbed(UR5E, np.random.default_rng(1)), candidate_poses(UR5E, 40, seed=1), 5e-5, 1)
    path = d / f"points-{unit}-{scale:g}.csv"
    write_csv(path, data, UR5E)
    lines = path.read_text().splitlines()
    rows = [r.split(",") for r in lines[2:]]
    n = UR5E.n_joints
    body = [",".join(r[:n] + [repr(float(v) * scale) for v in r[n:]]) for r in rows]
    path.write_text("\n".join([lines[0].replace("length=m", f"length={unit}"), lines[1], *body]) + "\n")
    return path


def _bar(d: Path) -> Path:
    truth = perturbed(UR5E, np.random.default_rng(2))
    poses, pairs = bar_poses(UR5E, candidate_poses(UR5E, 80, seed=4), 30, 0.3)
    p = forward_kinematics(truth, poses)[:, :3, 3]
    path = d / "bar.csv"
    write_csv(path, DistanceData(poses, pairs, np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)), UR5E)
    path.write_text(path.read_text().replace("length=m", "length=mm", 1))
    return path


def _mimic(d: Path, follows: bool, header: str) -> tuple[Path, Path]:
    """The mimic arm's URDF and a file with a column for every chain joint (j3 following j2 or not)."""
    arm = d / "arm.urdf"
    arm.write_text(ARM)
    free = read_urdf(_write(d / "free.urdf", re.sub(r'<mimic joint="j2"[^/]*/>', "", ARM)), tip_link="tool0")
    model = read_urdf(arm, tip_link="tool0")
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.2, 1.2, (40, 4))
    if follows:  # j3 as the model computes it from j2, and the points of the mimic arm
        q3 = rng.uniform(-1.2, 1.2, (40, 3))
        q = np.insert(q3, 2, joint_values(model, q3)[:, 2] + model.joints[2].theta, axis=1)
        p = forward_kinematics(model, q3)[:, :3, 3]
    else:
        p = forward_kinematics(free, q)[:, :3, 3]
    p = p + rng.normal(0, 5e-5, p.shape)
    body = [",".join(repr(float(v)) for v in np.r_[a, b]) for a, b in zip(q, p)]
    name = f"mimic-{follows}-{header[:2]}.csv"
    return arm, _write(d / name, "\n".join(["# units: length=m", header + ",x,y,z", *body]) + "\n")


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _args(case_id: str, d: Path) -> list[str]:
    """The ``identify`` command line of a case (its input files written into ``d``)."""
    ur = ["--model", "ur5e", "--params", "dh"]
    if case_id == "points-metres-declared-mm":
        return [*ur, "--data", str(_points(d, "mm", 1.0))]
    if case_id == "ball-bar-0.3-mm":
        return ["--model", "ur5e", "--params", "d*,a*", "--data", str(_bar(d))]
    if case_id == "points-centimetres-declared-mm":
        return [*ur, "--data", str(_points(d, "mm", 100.0))]
    if case_id == "points-centimetres-accepted":
        return [*ur, "--data", str(_points(d, "mm", 100.0)), "--accept-implausible"]
    joints = "j1,j2,j3,j4" if case_id != "mimic-numbered-columns" else "q1,q2,q3,q4"
    arm, data = _mimic(d, case_id == "mimic-column-follows", joints)
    return ["--model", str(arm), "--tip-link", "tool0", "--params", "all", "--data", str(data)]


def test_every_case_is_well_formed():
    assert len({c["id"] for c in CASES}) == len(CASES)
    for c in CASES:
        assert set(c) == {"id", "input", "outcome", "exit", "message"}
        assert c["outcome"] in ("refused", "warned", "untrusted")
        assert c["exit"] == {"refused": 2, "warned": 0, "untrusted": 1}[c["outcome"]]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_case_from_the_command_line(case, tmp_path):
    out = tmp_path / "res"
    args = ["identify", *_args(case["id"], tmp_path), "--out", str(out)]
    r = subprocess.run([sys.executable, "-m", "robotcal.apps.cli", *args], capture_output=True, text=True, timeout=600)
    said = " ".join((r.stderr + r.stdout).split())
    assert r.returncode == case["exit"], said
    assert case["message"] in said and "Traceback" not in r.stderr
    if case["outcome"] == "refused" or (case["outcome"] == "untrusted" and "--accept-implausible" not in args):
        assert not out.exists()  # nothing written
    else:
        doc = json.loads((out / "result.json").read_text())
        assert doc["status"] == ("implausible" if case["outcome"] == "untrusted" else "converged")
        assert any(case["message"] in w for w in doc["warnings"])
