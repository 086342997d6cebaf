"""Found trying the new measurement types as a user: the error a mistake causes is the one named."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import robotcal
from robotcal import calibrate, load_builtin
from robotcal.apps.cli import main
from robotcal.core import IdentifiabilityError, ModelError
from robotcal.design import candidate_poses
from robotcal.io import load_as_built, read_csv, write_native
from robotcal.measure import DistanceData, PlaneContacts
from robotcal.report import render_report
from robotcal.report._html import _read_counts
from robotcal.simulation import contact_starts, plane_setup
from robotcal.workflow import read_bundle, write_bundle

UR5E = load_builtin("ur5e")
DIST_HEAD = f"pose,{','.join(UR5E.joint_names)},pose_a,pose_b,distance"


def _q(k: int) -> str:
    return ",".join(f"{0.1 * k + 0.01 * j:.3f}" for j in range(6))


def _poses(n: int) -> list[str]:
    return [DIST_HEAD] + [f"{k},{_q(k)},,," for k in range(1, n + 1)]


@pytest.mark.parametrize(
    "last,message",
    [  # the mistake in the last row leaves pose 3 named by no distance: the mistake is the error
        (",,,,,,,2,9,0.3", "row 6: column 'pose_b': pose 9 does not exist"),
        (",,,,,,,2,3,", "row 6: column 'pose_a' holds a value, but column 'distance' is empty"),
        (",,,,,,,3,3,0.3", "row 6: column 'pose_b': pose 3 is joined to itself"),
    ],
)
def test_a_bad_distance_row_is_named_before_the_pose_it_leaves_alone(tmp_path, capsys, last, message):
    f = tmp_path / "bar.csv"
    f.write_text("\n".join(_poses(3) + [",,,,,,,1,2,0.3", last]) + "\n")
    code = main(["identify", "--model", "ur5e", "--data", str(f), "--params", "all", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith(f"robotcal: error: {f}: {message}"), err
    data, report = read_csv(f, UR5E, drop_invalid=True)  # dropping the bad row drops the pose it named
    assert isinstance(data, DistanceData) and len(data) == 1 and len(data.q) == 2
    assert [d["row"] for d in report.dropped] == [4, 6]
    assert "column 'pose': pose 3 is named by" in report.dropped[0]["reason"]


def test_an_as_built_gain_the_joint_cannot_take_names_the_file(tmp_path, capsys):
    text = (tmp_path / "x.yaml").write_text
    text(
        "name: two\njoints:\n- {theta: 0, d: 0, a: 0.3, alpha: 0, limits: [-3, 3]}\n- {theta: 0, d: 0, a: 0.2, alpha: 0, limits: [-3, 3]}\nas_built: {gain2: -1.0}\n"
    )
    f = tmp_path / "x.yaml"
    with pytest.raises(
        ModelError, match="^" + re.escape(f"{f}: as_built:") + r" joint 'joint2': encoder gain -1.0 must be"
    ):
        load_as_built(f)
    code = main(["simulate", "--model", str(f), "--as-built", "--random", "3", "--out", str(tmp_path / "m.npz")])
    assert code == 2 and capsys.readouterr().err.startswith(f"robotcal: error: {f}: as_built: ")


def test_simulate_says_what_a_mixed_file_holds(tmp_path, capsys):
    argv = ["simulate", "--model", "ur5e", "--kind", "point,distance", "--random", "4", "--pairs", "3"]
    assert main([*argv, "--gravity-compensation", "on", "--out", str(tmp_path / "m.csv")]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "Wrote 4 poses and 3 distances of ur5e (position) to" in out, out


def _sets(design, truth):
    """Points at 12 poses and ball-bar distances between 10 others, of ``truth``, noise-free."""
    lim = design.sampling_limits
    q = np.random.default_rng(5).uniform(lim[:, 0], lim[:, 1], (22, design.n_joints))
    p = robotcal.forward_kinematics(truth, q)[:, :3, 3]
    pairs = np.array([(i, (i + k) % 10) for i in range(10) for k in (1, 3)])
    d = np.linalg.norm(p[12:][pairs[:, 0]] - p[12:][pairs[:, 1]], axis=1)
    return robotcal.Measurements(q[:12], p[:12]), DistanceData(q[12:], pairs, d)


@pytest.mark.slow
def test_the_report_shows_every_block_by_its_own_error(tmp_path):
    truth = UR5E.with_parameters({"d2": UR5E.parameters[UR5E.parameter_index("d2")] + 1e-3})
    points, bar = _sets(UR5E, truth)
    pages = {}
    for name, data in (("bar", bar), ("mixed", [points, bar])):
        write_bundle(calibrate(UR5E, data, "d*,tool", holdout=0.25, seed=0), tmp_path / name)
        pages[name] = render_report(read_bundle(tmp_path / name))
    bar_page, mixed = pages["bar"], pages["mixed"]
    assert "<h2>Accuracy on held-out pairs (holdout, 5 pairs)</h2>" in bar_page
    assert "distance error [mm]" in bar_page and "position error [mm]" not in bar_page
    assert "Device frame" not in bar_page  # distances register no device
    assert _read_counts({"used": 60, "blocks": {"points": 25, "distances": 20}}) == "25 points, 20 distances"
    assert "<h2>Accuracy on held-out data (holdout, 3 poses, 5 pairs)</h2>" in mixed
    assert "position error [mm]" in mixed and "distance error [mm]" in mixed and "Device frame" in mixed


def test_plane_contacts_that_let_the_arm_shrink_are_refused():
    """Plane contacts fix no scale: with every length free but d1 (a base translation), a zero-size arm fits."""
    errors = {"a2": 1e-3, "d4": 1e-3, "a3": -1e-3, "theta2": 1e-3}
    truth = UR5E.with_parameters({k: UR5E.parameters[UR5E.parameter_index(k)] + v for k, v in errors.items()})
    cand = candidate_poses(UR5E, 300, seed=4)
    q, which = contact_starts(truth, cand, plane_setup(truth, cand, 3, seed=4), 20)  # on the planes, for truth
    contacts = PlaneContacts(q, which, ("1", "2", "3"))
    with pytest.raises(IdentifiabilityError, match=r"the fitted arm shrank: its contact points spread .* mm about"):
        robotcal.identify(UR5E, contacts, "all", prior="off")
    res = robotcal.identify(UR5E, contacts, "dh,tool,-d6,-a2")  # a length across the arm held: no collapse
    assert res.converged and res.blocks[0].rms < 1e-9
    # with the stated prior the scale the contacts leave free stays the nominal one: the arm does not shrink
    res = robotcal.identify(UR5E, contacts, "all")
    assert res.converged and res.blocks[0].rms < 1e-9
    a2 = res.parameters[UR5E.parameter_index("a2")]
    assert abs(a2 / UR5E.parameters[UR5E.parameter_index("a2")] - 1) < 0.01


@pytest.mark.slow
def test_validating_a_distance_calibration_on_points_says_the_base_frame_is_unknown(tmp_path, capsys):
    truth = UR5E.with_parameters({"d2": UR5E.parameters[UR5E.parameter_index("d2")] + 1e-3})
    points, bar = _sets(UR5E, truth)
    write_bundle(calibrate(UR5E, bar, "d*,tool", holdout=0.25, seed=0), tmp_path / "bar")
    write_bundle(calibrate(UR5E, points, "d*,tool", holdout=0.25, seed=0), tmp_path / "pts")
    write_native(tmp_path / "p.npz", points, UR5E)
    said = "the calibration fitted ball-bar distances only, which see no external frame"
    for name, warned in (("bar", True), ("pts", False)):
        main(["validate", "--result", str(tmp_path / name), "--data", str(tmp_path / "p.npz"), "--json"])
        v = json.loads(capsys.readouterr().out)
        assert any(w.startswith(said) for w in v["warnings"]) == warned, v["warnings"]


def test_validating_a_distance_calibration_registers_the_device_frame_on_the_points():
    """Distances see no device frame: points from a tracker 2 m away are compared after registering it."""
    from robotcal.workflow import validation_blocks

    truth = UR5E.with_parameters({"d2": UR5E.parameters[UR5E.parameter_index("d2")] + 1e-3, "a3": -8e-4})
    device = truth.with_parameters({"base_x": 2.0, "base_y": -0.5, "base_z": 0.3, "base_rz": 0.7})  # the tracker's view
    lim = UR5E.sampling_limits
    q = np.random.default_rng(6).uniform(lim[:, 0], lim[:, 1], (80, UR5E.n_joints))
    p = robotcal.forward_kinematics(truth, q)[:, :3, 3]
    pairs = np.array([(i, (i + k) % 60) for i in range(60) for k in (1, 7, 19)])
    bar = DistanceData(q[:60], pairs, np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1))
    res = robotcal.identify(UR5E, bar, "d2,a3")
    calibrated = res.calibrated_model(UR5E)
    seen = robotcal.Measurements(q[60:], robotcal.forward_kinematics(device, q[60:])[:, :3, 3])
    raw = validation_blocks(UR5E, calibrated, seen)[0]
    registered = validation_blocks(UR5E, calibrated, seen, register_frame=True)[0]
    assert raw["after_mm"]["rms"] > 1000  # the nominal base is 2 m from where the tracker sees it
    assert registered["after_mm"]["rms"] < 1e-6 < registered["before_mm"]["rms"]  # the arm itself is exact


def test_a_small_cluster_of_validation_points_is_said_to_prove_little(tmp_path):
    """Registered on points within a millimetre, a frame absorbs the errors: the figures would mislead."""
    from robotcal.workflow import validate

    truth = UR5E.with_parameters({"d2": UR5E.parameters[UR5E.parameter_index("d2")] + 1e-3})
    points, bar = _sets(UR5E, truth)
    write_bundle(calibrate(UR5E, bar, "d*,tool", holdout=0.25, seed=0, register_frames=False), tmp_path / "bar")
    bundle = read_bundle(tmp_path / "bar")
    q = points.q[:1] + np.random.default_rng(0).uniform(-0.02, 0.02, (12, 6)) * [0, 0, 0, 1, 1, 1]
    # only the wrist moves, a little: the tool points lie within a few millimetres
    cluster = robotcal.Measurements(q, robotcal.forward_kinematics(truth, q)[:, :3, 3])
    said = "validation points spread only"
    assert any(said in w for w in validate(bundle, cluster)["warnings"])
    assert not any(said in w for w in validate(bundle, points)["warnings"])
    # the result folder takes the distances it was calibrated from (they draw no trajectory)
    c = calibrate(UR5E, bar, "d*,tool", holdout=0.25, seed=0)
    write_bundle(c, tmp_path / "again", bar)
    assert (tmp_path / "again" / "result.json").is_file()


def test_an_outlying_distance_is_named_by_its_row_of_the_data():
    """The fit numbers its own rows; the result names the data's (a held-out split in between)."""
    lim = UR5E.sampling_limits
    q = np.random.default_rng(7).uniform(lim[:, 0], lim[:, 1], (40, UR5E.n_joints))
    p = robotcal.forward_kinematics(UR5E, q)[:, :3, 3]
    pairs = np.array([(i, (i + k) % 40) for i in range(40) for k in (1, 9)])
    length = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
    length = length + np.random.default_rng(8).normal(0, 1e-5, len(length))
    clean = calibrate(UR5E, DistanceData(q, pairs, length), "d*", holdout=0.25, seed=0)
    bad = clean.poses.used[5]
    assert bad not in clean.poses.held_out and clean.poses.used.index(bad) == 5
    length[bad] += 5e-3  # one bar reading 5 mm off
    c = calibrate(UR5E, DistanceData(q, pairs, length), "d*", holdout=0.25, seed=0, loss="cauchy")
    assert c.poses.used == clean.poses.used and c.poses.outliers == (bad,)
    assert f"1 row(s) flagged as outliers: rows [{bad}] of the data" in " ".join(c.warnings)


def test_a_few_validation_points_are_said_to_prove_little(tmp_path):
    from robotcal.workflow import validate

    truth = UR5E.with_parameters({"d2": UR5E.parameters[UR5E.parameter_index("d2")] + 1e-3})
    points, bar = _sets(UR5E, truth)
    write_bundle(calibrate(UR5E, bar, "d*,tool", holdout=0.25, seed=0), tmp_path / "bar")
    said = validate(read_bundle(tmp_path / "bar"), points.subset(np.arange(4)))["warnings"]
    assert any(w.startswith("only 4 validation poses for a device frame of 6 parameters: 6 of their 12") for w in said)
