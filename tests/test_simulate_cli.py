"""The simulate and poses commands: option checks, and poses designed for the measured point."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.design import candidate_poses, design_poses
from robotcal.io import read_poses


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "args,pattern",
    [
        (["--random", "0"], "--random must be a positive number of poses, got 0"),
        (["--random", "-3"], "--random must be a positive number of poses, got -3"),
        (["--duration", "-1"], "--duration must be a finite positive number (s), got -1"),
        (["--duration", "nan"], "--duration must be a finite positive number (s), got nan"),
        (["--sample-dt", "0"], "--sample-dt must be a finite positive number (s), got 0"),
        (["--sample-dt", "nan"], "--sample-dt must be a finite positive number (s), got nan"),
        (["--duration", "1", "--sample-dt", "2"], "--sample-dt 2 s is longer than --duration 1 s"),
        (["--settle-time", "inf", "--random", "2"], "--settle-time must be a finite positive number (s), got inf"),
        (["--servo-bandwidth", "-2"], "--servo-bandwidth must be a finite non-negative number (Hz), got -2"),
        (
            ["--kp", "0", "--servo-bandwidth", "0"],
            "--kp 0 with --servo-bandwidth 0 leaves the joints without stiffness",
        ),
        (["--random", "2", "--poses", "p.csv"], "give either --poses or --random, not both"),
        (["--noise-mm", "-1"], "--noise-mm must be a finite non-negative number (mm), got -1"),
        (["--joint-noise-mrad", "nan"], "--joint-noise-mrad must be a finite non-negative number (mrad), got nan"),
    ],
)
def test_bad_simulate_options_exit_2_with_one_line(tmp_path, capsys, args, pattern):
    code, _, err = _run(capsys, "simulate", "--model", "paper-arm", "--out", tmp_path / "m.npz", *args)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0] == f"robotcal: error: {pattern}"
    assert not (tmp_path / "m.npz").exists()


def test_simulate_servo_options_reach_the_simulator(tmp_path, capsys):
    code, out, err = _run(
        capsys,
        "simulate",
        "--model",
        "paper-arm",
        "--random",
        "2",
        "--kp",
        "0",
        "--servo-bandwidth",
        "6",
        "--gravity-compensation",
        "on",
        "--settle-time",
        "3",
        "--out",
        tmp_path / "m.npz",
        "--json",
    )
    assert code == 0, err
    servo = json.loads(out)["servo"]
    assert servo["kp_min"] == 0 and servo["bandwidth_hz"] == 6 and servo["gravity_compensation"] is True
    assert all(k > 0 for k in servo["kp"]) and len(set(servo["kp"])) > 1  # scaled per joint


def test_poses_marker_designs_for_the_offset_point(tmp_path, capsys):
    """UR5e, joint offsets only: the flange point lies on axis 6, so theta6 is invisible; a marker
    0.1 m off the axis makes it identifiable, and the design counts it, as the fit does."""
    common = ["poses", "--model", "ur5e", "--count", "10", "--candidates", "200", "--params", "joint_offsets", "--json"]
    code, out, _ = _run(capsys, *common, "--out", tmp_path / "plain.csv")
    plain = json.loads(out)
    code2, out, _ = _run(capsys, *common, "--marker", "0.1,0,0", "--out", tmp_path / "marker.csv")
    offset = json.loads(out)
    assert code == code2 == 0
    assert plain["unidentifiable"] == ["theta6"] and len(plain["parameters"]) == 5
    assert offset["unidentifiable"] == [] and len(offset["parameters"]) == 6
    # the same design as the library's for the model with the tool point moved
    model = load_builtin("ur5e")
    tool = np.array(model.tool)
    tool[:3, 3] += tool[:3, :3] @ np.array([0.1, 0.0, 0.0])
    marked = replace(model, tool=tool)
    plan = design_poses(marked, candidate_poses(marked, 200, seed=0), 10, "joint_offsets")
    assert offset["value"] == pytest.approx(plan.value, rel=1e-12) and offset["value"] != plain["value"]
    np.testing.assert_allclose(read_poses(tmp_path / "marker.csv", model), plan.q, atol=1e-11)
    # the fit on data measured at that point identifies what the design counted
    # simulate records positions only unless --orientation: from positions alone, with the tool point fitted
    # (identify always fits it), theta6 is one combination with tool_x/tool_y; the orientation determines it
    code, _, err = _run(
        capsys,
        "simulate",
        "--model",
        "ur5e",
        "--errors",
        "0.5,0.5",
        "--poses",
        tmp_path / "marker.csv",
        "--marker",
        "0.1,0,0",
        "--orientation",
        "--out",
        tmp_path / "m.npz",
        "--quiet",
    )
    assert code == 0, err
    code, _, err = _run(
        capsys,
        "identify",
        "--model",
        "ur5e",
        "--data",
        tmp_path / "m.npz",
        "--params",
        "joint_offsets",
        "--holdout",
        "0",
        "--out",
        tmp_path / "res",
        "--quiet",
    )
    res = json.loads((tmp_path / "res" / "result.json").read_text())
    assert code == 0, err
    assert "theta6" in [p["name"] for p in res["parameters"]] and "theta6" not in res["unidentifiable"]


@pytest.mark.slow
def test_marker_on_a_truth_file_that_carries_one_is_refused_naming_both(tmp_path, capsys):
    """A truth file's tool point holds its simulation's marker (its set-up line says which): a second --marker
    would be added on top of it, so simulate and poses refuse it, naming both (exit 2, nothing written); the
    truth without --marker is measured at the one marker."""
    from robotcal.io import load_robot
    from robotcal.simulation import truth_marker

    truth, nominal = tmp_path / "truth.yaml", load_builtin("ur5e")
    sim = ["simulate", "--model", "ur5e", "--random", "3", "--errors", "0.1,0.1", "--marker", "0,0,0.1"]
    assert _run(capsys, *sim, "--out", tmp_path / "m.csv", "--truth", truth, "--quiet")[0] == 0
    assert truth_marker(truth) == (0.0, 0.0, 0.1) and truth_marker(tmp_path / "m.csv") is None
    shift = (np.linalg.inv(nominal.tool) @ load_robot(str(truth)).tool)[:3, 3]
    assert abs(shift[2] - 0.1) < 2e-3  # the marker once (0.1 m), not twice, with the drawn tool errors
    for cmd in (["simulate", "--random", "3"], ["poses", "--count", "40", "--candidates", "60"]):
        code, _, err = _run(
            capsys, cmd[0], "--model", truth, *cmd[1:], "--marker", "0,0.05,0", "--out", tmp_path / "x.csv"
        )
        assert code == 2 and "--marker 0,0.05,0:" in err and "already carries the marker 0,0,0.1" in err, err
        assert not (tmp_path / "x.csv").exists() and "Traceback" not in err
    assert _run(capsys, "simulate", "--model", truth, "--random", "3", "--out", tmp_path / "y.csv", "--quiet")[0] == 0
