"""Real joint readings against the joint limits, the unit hints, and the position cap.

A joint at its end stop reads slightly past its limit (TIAGo's torso: 0.350184 m against 0.35 m):
accepted with a warning that lists it. Further out is an error naming file, row, column and
limit; the unit hint is given only when the values look like another unit.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from robotcal import forward_kinematics, load_builtin
from robotcal.apps.cli import main
from robotcal.core import DataError
from robotcal.design import candidate_poses
from robotcal.io import load_robot, read_csv, read_native, read_poses, write_native, write_poses
from robotcal.measure import PRISMATIC_TOLERANCE, REVOLUTE_TOLERANCE, Measurements, check_joint_limits

TORSO = load_robot(Path(__file__).parent / "models" / "torso-arm.yaml")
UR5E = load_builtin("ur5e")


def _csv(path: Path, model, q: np.ndarray, offset=(0.0, 0.0, 0.0), header: str | None = None) -> Path:
    """A measurement CSV of ``model`` at ``q`` (SI), positions from its kinematics, written at full precision."""
    p = forward_kinematics(model, q)[:, :3, 3] + np.asarray(offset)
    lines = [header or ",".join(list(model.joint_names) + ["x", "y", "z"])]
    lines += [",".join(f"{v:.17g}" for v in row) for row in np.c_[q, p]]
    path.write_text("\n".join(lines) + "\n")
    return path


def _torso_q(count: int = 12, seed: int = 1) -> np.ndarray:
    return candidate_poses(TORSO, count, seed=seed, min_sigma_ratio=0.0)


def test_end_stop_reading_is_accepted_and_listed(tmp_path):
    q = _torso_q()
    q[4, 0] = 0.35 + 0.18e-3  # TIAGo's torso at its end stop: 0.18 mm past the 0.35 m limit
    q[7, 2] = TORSO.joint_limits[2, 0] - 0.6e-3  # 0.6 mrad past arm_2's lower limit
    data, report = read_csv(_csv(tmp_path / "t.csv", TORSO, q), TORSO)
    np.testing.assert_array_equal(data.q, q)  # nothing clipped, nothing dropped
    beyond = report.joint_limits["beyond"]
    assert [(b["row"], b["column"]) for b in beyond] == [(6, "torso_lift"), (9, "arm_2")]  # line in the file
    assert beyond[0]["excess"] == pytest.approx(0.18e-3, rel=1e-9) and beyond[0]["limit"] == 0.35
    assert beyond[1]["excess"] == pytest.approx(0.6e-3, rel=1e-6) and beyond[1]["unit"] == "rad"
    assert report.joint_limits["tolerance"] == {"revolute_rad": REVOLUTE_TOLERANCE, "prismatic_m": PRISMATIC_TOLERANCE}
    (w,) = report.warnings
    assert "2 joint values beyond the joint limits" in w and "row 6 'torso_lift' 0.35018 m, 0.18 mm past its upper" in w
    assert "row 9 'arm_2'" in w and "0.6 mrad past its lower limit" in w
    assert report.to_dict()["warnings"] == [w]


def test_just_past_the_tolerance_says_how_to_accept_or_drop_it(tmp_path):
    """A servo holding a pose at a stop sags past it (1.1 mrad was seen on a simulated Sawyer): the error says
    it is a joint at its stop and how to accept or drop the row; in the command line's words on the CLI."""
    from robotcal.apps._printing import cli_message

    q = _torso_q()
    q[7, 2] = TORSO.joint_limits[2, 0] - 1.5e-3  # 1.5 mrad past arm_2's lower limit: beyond the 1 mrad tolerance
    with pytest.raises(DataError) as e:
        read_csv(_csv(tmp_path / "t.csv", TORSO, q), TORSO)
    msg = str(e.value)
    assert "row 9: column 'arm_2'" in msg and "by more than the tolerance of 1 mrad" in msg
    assert msg.endswith("joint_limits='ignore' accepts it, drop_invalid=True drops the row")
    assert cli_message(msg).endswith("--joint-limits ignore accepts it, --drop-invalid drops the row")


def test_far_beyond_is_an_error_without_a_false_unit_hint(tmp_path):
    q = _torso_q()
    q[4, 0] = 0.35 + 0.05  # 50 mm past: not an encoder at its stop
    path = _csv(tmp_path / "t.csv", TORSO, q)
    with pytest.raises(DataError) as e:
        read_csv(path, TORSO)
    msg = str(e.value)
    assert re.search(
        r"t\.csv: row 6: column 'torso_lift': 0\.4 m is outside the joint limits \[0, 0\.35\] m by more "
        r"than the tolerance of 0\.5 mm$",
        msg,
    ), msg
    # strict refuses the 0.18 mm reading too; ignore accepts 50 mm without a word
    q[4, 0] = 0.35 + 0.18e-3
    with pytest.raises(
        DataError, match=r"row 6: column 'torso_lift': 0\.35018 m is outside the joint limits \[0, 0\.35\] m$"
    ):
        read_csv(_csv(tmp_path / "s.csv", TORSO, q), TORSO, joint_limits="strict")
    q[4, 0] = 0.4
    data, report = read_csv(_csv(tmp_path / "i.csv", TORSO, q), TORSO, joint_limits="ignore")
    assert data.q[4, 0] == 0.4 and report.warnings == [] and report.joint_limits["mode"] == "ignore"
    with pytest.raises(DataError, match=r"joint_limits= must be one of strict, warn, ignore, got 'lenient'"):
        read_csv(path, TORSO, joint_limits="lenient")


def test_drop_invalid_drops_rows_far_beyond_and_keeps_the_near_ones(tmp_path):
    q = _torso_q()
    q[2, 0], q[5, 0] = 0.45, 0.3502
    data, report = read_csv(_csv(tmp_path / "t.csv", TORSO, q), TORSO, drop_invalid=True)
    assert len(data) == 11 and report.used == 11
    assert [d["row"] for d in report.dropped] == [4] and "0.45 m is outside the joint limits" in report.dropped[0][
        "reason"
    ]
    assert [b["row"] for b in report.joint_limits["beyond"]] == [7]


def test_millimetre_hint_only_when_the_values_look_like_millimetres(tmp_path):
    q = _torso_q(6)
    mm = q.copy()
    mm[:, 0] *= 1000.0  # a torso column written in mm, the rest in rad
    mm[:, 0] = np.maximum(mm[:, 0], 20.0)
    with pytest.raises(
        DataError,
        match=r"mm\.csv: row 0: column 'torso_lift': .* m is outside the joint limits .* "
        r"the values look like millimetres: declare length_unit='mm'",
    ):
        check_joint_limits(mm, TORSO, source="mm.csv")
    q[0, 0] = 0.5  # one reading 0.15 m out is no unit mistake
    with pytest.raises(DataError) as e:
        check_joint_limits(q, TORSO, source="x.csv")
    assert "millimetres" not in str(e.value) and "row 0: column 'torso_lift'" in str(e.value)


def test_ur5e_reading_just_past_two_pi_is_not_taken_for_degrees(tmp_path):
    q = candidate_poses(UR5E, 10, seed=2)
    q[3, 0] = 2 * math.pi + 1e-4  # 0.1 mrad past shoulder_pan's +-2 pi limit
    path = _csv(tmp_path / "u.csv", UR5E, q)
    data, report = read_csv(path, UR5E)
    assert data.q[3, 0] == q[3, 0] and "row 5 'shoulder_pan'" in report.warnings[0]
    with pytest.raises(DataError) as e:
        read_csv(path, UR5E, joint_limits="strict")
    assert "row 5: column 'shoulder_pan'" in str(e.value) and "degrees" not in str(e.value)
    q[3, 0] = 2 * math.pi + 0.05  # past the tolerance: an error, still no degree hint for one value
    with pytest.raises(DataError) as e:
        read_csv(_csv(tmp_path / "v.csv", UR5E, q), UR5E)
    assert "by more than the tolerance of 1 mrad" in str(e.value) and "degrees" not in str(e.value)
    # a file in degrees still gets the hint
    deg = np.degrees(candidate_poses(UR5E, 10, seed=2))
    with pytest.raises(
        DataError,
        match=r"row \d+: column '\w+': .* rad is outside the joint limits .* look like degrees: "
        r"declare angle_unit='deg'",
    ):
        read_csv(_csv(tmp_path / "d.csv", UR5E, deg), UR5E)
    with pytest.raises(DataError, match=r"column '\w+' reaches .* rad, beyond 2 pi; the values look like degrees"):
        read_csv(tmp_path / "d.csv", UR5E, joint_limits="ignore")  # the unit check applies in every mode


def test_cli_warning_reaches_console_result_and_read_info(tmp_path, capsys):
    q = candidate_poses(UR5E, 16, seed=3)
    q[5, 1] = -2 * math.pi - 3e-4
    path = _csv(tmp_path / "u.csv", UR5E, q)
    code = main(
        [
            "identify",
            "--model",
            "ur5e",
            "--data",
            str(path),
            "--params",
            "joint_offsets",
            "--holdout",
            "0",
            "--out",
            str(tmp_path / "res"),
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "warning:" in out and "row 7 'shoulder_lift'" in " ".join(out.split())
    res = json.loads((tmp_path / "res" / "result.json").read_text())
    assert any("row 7 'shoulder_lift'" in w for w in res["warnings"])
    assert res["read"]["joint_limits"]["beyond"][0]["row"] == 7 and res["read"]["warnings"]
    code = main(
        [
            "identify",
            "--model",
            "ur5e",
            "--data",
            str(path),
            "--params",
            "joint_offsets",
            "--holdout",
            "0",
            "--joint-limits",
            "strict",
            "--out",
            str(tmp_path / "res2"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "row 7: column 'shoulder_lift'" in err and "Traceback" not in err
    code = main(["validate", "--result", str(tmp_path / "res"), "--data", str(path), "--json"])
    v = json.loads(capsys.readouterr().out)
    assert code == 0 and any("row 7 'shoulder_lift'" in w for w in v["warnings"])


def test_poses_and_native_files_use_the_same_check(tmp_path):
    q = candidate_poses(UR5E, 4, seed=1)
    q[2, 4] = 2 * math.pi + 2e-4
    write_poses(tmp_path / "p.csv", q, UR5E)
    warnings: list[str] = []
    back = read_poses(tmp_path / "p.csv", UR5E, warnings=warnings)
    np.testing.assert_allclose(back, q, rtol=1e-11)
    assert len(warnings) == 1 and "'wrist_2'" in warnings[0]
    with pytest.raises(DataError, match=r"p\.csv: row 5: column 'wrist_2': .* outside the joint limits"):
        read_poses(tmp_path / "p.csv", UR5E, joint_limits="strict")
    pos = forward_kinematics(UR5E, q)[:, :3, 3]
    write_native(tmp_path / "m.npz", Measurements(q, pos), UR5E)
    _, report = read_native(tmp_path / "m.npz", UR5E)
    assert report.joint_limits["beyond"][0]["row"] == 2 and report.warnings
    q[2, 4] = 7.0
    write_native(tmp_path / "far.npz", Measurements(q, pos), UR5E)
    with pytest.raises(DataError, match=r"far\.npz: row 2: column 'wrist_2': 7 rad is outside"):
        read_native(tmp_path / "far.npz", UR5E)


def test_position_cap_is_an_option(tmp_path, capsys):
    """A 25 m gantry set-up: refused by the 20 m default with the hint, accepted with the option."""
    q = candidate_poses(UR5E, 16, seed=4)
    path = _csv(tmp_path / "g.csv", UR5E, q, offset=(24.5, 0.0, 0.0))
    with pytest.raises(
        DataError,
        match=r"g\.csv: positions reach 2\d\.\d+ m .* beyond 20 m; the values look like "
        r"millimetres: declare the unit with length_unit='mm' .*max_position=",
    ):
        read_csv(path, UR5E)
    data, _ = read_csv(path, UR5E, max_position=30.0)
    assert np.abs(data.position).max() > 24.0
    with pytest.raises(DataError, match=r"max_position= must be a positive finite distance"):
        read_csv(path, UR5E, max_position=float("nan"))
    code = main(
        [
            "identify",
            "--model",
            "ur5e",
            "--data",
            str(path),
            "--params",
            "joint_offsets",
            "--holdout",
            "0",
            "--max-position",
            "30",
            "--out",
            str(tmp_path / "res"),
            "--quiet",
        ]
    )
    assert code == 0, capsys.readouterr().err
    res = json.loads((tmp_path / "res" / "result.json").read_text())
    assert res["status"] == "converged"
    code = main(
        ["identify", "--model", "ur5e", "--data", str(path), "--max-position", "-1", "--out", str(tmp_path / "r2")]
    )
    assert code == 2 and "--max-position must be a finite positive number" in capsys.readouterr().err


def test_a_poses_file_in_degrees_is_refused_even_when_limits_are_ignored(tmp_path):
    """The unit check applies in every joint_limits mode, to poses files as to measurement files."""
    from robotcal.io import read_poses

    model = load_builtin("ur5e")
    rows = "\n".join(",".join(str(10.0 * (i + k)) for k in range(6)) for i in range(1, 6))
    (tmp_path / "p.csv").write_text(",".join(model.joint_names) + "\n" + rows + "\n")
    with pytest.raises(DataError, match="look like degrees"):
        read_poses(tmp_path / "p.csv", model, joint_limits="ignore")


def test_many_values_past_a_limit_are_counted_not_all_listed():
    """An encoder at its end stop on every row: the report lists a hundred and counts them all."""
    from robotcal.measure import MAX_LISTED, check_joint_limits

    model = load_builtin("ur5e")
    q = np.zeros((5000, 6))
    q[:, 1] = model.joint_limits[1, 1] + 1e-4
    lc = check_joint_limits(q, model)
    assert lc.beyond_count == 5000 and len(lc.beyond) == MAX_LISTED and lc.keep.all()
    assert lc.warning.startswith("5000 joint values beyond") and "and 4995 more" in lc.warning
