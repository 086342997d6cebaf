"""Simulated plane contacts and ball-bar distances are read from the MuJoCo state, not from the commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.core import DataError
from robotcal.io import ServoSettings
from robotcal.kinematics import forward_kinematics
from robotcal.simulation import (
    SETUP_COMMENT,
    Simulator,
    bar_poses,
    contact_starts,
    plane_setup,
    simulate_distances,
    touch_planes,
)

NOMINAL = load_builtin("ur5e")


@pytest.fixture(scope="module")
def arm():
    rng = np.random.default_rng(3)
    truth = NOMINAL.with_parameters(NOMINAL.parameters + rng.normal(0, 1e-3, NOMINAL.parameters.size))
    lim = NOMINAL.sampling_limits
    cand = rng.uniform(lim[:, 0], lim[:, 1], (120, 6))
    return truth, cand, Simulator(truth, servo=ServoSettings(gravity_compensation=True))


def test_touches_land_on_the_true_planes_from_the_state(arm):
    truth, cand, sim = arm
    planes = plane_setup(NOMINAL, cand, 3, seed=1)
    normals = np.array([p.normal for p in planes])
    assert np.all(np.abs(normals @ normals.T - np.eye(3)) < 1e-12)  # three perpendicular planes
    starts, which = contact_starts(NOMINAL, cand, planes, 3)
    contacts, info = touch_planes(sim, NOMINAL, planes, starts, which)
    assert contacts.names == ("1", "2", "3") and np.bincount(contacts.plane).tolist() == [3, 3, 3]
    n, d = normals[which], np.array([p.offset for p in planes])[which]
    # the recorded joint readings put the as-built tool point on its plane ...
    on_truth = np.einsum("ij,ij->i", forward_kinematics(truth, contacts.q)[:, :3, 3], n) - d
    assert np.abs(on_truth).max() < 1e-11 and info["max_distance_m"] <= 1e-12
    # ... which the nominal commands missed by the as-built error: the corrections came from the state
    missed = np.einsum("ij,ij->i", forward_kinematics(truth, starts)[:, :3, 3], n) - d
    assert np.abs(missed).max() > 1e-4
    assert "planes" not in contacts.meta and "normal" not in json.dumps(contacts.meta)  # no truth in the data


def test_ball_bar_distances_are_between_settled_tool_sites(arm):
    truth, cand, sim = arm
    poses, pairs = bar_poses(NOMINAL, cand[:40], 4, 0.3)
    nominal_p = forward_kinematics(NOMINAL, poses)[:, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(nominal_p[0::2] - nominal_p[1::2], axis=1), 0.3, atol=1e-9)
    dd = simulate_distances(sim, poses, pairs)
    p = forward_kinematics(truth, dd.q)[:, :3, 3]  # the settled readings of the as-built arm
    np.testing.assert_allclose(dd.length, np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1), atol=1e-12)
    assert np.abs(dd.length - 0.3).max() > 1e-4  # the as-built arm is not the nominal one
    noisy = simulate_distances(sim, poses, pairs, noise=1e-5, seed=5)
    assert 0 < np.abs(noisy.length - dd.length).max() < 1e-4
    again = simulate_distances(sim, poses, pairs, noise=1e-5, seed=5)
    assert again.length.tobytes() == noisy.length.tobytes()  # seeded: the same bytes


def test_bar_poses_refuses_a_bad_length():
    with pytest.raises(DataError, match="length= must be a positive bar length"):
        bar_poses(NOMINAL, np.zeros((4, 6)), 2, -1.0)


@pytest.mark.parametrize(
    "args,message",
    [
        (["--kind", "plane,ball"], "--kind must list some of point, plane, distance once each, got 'plane,ball'"),
        (["--kind", "plane", "--random", "5"], "--random applies to --kind point (the tool positions), not to plane"),
        (["--kind", "plane", "--contacts", "2"], "--contacts must be at least 3 (contacts per plane), got 2"),
        (["--kind", "distance", "--bar-length", "0"], "--bar-length must be a finite positive number (m), got 0"),
        (["--kind", "distance", "--pairs", "0"], "--pairs must be a positive count, got 0"),
    ],
)
def test_bad_kind_options_exit_2(tmp_path, capsys, args, message):
    code = main(["simulate", "--model", "ur5e", "--out", str(tmp_path / "m.csv"), *args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err == f"robotcal: error: {message}"
    assert not (tmp_path / "m.csv").exists()


def test_simulate_writes_the_set_up_into_the_truth_file(tmp_path, capsys):
    out, truth = tmp_path / "p.csv", tmp_path / "truth.yaml"
    argv = ["simulate", "--model", "ur5e", "--errors", "1,1", "--kind", "plane", "--contacts", "3"]
    argv += ["--gravity-compensation", "on", "--out", str(out), "--truth", str(truth)]
    assert main(argv) == 0
    assert "Wrote 9 plane contacts of ur5e to" in capsys.readouterr().out
    head = truth.read_text().splitlines()[0]
    assert head.startswith(SETUP_COMMENT)
    setup = json.loads(head[len(SETUP_COMMENT) :])
    assert [p["name"] for p in setup["planes"]] == ["1", "2", "3"] and setup["touch"]["max_distance_m"] <= 1e-12
    text = out.read_text().splitlines()
    assert text[1] == ",".join(NOMINAL.joint_names) + ",plane" and len(text) == 11
    # the truth file is still a robot description that --model reads
    from robotcal.io import load_robot

    assert load_robot(str(truth)).n_joints == 6
