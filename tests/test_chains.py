"""The chain a robot file implies, missing textures, invalid inertias on kinematic commands (issue 14, point 9).

The descriptions are synthetic, under tests/models/chains: each exercises one rule, and each
test checks the chain found by its joints and by the tool point at the zero pose, worked out by
hand from the file's origins.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robotcal.apps.cli import main
from robotcal.core import ModelError, RobotcalNote, RobotcalWarning
from robotcal.io import load_robot, read_native
from robotcal.kinematics import forward_kinematics

MODELS = Path(__file__).parent / "models" / "chains"


def _matrix(six) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = six
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _zero_pose(model) -> np.ndarray:
    return forward_kinematics(model, np.zeros((1, model.n_joints)))[0]


def _note(path, **kw):
    """The model of ``path`` and the one note that says which chain was chosen."""
    with pytest.warns(RobotcalWarning) as rec:
        model = load_robot(path, **kw)
    notes = [str(w.message) for w in rec if issubclass(w.category, RobotcalNote)]
    assert len(notes) == 1, notes
    return model, notes[0], [str(w.message) for w in rec if not issubclass(w.category, RobotcalNote)]


def test_ros_industrial_base_link_to_tool0():
    model, note, _ = _note(MODELS / "rosi_tool0.urdf")
    assert "chain base_link -> tool0 (6 moving joints): the ROS-Industrial base_link -> tool0 convention" in note
    assert model.joint_names == tuple(f"joint_{k}" for k in range(1, 7))
    T = _zero_pose(model)  # in base_link's frame: the world joint's 0.5 m is not in the chain
    np.testing.assert_allclose(T[:3, 3], [0.1 + 0.5 + 0.1 + 0.08 + 0.02, 0.0, 0.4 + 0.2 + 0.6 + 0.1], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)  # tool0: pitch pi/2
    from_world = load_robot(MODELS / "rosi_tool0.urdf", base_link="world")  # a base asked for is kept
    np.testing.assert_allclose(_zero_pose(from_world)[:3, 3], T[:3, 3] + [0.5, 0, 0], atol=1e-12)


def test_a_wrist_named_like_a_jaw_stays_and_the_gripper_beside_it_is_left_out():
    model, note, _ = _note(MODELS / "jaw_wrist_gripper.urdf")
    # the wrist joint named like a gripper jaw is the arm's sixth joint; the two fingers (one a mimic) are not
    assert model.joint_names[-1] == "jaw_wrist_joint" and model.n_joints == 6 and len(model.joints) == 6
    assert "side branch(es) at 'finger_left', 'finger_right' left out" in note
    assert "chain base -> tcp (6 moving joints)" in note and "named like a gripper's" in note  # informed, not dropped
    np.testing.assert_allclose(_zero_pose(model)[:3, 3], [0.1 + 0.5 + 0.1 + 0.08 + 0.05 + 0.12, 0, 1.3], atol=1e-12)


def test_mjcf_only_site_side_branch_and_missing_texture():
    model, note, warned = _note(MODELS / "site_arm.xml")
    assert model.joint_names == ("j1", "j2", "j3", "j4", "j5", "j6")  # the head's joint is a side branch
    assert "side branch(es) at 'head' left out" in note and "its only site 'attachment_site' is the tool frame" in note
    assert len(warned) == 1 and "1 texture file(s) not found ('missing_skin.png'); skipped" in warned[0]
    T = _zero_pose(model)
    np.testing.assert_allclose(T[:3, 3], [0.1 + 0.4 + 0.1 + 0.08 + 0.03 + 0.01, 0, 0.1 + 0.3 + 0.2 + 0.5], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-9)  # the site's frame


def test_of_two_arms_the_only_site_bearing_one_is_taken_and_two_are_a_real_choice(tmp_path, capsys):
    model, note, _ = _note(MODELS / "dual_arm.xml")
    assert model.joint_names == ("right_j1", "right_j2", "right_j3")
    assert "of the 2 branches at 'torso', only the one to 'right_hand' has a site" in note
    np.testing.assert_allclose(_zero_pose(model)[:3, 3], [0.35, -0.25, 0.8 + 0.2 + 0.2 + 0.4], atol=1e-12)
    both = tmp_path / "both.xml"
    both.write_text(
        (MODELS / "dual_arm.xml")
        .read_text()
        .replace('<body name="left_hand" pos="0.3 0 0">', '<body name="left_hand" pos="0.3 0 0"><site name="lt"/>')
    )
    with pytest.raises(ModelError, match=r"2 branches of 3, 3 moving joints leave 'torso', ending in 'left_hand', "):
        load_robot(both)
    assert main(["poses", "--model", str(both), "--count", "5", "--out", str(tmp_path / "p.csv")]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "'left_hand', 'right_hand'; pass --tip-link (the tip body) or --tip-site to choose the chain" in err


@pytest.mark.slow
def test_warnings_on_the_command_line_use_its_option_names(tmp_path, capsys):
    out = tmp_path / "p.csv"
    args = [
        "poses",
        "--model",
        str(MODELS / "site_arm.xml"),
        "--tip-link",
        "flange",
        "--count",
        "30",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "the body has site(s) attachment_site: pass --tip-site to measure at one" in err
    assert "tip_site=" not in err and "texture file(s) not found" in err


@pytest.mark.study  # the README's whole pipeline again, on another file: make test-studies
def test_readme_file_workflow_on_a_urdf_with_an_invalid_inertia(tmp_path, capsys, monkeypatch):
    """The whole workflow runs without --repair-inertia: the kinematic commands leave the inertia out, and
    simulate makes it consistent, each with a warning naming the link (issue 14)."""
    monkeypatch.chdir(tmp_path)
    urdf = str(MODELS / "bad_inertia.urdf")
    dev = ["--device-frame", "3,0,1,0,0,180"]
    assert main(["poses", "--model", urdf, "--count", "40", "--marker", "0,0,0.1", "--out", "poses.csv"]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "warning:" in err and "link 'link_3': physically invalid inertial" in err and "0.002 + 0.004 < 0.008" in err
    assert (
        "left out, as the kinematics do not use it (a simulation makes it consistent, as --repair-inertia does)" in err
    )
    sim = ["simulate", "--model", urdf, "--errors", "1,1", "--poses", "poses.csv", "--noise-mm", "0.05", *dev]
    sim += ["--marker", "0,0,0.1", "--out", "meas.npz", "--truth", "truth.yaml"]
    assert main(sim) == 0  # the simulator needs the inertias: made consistent, saying what changed
    err = " ".join(capsys.readouterr().err.split())
    assert "warning:" in err and "link 'link_3': physically invalid inertial" in err and "Traceback" not in err
    assert "made consistent: principal moments 0.002, 0.004, 0.008 -> 0.003004, 0.005004, 0.008 kg m^2" in err
    truth = load_robot(tmp_path / "truth.yaml")  # the simulated robot, read strictly: its inertias are consistent
    moments = [np.linalg.eigvalsh(_matrix(j.inertial.inertia)) for j in truth.joints if j.inertial is not None]
    assert any(np.allclose(m, [0.003004, 0.005004, 0.008], rtol=1e-9, atol=0) for m in moments)
    first = read_native(tmp_path / "meas.npz")[0]
    assert main([*sim, "--repair-inertia"]) == 0  # still accepted, and the default: the same measurement
    capsys.readouterr()
    again = read_native(tmp_path / "meas.npz")[0]
    assert np.array_equal(first.q, again.q) and np.array_equal(first.position, again.position)
    assert main(["identify", "--model", urdf, "--data", "meas.npz", "--out", "res"]) in (0, 1)
    err = " ".join(capsys.readouterr().err.split())
    assert "link 'link_3': physically invalid inertial" in err and "repair_inertia" not in err
    import json

    res = json.loads((tmp_path / "res" / "result.json").read_text())  # the chain and the inertia left out, stated
    assert res["model_description"] == "URDF bad_inertia.urdf, chain base_link -> tool0"
    assert "ROS-Industrial" in res["warnings"][0] and "link 'link_3'" in res["warnings"][1]
    assert res["warnings"][:2] == res["model_warnings"] and "--repair-inertia" in res["warnings"][1]
    other = ["simulate", "--model", "truth.yaml", "--random", "30", "--seed", "1", "--noise-mm", "0.05", *dev]
    assert main([*other, "--out", "other.csv", "--length-unit", "mm", "--angle-unit", "deg"]) == 0
    capsys.readouterr()
    assert (
        main(["validate", "--result", "res", "--data", "other.csv", "--length-unit", "mm", "--angle-unit", "deg"]) == 0
    )
    v = json.loads((tmp_path / "res" / "validation.json").read_text())
    assert v["count"] == 30 and v["after_mm"]["rms"] < 0.5 < v["before_mm"]["rms"]  # the calibration's gain, in mm
