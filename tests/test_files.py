"""Measurement files, the file-based command line and calibration from a device anywhere."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

from conftest import calibration_space, measure, perturbed
from robotcal import forward_kinematics, load_builtin, load_model
from robotcal.apps.cli import main
from robotcal.core import DataError, axis_angle_matrix
from robotcal.design import candidate_poses
from robotcal.io import read_csv, read_native, read_urdf, write_csv
from robotcal.workflow import calibrate

MODEL = "kuka-iiwa14"


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    assert (
        main(
            [
                "simulate",
                "--model",
                MODEL,
                "--errors",
                "1,1",
                "--random",
                "60",
                "--seed",
                "4",
                "--out",
                str(d / "m.npz"),
                "--truth",
                str(d / "truth.yaml"),
                "--quiet",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "identify",
                "--model",
                MODEL,
                "--data",
                str(d / "m.npz"),
                "--params",
                "all",
                "--out",
                str(d / "res"),
                "--quiet",
            ]
        )
        == 0
    )
    return d


@pytest.mark.slow
def test_simulate_identify_recovers_the_as_built_arm(simulated):
    d = simulated
    truth = load_model(d / "truth.yaml")
    s = json.loads((d / "res" / "result.json").read_text())
    assert s["status"] == "converged" and s["holdout"]["method"] == "holdout" and s["holdout"]["count"] == 15
    assert s["holdout"]["after_mm"]["max"] < 1e-6  # noise-free: the truth, to ~1e-9 m
    assert s["holdout"]["before_mm"]["rms"] > 1.0  # frames alone leave millimetres
    q = candidate_poses(truth, 300, seed=9)
    ref = forward_kinematics(truth, q)[:, :3, 3]
    cal = load_model(d / "res" / "calibrated.yaml")
    assert np.abs(forward_kinematics(cal, q)[:, :3, 3] - ref).max() < 1e-9
    urdf = read_urdf(d / "res" / "calibrated.urdf", tip_link="tool")
    assert np.abs(forward_kinematics(urdf, q)[:, :3, 3] - ref).max() < 1e-9
    from robotcal.io import read_mjcf

    mj = read_mjcf(d / "res" / "calibrated.xml", tip_site="tool")
    assert np.abs(forward_kinematics(mj, q)[:, :3, 3] - ref).max() < 1e-9
    for key in (
        "status",
        "message",
        "parameters",
        "unidentifiable",
        "identifiability",
        "holdout",
        "iterations",
        "poses",
    ):
        assert key in s
    assert {"rank", "condition_number", "observability"} <= set(s["identifiability"])
    assert set(s["identifiability"]["observability"]) == {"O1", "O2", "O3", "O4", "O5"}
    for side in ("before_mm", "after_mm"):
        assert set(s["holdout"][side]) >= {"mean", "rms", "std", "max", "p95", "count"}
    assert {"used", "held_out", "dropped", "outliers"} <= set(s["poses"])
    assert {"name", "unit", "nominal", "identified", "std"} <= set(s["parameters"][0])


@pytest.mark.slow
def test_validate_against_another_file(simulated, capsys, tmp_path):
    d = simulated
    assert (
        main(
            [
                "simulate",
                "--model",
                str(d / "truth.yaml"),
                "--random",
                "30",
                "--seed",
                "11",
                "--out",
                str(tmp_path / "v.csv"),
                "--length-unit",
                "mm",
                "--angle-unit",
                "deg",
                "--quiet",
            ]
        )
        == 0
    )
    code, out, _ = _run(
        capsys, "validate", "--result", d / "res", "--data", tmp_path / "v.csv", "--out", tmp_path, "--json"
    )
    assert code == 0
    v = json.loads((tmp_path / "validation.json").read_text())
    assert v == json.loads(out)
    assert v["count"] == 30 and v["after_mm"]["max"] < 1e-6 < 1.0 < v["before_mm"]["rms"]
    # the library gives the same figures to a Python user
    from robotcal import read_bundle, read_measurements, validate

    bundle = read_bundle(d / "res")
    lib = validate(bundle, read_measurements(tmp_path / "v.csv", bundle.calibrated)[0])
    assert lib["worse_than_before"] == v["worse_than_before"] and lib["warnings"] == v["warnings"]
    assert {k: x for k, x in lib["blocks"][0].items() if k != "kind"} == {
        k: v[k] for k in lib["blocks"][0] if k != "kind"
    }


def test_same_data_in_mm_and_degrees_with_renamed_columns(tmp_path, capsys):
    model = load_builtin("ur5e")
    truth = perturbed(model, np.random.default_rng(2))
    data = measure(truth, candidate_poses(model, 50, seed=3), 5e-5, 1)
    write_csv(tmp_path / "si.csv", data, model)
    names = {"joints": [f"axis{i}" for i in range(1, 7)], "position": ["X_mm", "Y_mm", "Z_mm"]}
    write_csv(tmp_path / "mm.csv", data, model, length_unit="mm", angle_unit="deg", columns=names)
    assert (tmp_path / "mm.csv").read_text().startswith("# units: length=mm angle=deg")
    common = ["identify", "--model", "ur5e", "--params", "all", "--quiet"]
    assert main(common + ["--data", str(tmp_path / "si.csv"), "--out", str(tmp_path / "a")]) == 0
    assert (
        main(
            common
            + [
                "--data",
                str(tmp_path / "mm.csv"),
                "--joints",
                ",".join(names["joints"]),
                "--position",
                ",".join(names["position"]),
                "--out",
                str(tmp_path / "b"),
            ]
        )
        == 0
    )
    a = json.loads((tmp_path / "a" / "result.json").read_text())
    b = json.loads((tmp_path / "b" / "result.json").read_text())
    assert [p["name"] for p in a["parameters"]] == [p["name"] for p in b["parameters"]]
    np.testing.assert_allclose(
        [p["identified"] for p in a["parameters"]], [p["identified"] for p in b["parameters"]], rtol=0, atol=1e-9
    )
    assert b["read"]["units"] == {"length": "mm", "angle": "deg"}


def test_device_anywhere_and_unknown_marker(tmp_path):
    """A device rotated 180 degrees about an arbitrary axis, 3 m away, marker 0.1 m off the flange."""
    model = load_builtin(MODEL)
    truth = perturbed(model, np.random.default_rng(5))
    q = candidate_poses(model, 60, seed=6)
    D = np.eye(4)
    D[:3, :3] = axis_angle_matrix([0.3, -0.5, 0.8], np.pi)
    D[:3, 3] = 3.0 * np.array([0.6, 0.0, 0.8])
    tool = np.array(truth.tool)
    tool[:3, 3] += tool[:3, :3] @ np.array([0.06, -0.05, 0.0632])  # |offset| = 0.1 m
    seen = replace(truth, base=D @ truth.base, tool=tool)
    in_base = calibrate(model, measure(replace(truth, tool=tool), q), "all", holdout=0.2, seed=1)
    in_device = calibrate(model, measure(seen, q), "all", holdout=0.2, seed=1)
    for c in (in_base, in_device):
        assert c.result.converged and c.holdout.comparison.after.max < 1e-6
    held = candidate_poses(model, 200, seed=7)
    # the arm's kinematics, seen from its own base, are the same whatever the device frame
    rel = lambda m: np.linalg.inv(m.base) @ forward_kinematics(m, held)  # noqa: E731
    assert np.abs(rel(in_base.calibrated) - rel(in_device.calibrated)).max() < 1e-9
    assert (
        np.abs(
            forward_kinematics(in_device.calibrated, held)[:, :3, 3] - forward_kinematics(seen, held)[:, :3, 3]
        ).max()
        < 1e-9
    )


@pytest.mark.slow
def test_auto_parameters_stop_before_overfitting(tmp_path):
    """26 noisy poses: cross-validation picks fewer than all parameters and reports its curve."""
    model = load_builtin(MODEL)
    truth = perturbed(model, np.random.default_rng(8), length=3e-4, angle=3e-4)
    c = calibrate(model, measure(truth, candidate_poses(model, 35, seed=9), 3e-4, 2), "auto", holdout=0.25, seed=0)
    curve = c.cv_curve
    assert len(curve) >= 3 and sum(r["chosen"] for r in curve) == 1
    chosen = next(r for r in curve if r["chosen"])
    best = min(curve, key=lambda r: r["cv_rms_mm"])
    # the smallest set that the best beats by no more than 2 standard errors of the paired difference
    assert chosen["count"] <= best["count"] and chosen["excess_mse_mm2"] <= 2 * chosen["excess_se_mm2"]
    assert all(r["excess_mse_mm2"] > 2 * r["excess_se_mm2"] for r in curve if r["count"] < chosen["count"])
    assert curve[0]["parameters"] == [
        n
        for n in calibration_space(model).names
        if n.startswith(("base_", "tool_"))
        and n in ("base_x", "base_y", "base_z", "base_rx", "base_ry", "base_rz", "tool_x", "tool_y", "tool_z")
    ]


@pytest.mark.slow
def test_folds_cross_validate_every_pose(tmp_path):
    model = load_builtin(MODEL)
    truth = perturbed(model, np.random.default_rng(3))
    c = calibrate(model, measure(truth, candidate_poses(model, 50, seed=2), 5e-5, 1), "dh,base,tool", folds=5, seed=0)
    assert c.holdout.method == "5-fold cross-validation" and c.holdout.count == 50
    assert c.holdout.comparison.after.rms < 0.2 < 1.0 < c.holdout.comparison.before.rms


# ----------------------------------------------------------------------------- malformed input

HEADER = "iiwa_joint_1,iiwa_joint_2,iiwa_joint_3,iiwa_joint_4,iiwa_joint_5,iiwa_joint_6,iiwa_joint_7,x,y,z"
GOOD = [
    "0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.5,0.1,0.9",
    "0.2,0.1,0.3,0.4,0.5,0.6,0.7,0.5,0.2,0.8",
    "0.3,0.2,0.1,0.4,0.5,0.6,0.7,0.4,0.1,0.9",
    "-0.3,0.2,0.1,-0.4,0.5,0.6,0.7,0.3,0.1,1.0",
]
BAD_CASES = [
    ("nan", GOOD + ["0.1,0.2,nan,0.4,0.5,0.6,0.7,0.5,0.1,0.9"], r"row 6: column 'iiwa_joint_3': 'nan' is not finite"),
    ("inf", GOOD + ["0.1,0.2,0.3,0.4,0.5,0.6,0.7,inf,0.1,0.9"], r"row 6: column 'x': 'inf' is not finite"),
    ("text", GOOD + ["0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.5,abc,0.9"], r"row 6: column 'y': 'abc' is not a number"),
    ("short", GOOD + ["0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.5,0.1"], r"row 6: 9 cells, the header has 10 columns"),
    (
        "limits",
        GOOD + ["0.1,2.5,0.3,0.4,0.5,0.6,0.7,0.5,0.1,0.9"],
        r"row 6: column 'iiwa_joint_2': 2.5 rad is outside the joint limits",
    ),
    ("duplicate", GOOD + [GOOD[1]], r"row 6: the joint values repeat row 3"),
    (
        "mm",
        [g.rsplit(",", 3)[0] + ",500,100,900" for g in GOOD],
        r"positions reach 900 m .* look like millimetres: declare the unit with --length-unit mm",
    ),
    (
        "deg",
        ["10,20,30,40,50,60,70,0.5,0.1,0.9"],
        r"row 2: column 'iiwa_joint_1': 10 rad is outside the joint limits .* look like degrees: declare --angle-unit deg",
    ),
    ("empty-body", [], r"no data rows after the header"),
    ("missing-column", None, r"no joint columns; expected"),
    ("too-few", GOOD[:2], r"fewer than|at least|equations"),
]


@pytest.mark.parametrize("case,rows,pattern", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_malformed_csv_exits_2_naming_file_row_column(tmp_path, capsys, case, rows, pattern):
    p = tmp_path / f"{case}.csv"
    if rows is None:
        p.write_text("a,b,c,x,y,z\n1,2,3,4,5,6\n")
    else:
        p.write_text("\n".join([HEADER] + rows) + "\n")
    code, _, err = _run(
        capsys,
        "identify",
        "--model",
        MODEL,
        "--data",
        p,
        "--params",
        "joint_offsets",
        "--holdout",
        "0",
        "--out",
        tmp_path / "out",
    )
    assert code == 2, err
    line = [l for l in err.splitlines() if l.strip()]
    assert len(line) == 1 and line[0].startswith("robotcal: error: ") and "Traceback" not in err
    assert str(p) in line[0] and re.search(pattern, line[0]), line[0]
    assert not (tmp_path / "out" / "result.json").exists()


def test_empty_file_and_bad_units(tmp_path, capsys):
    model = load_builtin(MODEL)
    (tmp_path / "e.csv").write_text("")
    with pytest.raises(DataError, match=r"e\.csv: the file is empty"):
        read_csv(tmp_path / "e.csv", model)
    (tmp_path / "u.csv").write_text("# units: length=inch\n" + HEADER + "\n" + GOOD[0] + "\n")
    with pytest.raises(DataError, match=r"u\.csv: line 1: unknown length unit 'inch'"):
        read_csv(tmp_path / "u.csv", model)
    (tmp_path / "c.csv").write_text("# units: length=mm\n" + HEADER + "\n" + GOOD[0] + "\n")
    with pytest.raises(DataError, match=r"declares length unit 'mm' but 'm' was given"):
        read_csv(tmp_path / "c.csv", model, length_unit="m")
    with pytest.raises(DataError, match="no such measurement file"):
        read_native(tmp_path / "nothing.npz")


def test_drop_invalid_lists_and_counts_what_it_dropped(tmp_path):
    model = load_builtin(MODEL)
    truth = perturbed(model, np.random.default_rng(1))
    data = measure(truth, candidate_poses(model, 40, seed=1))
    write_csv(tmp_path / "g.csv", data, model)
    lines = (tmp_path / "g.csv").read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[8], "oops", 1)
    lines.insert(9, lines[8])  # a duplicated pose
    (tmp_path / "d.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"d\.csv: row 6: column 'y'"):
        read_csv(tmp_path / "d.csv", model)
    kept, report = read_csv(tmp_path / "d.csv", model, drop_invalid=True)
    assert len(kept) == 39 and report.rows == 41 and report.used == 39
    assert [d["row"] for d in report.dropped] == [6, 10]
    assert "repeat row 9" in report.dropped[1]["reason"]
    assert (
        main(
            [
                "identify",
                "--model",
                MODEL,
                "--data",
                str(tmp_path / "d.csv"),
                "--drop-invalid",
                "--params",
                "dh,base,tool",
                "--out",
                str(tmp_path / "o"),
                "--quiet",
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / "o" / "result.json").read_text())
    assert [d["row"] for d in s["poses"]["dropped"]] == [6, 10] and s["read"]["used"] == 39
    # the console counts the rows read and the poses used: "39 poses read, 2 dropped" read as 37 used
    import io

    from rich.console import Console

    from robotcal.apps._printing import _print_identify

    shown = io.StringIO()
    _print_identify(s, Console(file=shown, width=300))
    assert "41 rows read, 39 poses used, 2 dropped" in shown.getvalue()


def test_orientation_columns_are_read(tmp_path):
    model = load_builtin("franka-panda")
    data = measure(model, candidate_poses(model, 5, seed=1), orientation=True)
    from scipy.spatial.transform import Rotation

    quat = Rotation.from_matrix(data.orientation).as_quat()[:, [3, 0, 1, 2]]
    rows = [
        ",".join(f"{v:.17g}" for v in np.concatenate([qk, pk, ok])) for qk, pk, ok in zip(data.q, data.position, quat)
    ]
    p = tmp_path / "o.csv"
    p.write_text(
        ",".join(list(model.joint_names) + ["x", "y", "z", "qw", "qx", "qy", "qz"]) + "\n" + "\n".join(rows) + "\n"
    )
    back, rep = read_csv(p, model)
    np.testing.assert_allclose(back.orientation, data.orientation, atol=1e-12)
    assert rep.columns["orientation"] == ["qw", "qx", "qy", "qz"]


@pytest.mark.slow
def test_urdf_model_through_the_command_line(tmp_path, capsys):
    from test_urdf import ARM

    (tmp_path / "arm.urdf").write_text(ARM)  # its meshes do not exist
    common = ["--model", str(tmp_path / "arm.urdf"), "--base-link", "world", "--tip-link", "flange"]
    assert (
        main(
            [
                "simulate",
                *common,
                "--errors",
                "1,1",
                "--random",
                "40",
                "--out",
                str(tmp_path / "m.npz"),
                "--truth",
                str(tmp_path / "t.yaml"),
                "--quiet",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "identify",
                *common,
                "--data",
                str(tmp_path / "m.npz"),
                "--params",
                "all",
                "--out",
                str(tmp_path / "r"),
                "--quiet",
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / "r" / "result.json").read_text())
    assert s["status"] == "converged" and s["holdout"]["after_mm"]["max"] < 1e-6
    # with no chain option, the chain the tree implies is the same one (the camera is a fixed frame beside it)
    code, _, err = _run(
        capsys, "identify", "--model", tmp_path / "arm.urdf", "--data", tmp_path / "m.npz", "--out", tmp_path / "x"
    )
    x = json.loads((tmp_path / "x" / "result.json").read_text())
    assert code == 0 and x["model_description"] == "URDF arm.urdf, chain world -> flange", err


@pytest.mark.slow
def test_designed_poses_drive_the_simulation(tmp_path, capsys):
    assert (
        main(
            [
                "poses",
                "--model",
                "ur5e",
                "--count",
                "12",
                "--candidates",
                "300",
                "--angle-unit",
                "deg",
                "--out",
                str(tmp_path / "p.csv"),
                "--quiet",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "simulate",
                "--model",
                "ur5e",
                "--poses",
                str(tmp_path / "p.csv"),
                "--out",
                str(tmp_path / "m.npz"),
                "--quiet",
            ]
        )
        == 0
    )
    from robotcal.io import read_poses

    q = read_poses(tmp_path / "p.csv", load_builtin("ur5e"))
    data, _ = read_native(tmp_path / "m.npz", load_builtin("ur5e"))
    np.testing.assert_allclose(data.command, q)  # settled at the designed poses...
    assert 0 < np.abs(data.q - q).max() < 0.05  # ...and recorded where the servos came to rest
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    code, _, err = _run(
        capsys, "simulate", "--model", "ur5e", "--poses", tmp_path / "bad.csv", "--out", tmp_path / "x.npz"
    )
    assert code == 2 and "bad.csv: line 1: header" in err


# ----------------------------------------------------------------------------- what is measured, and seeds


@pytest.mark.slow
def test_simulate_records_positions_only_unless_asked(tmp_path, capsys):
    common = ["simulate", "--model", "ur5e", "--random", 25, "--noise-mm", 0.05, "--seed", 3]
    code, out, _ = _run(capsys, *common, "--out", tmp_path / "p.npz")
    assert code == 0 and "(position)" in out
    data, _ = read_native(tmp_path / "p.npz")
    assert data.orientation is None and data.meta["measured"] == ["position"]
    assert _run(capsys, *common, "--orientation", "--noise-mrad", 0.5, "--out", tmp_path / "o.npz")[0] == 0
    both, _ = read_native(tmp_path / "o.npz")
    assert both.meta["measured"] == ["position", "orientation"] and both.meta["noise_mrad"] == 0.5
    np.testing.assert_array_equal(both.position, data.position)  # the orientation noise is a stream of its own
    from scipy.spatial.transform import Rotation

    from robotcal.kinematics import forward_kinematics as fk

    exact = fk(load_builtin("ur5e"), both.q)[:, :3, :3]
    angle = Rotation.from_matrix(both.orientation @ np.swapaxes(exact, 1, 2)).magnitude()
    assert 0.3e-3 < np.sqrt(np.mean(angle**2) / 3) < 0.7e-3  # 0.5 mrad per axis
    code, out, _ = _run(
        capsys,
        "identify",
        "--model",
        "ur5e",
        "--data",
        tmp_path / "p.npz",
        "--params",
        "joint_offsets,base,tool",
        "--out",
        tmp_path / "rp",
    )
    assert code == 0 and "Fitted: position (noise level position" in " ".join(out.split())
    code, out, _ = _run(
        capsys,
        "identify",
        "--model",
        "ur5e",
        "--data",
        tmp_path / "o.npz",
        "--params",
        "joint_offsets,base,tool_frame",
        "--out",
        tmp_path / "ro",
    )
    s = json.loads((tmp_path / "ro" / "result.json").read_text())
    assert code == 0 and s["quantities"] == ["position", "orientation"]
    assert s["noise_sigmas"]["position"] == pytest.approx(5e-5, rel=0.3)  # each quantity its own noise level
    assert s["noise_sigmas"]["orientation"] == pytest.approx(5e-4, rel=0.3)
    assert "Fitted: position and orientation" in " ".join(out.split())
    assert json.loads((tmp_path / "rp" / "result.json").read_text())["quantities"] == ["position"]
    code, _, err = _run(capsys, *common, "--noise-mrad", 0.5, "--out", tmp_path / "x.npz")
    assert code == 2 and "--noise-mrad is the orientation noise: it needs --orientation" in err


@pytest.mark.slow
def test_error_and_noise_seeds_are_separate_and_truth_files_simulate_again(tmp_path, capsys):
    sim = ["simulate", "--model", MODEL, "--errors", "1,1", "--random", 12, "--noise-mm", 0.05, "--quiet"]
    assert main([str(a) for a in sim + ["--seed", 4, "--out", tmp_path / "a.npz", "--truth", tmp_path / "a.yaml"]]) == 0
    assert (
        main(
            [
                str(a)
                for a in sim
                + ["--seed", 0, "--error-seed", 4, "--out", tmp_path / "b.npz", "--truth", tmp_path / "b.yaml"]
            ]
        )
        == 0
    )
    assert (
        main(
            [
                str(a)
                for a in sim
                + ["--seed", 4, "--noise-seed", 9, "--out", tmp_path / "c.npz", "--truth", tmp_path / "c.yaml"]
            ]
        )
        == 0
    )
    assert (
        main(
            [
                str(a)
                for a in sim
                + ["--seed", 4, "--error-seed", 5, "--out", tmp_path / "d.npz", "--truth", tmp_path / "d.yaml"]
            ]
        )
        == 0
    )
    a, b, c = (read_native(tmp_path / f"{k}.npz")[0] for k in "abc")
    text = {k: (tmp_path / f"{k}.yaml").read_text() for k in "abcd"}
    assert text["a"] == text["b"] == text["c"] != text["d"]  # the robot follows --error-seed, whose default is --seed
    assert np.abs(b.q - a.q).max() > 0.1  # other poses (--seed)...
    np.testing.assert_array_equal(c.q, a.q)  # ...or the same poses,
    assert 1e-5 < np.abs(c.position - a.position).max() < 1e-3  # with other noise only
    assert c.meta["error_seed"] == 4 and c.meta["noise_seed"] == 9
    # a truth file is the simulated robot: simulated again it gives the same measurements
    assert (
        main(
            [
                "simulate",
                "--model",
                str(tmp_path / "a.yaml"),
                "--random",
                "12",
                "--noise-mm",
                "0.05",
                "--seed",
                "4",
                "--out",
                str(tmp_path / "again.npz"),
                "--quiet",
            ]
        )
        == 0
    )
    again = read_native(tmp_path / "again.npz")[0]
    assert np.abs(again.q - a.q).max() < 1e-9 and np.abs(again.position - a.position).max() < 1e-9
    code, _, err = _run(
        capsys, "simulate", "--model", tmp_path / "a.yaml", "--as-built", "--random", 5, "--out", tmp_path / "x.npz"
    )
    assert code == 2 and "a --truth file is the simulated robot itself: simulate it with --model FILE" in err


def test_models_quiet_and_dropped_rows_on_the_console(tmp_path, capsys):
    from robotcal.io import builtin_models

    code, out, _ = _run(capsys, "models", "--quiet")
    assert code == 0 and out.split() == list(builtin_models())
    model = load_builtin(MODEL)
    write_csv(
        tmp_path / "g.csv",
        measure(perturbed(model, np.random.default_rng(1)), candidate_poses(model, 30, seed=1)),
        model,
    )
    lines = (tmp_path / "g.csv").read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[8], "oops", 1)
    (tmp_path / "d.csv").write_text("\n".join(lines) + "\n")
    code, out, _ = _run(
        capsys,
        "identify",
        "--model",
        MODEL,
        "--data",
        tmp_path / "d.csv",
        "--drop-invalid",
        "--params",
        "joint_offsets,base,tool",
        "--out",
        tmp_path / "o",
    )
    assert code == 0 and "dropped row 6: column 'y': 'oops' is not a number" in out


@pytest.mark.parametrize("streamed", [False, True])
def test_every_row_dropped_says_why(tmp_path, streamed):
    """Degrees read as radians put every row past a joint limit: with drop_invalid the file has no valid
    row, and the error must say why the first rows went, not only how many."""
    from robotcal.io import stream_csv

    model = load_builtin("ur5e")
    data = measure(model, candidate_poses(model, 6, seed=2))
    path = tmp_path / "deg.csv"
    write_csv(path, replace(data, q=np.degrees(data.q) * 3), model)  # large angles written as radians
    with pytest.raises(DataError) as err:
        if streamed:
            for _ in stream_csv(path, model, chunk=4, drop_invalid=True):
                pass
        else:
            read_csv(path, model, drop_invalid=True)
    message = str(err.value)
    assert re.search(r"deg\.csv: no valid rows \(6 dropped; row \d+: column '\w+': .*outside the joint limits", message)
