"""``robotcal compensate``: the commands, the correction table, the verification, and bad input (exit 2)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from robotcal.apps.cli import main  # noqa: E402
from robotcal.io import load_model  # noqa: E402
from robotcal.kinematics import forward_kinematics  # noqa: E402


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """A noise-free calibration of an as-built paper-arm (1 mm, 1 mrad errors), and its truth."""
    d = tmp_path_factory.mktemp("compensate")
    for argv in (
        ["poses", "--model", "paper-arm", "--count", "40", "--candidates", "600", "--out", d / "poses.csv"],
        ["simulate", "--model", "paper-arm", "--errors", "1,1", "--poses", d / "poses.csv"]
        + ["--out", d / "meas.csv", "--truth", d / "truth.yaml"],
        ["identify", "--model", "paper-arm", "--data", d / "meas.csv", "--params", "dh", "--holdout", "0"]
        + ["--out", d / "res"],
    ):
        assert main([str(a) for a in argv] + ["--quiet"]) == 0
    truth = load_model(d / "truth.yaml")
    lim = truth.joint_limits
    q = np.random.default_rng(7).uniform(0.7 * lim[:, 0], 0.7 * lim[:, 1], (12, truth.n_joints))
    p = forward_kinematics(truth, q)[:, :3, 3]
    return d, p


def _targets(path, p, *, unit="mm", header="x,y,z", extra=()):
    scale = {"mm": 1e3, "m": 1.0}[unit]
    rows = [",".join(f"{v * scale:.9f}" for v in r) for r in p] + list(extra)
    path.write_text(f"# units: length={unit}\n{header}\n" + "\n".join(rows) + "\n")
    return path


def _csv(path):
    return [r for r in csv.reader(path.open()) if r and not r[0].startswith("#")]


@pytest.mark.slow
def test_compensate_writes_commands_corrections_and_the_verification(calibrated, tmp_path, capsys):
    d, p = calibrated
    t = _targets(tmp_path / "t.csv", p)
    code, out, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", t, "--out", tmp_path / "c", "--verify",
        "--truth", d / "truth.yaml", "--out-angle-unit", "deg",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads((tmp_path / "c" / "result.json").read_text())
    assert doc["compensated"]["counts"]["reached"] == 12 and doc["status"] == ["reached"] * 12
    v = doc["verification"]
    assert v["compensated_mm"]["mean_mm"] < 1e-4  # noise-free: the calibrated model is the truth to 0.1 um
    assert v["nominal_mm"]["mean_mm"] > 0.5 and v["improvement"] > 1000
    assert v["steady_state"]["max_joint_error"] <= 1e-9
    assert doc["targets_file"]["units"]["length"] == "mm"
    assert sorted(json.loads((tmp_path / "c" / "manifest.json").read_text())["files"]) == sorted(doc["files"])
    commands = _csv(tmp_path / "c" / "commands.csv")
    assert commands[0][:3] == ["target", "status", "shoulder_1"] and len(commands) == 13
    q = np.radians([[float(x) for x in r[2:9]] for r in commands[1:]])
    truth = load_model(d / "truth.yaml")
    assert np.linalg.norm(forward_kinematics(truth, q)[:, :3, 3] - p, axis=1).max() < 1e-6  # 1 um on the truth
    per_target = _csv(tmp_path / "c" / "verification.csv")
    assert [float(r[3]) for r in per_target[1:]] == pytest.approx(
        [float(x) for x in np.linalg.norm(forward_kinematics(truth, q)[:, :3, 3] - p, axis=1) * 1e3], abs=1e-6
    )
    assert "Achieved error on the simulated as-built arm" in out and "compensated commands" in out
    page = (tmp_path / "c" / "compensation.html").read_text()
    assert "Achieved error on the simulated as-built arm (12 targets)" in page and "data:image/png;base64," in page
    assert (tmp_path / "c" / "errors.png").read_bytes()[:4] == b"\x89PNG"
    code, out, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", t, "--out", tmp_path / "off", "--verify",
        "--truth", d / "truth.yaml", "--gravity-compensation", "off",
    )  # fmt: skip
    assert code == 0, err
    off = json.loads((tmp_path / "off" / "result.json").read_text())["verification"]
    assert "integral term" in off["steady_state"]["controller"] and "gravity" not in off["steady_state"]["controller"]
    assert off["steady_state"]["max_joint_error"] <= 1e-9  # the integral term alone holds the commands
    assert off["compensated_mm"]["mean_mm"] < 1e-4


@pytest.mark.slow
def test_unreachable_targets_get_their_status_and_the_rest_is_computed(calibrated, tmp_path, capsys):
    d, p = calibrated
    t = _targets(tmp_path / "t.csv", p[:4], unit="m", extra=["2.0,0,0"])
    code, out, err = _run(capsys, "compensate", "--result", d / "res", "--targets", t, "--out", tmp_path / "c")
    assert code == 1, err  # written, but not every target is reached: the exit status says so
    commands = _csv(tmp_path / "c" / "commands.csv")
    assert [r[1] for r in commands[1:]] == ["reached"] * 4 + ["unreachable"]
    corrections = _csv(tmp_path / "c" / "corrections.csv")
    assert corrections[5][1] == "unreachable" and corrections[5][2:] == [""] * 7
    assert all(c != "" for r in corrections[1:5] for c in r)
    assert "5 (line 7) unreachable" in " ".join(out.split())
    assert "Not reached; their commands are not solutions: target 5 (unreachable)" in (
        (tmp_path / "c" / "compensation.html").read_text()
    )


def test_other_columns_and_units_use_the_measurement_file_options(calibrated, tmp_path, capsys):
    d, p = calibrated
    t = _targets(tmp_path / "t.csv", p[:3], unit="m", header="px,py,pz")
    code, _, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", t, "--position", "px,py,pz", "--out", tmp_path / "c"
    )
    assert code == 0, err
    (tmp_path / "u.csv").write_text("x,y,z\n" + "\n".join(",".join(f"{v * 1e3:.9f}" for v in r) for r in p[:3]))
    code, _, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", tmp_path / "u.csv", "--length-unit", "mm",
        "--out", tmp_path / "c2",
    )  # fmt: skip
    assert code == 0, err
    a = _csv(tmp_path / "c" / "commands.csv")
    b = _csv(tmp_path / "c2" / "commands.csv")
    np.testing.assert_allclose(
        [[float(x) for x in r[2:9]] for r in a[1:]], [[float(x) for x in r[2:9]] for r in b[1:]], atol=1e-8
    )


@pytest.mark.parametrize(
    "content,extra,pattern",
    [
        ("x,y,z\n0.1,0.2,0.3\n0.1,0.2\n", [], r"t\.csv: line 3: 2 cells, the header has 3 columns"),
        ("x,y,z\n0.1,abc,0.3\n", [], r"t\.csv: line 2: column 'y': 'abc' is not a number"),
        ("a,b,c\n0.1,0.2,0.3\n", [], r"t\.csv: no position columns; expected x,y,z"),
        ("x,y,z\n0.1,0.2,0.3\n", ["--position", "x,y,w"], r"t\.csv: no column 'w' for the position"),
        (
            "# units: length=mm\nx,y,z\n1,2,3\n",
            ["--length-unit", "m"],
            r"declares length unit 'mm' but 'm' was given \(--length-unit\)",
        ),
        ("x,y,z\n", [], r"t\.csv: no data rows after the header"),
        ("x,y,z\n0.1,0.2,0.3\n", ["--verify"], r"--verify needs --truth FILE"),
        ("x,y,z\n0.1,0.2,0.3\n", ["--tolerance-mm", "-1"], r"--tolerance-mm must be a finite positive number"),
    ],
)
def test_bad_input_exits_2_naming_the_file_row_and_column(calibrated, tmp_path, capsys, content, extra, pattern):
    d, _ = calibrated
    (tmp_path / "t.csv").write_text(content)
    code, _, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", tmp_path / "t.csv", "--out", tmp_path / "c", *extra
    )
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("compensating")]
    assert code == 2 and "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("robotcal: error: "), err
    import re

    assert re.search(pattern, lines[0]), lines[0]
    assert not (tmp_path / "c").exists()


def test_a_truth_of_another_chain_is_refused(calibrated, tmp_path, capsys):
    from robotcal import load_builtin, save_model

    d, p = calibrated
    t = _targets(tmp_path / "t.csv", p[:2])
    save_model(load_builtin("ur5e"), tmp_path / "ur5e.yaml")
    code, _, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", t, "--out", tmp_path / "c", "--verify",
        "--truth", tmp_path / "ur5e.yaml",
    )  # fmt: skip
    assert code == 2 and "Traceback" not in err
    assert "--truth model 'ur5e' has joints" in err and not (tmp_path / "c").exists()


def test_a_folder_that_is_no_result_is_refused(tmp_path, capsys):
    (tmp_path / "t.csv").write_text("x,y,z\n0.1,0.2,0.3\n")
    code, _, err = _run(
        capsys, "compensate", "--result", tmp_path, "--targets", tmp_path / "t.csv", "--out", tmp_path / "c"
    )
    assert code == 2 and "Traceback" not in err and "robotcal: error:" in err


def test_joint_columns_of_the_targets_file_are_the_starts(calibrated, tmp_path, capsys):
    """Joint columns choose each target's branch: the commands stay near them (the arm is redundant)."""
    d, p = calibrated
    truth = load_model(d / "truth.yaml")
    lim = truth.joint_limits
    q = np.random.default_rng(7).uniform(0.7 * lim[:, 0], 0.7 * lim[:, 1], (12, truth.n_joints))  # p's poses
    head = "x,y,z," + ",".join(truth.joint_names)
    rows = [",".join(f"{v:.12g}" for v in (*pk, *qk)) for pk, qk in zip(p, q)]
    (tmp_path / "t.csv").write_text(f"{head}\n" + "\n".join(rows) + "\n")
    code, _, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", tmp_path / "t.csv", "--out", tmp_path / "c"
    )
    assert code == 0, err
    commands = np.array([[float(x) for x in r[2:9]] for r in _csv(tmp_path / "c" / "commands.csv")[1:]])
    assert np.abs(commands - q).max() < 0.05  # the branch of the given joints, a few mrad of compensation away
    doc = json.loads((tmp_path / "c" / "result.json").read_text())
    assert doc["options"]["seed"] == "given" and doc["targets_file"]["columns"]["joints"] == list(truth.joint_names)
    rows[3] = ",".join(f"{v:.12g}" for v in (*p[3], *q[3][:3], 3.0, *q[3][4:]))  # elbow at 3 rad: beyond 150 deg
    (tmp_path / "t.csv").write_text(f"{head}\n" + "\n".join(rows) + "\n")
    code, _, err = _run(
        capsys, "compensate", "--result", d / "res", "--targets", tmp_path / "t.csv", "--out", tmp_path / "c2"
    )
    assert code == 2 and "Traceback" not in err and not (tmp_path / "c2").exists()
    assert "t.csv" in err and "row 5" in err and "'elbow'" in err, err
