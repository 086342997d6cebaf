"""Files of plane contacts and ball-bar distances: CSV and native round trips, and bad input (exit 2)."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.core import DataError
from robotcal.identification import identify
from robotcal.io import read_csv, read_measurements, write_csv, write_native
from robotcal.kinematics import forward_kinematics
from robotcal.measure import DistanceData, Measurements, PlaneContacts

UR5E = load_builtin("ur5e")
JOINTS = ",".join(UR5E.joint_names)


def _blocks(seed: int = 0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, (14, 6))
    pts = Measurements(q[:4], rng.normal(size=(4, 3)))
    pc = PlaneContacts(q[4:10], np.array([1, 0, 1, 0, 1, 0]), ("2", "7"))
    dd = DistanceData(q[10:14], np.array([[0, 1], [2, 3], [3, 0]]), rng.uniform(0.2, 0.4, 3))
    return pts, pc, dd


def _same(a, b) -> None:
    assert type(a) is type(b)
    np.testing.assert_array_equal(a.q, b.q)
    if isinstance(a, Measurements):
        np.testing.assert_array_equal(a.position, b.position)
    elif isinstance(a, PlaneContacts):
        assert a.names == b.names
        np.testing.assert_array_equal(a.plane, b.plane)
    else:
        np.testing.assert_array_equal(a.pairs, b.pairs)
        np.testing.assert_array_equal(a.length, b.length)
        assert a.length_known == b.length_known


@pytest.mark.parametrize("which", [(0, 1, 2), (1,), (2,), (1, 2), (0, 1)])
@pytest.mark.parametrize("ext", ["csv", "npz"])
def test_round_trip_is_exact(tmp_path, which, ext):
    blocks = [_blocks()[k] for k in which]
    data = blocks[0] if len(blocks) == 1 else blocks
    f = tmp_path / f"m.{ext}"
    (write_csv if ext == "csv" else write_native)(f, data, UR5E)
    back, report = read_measurements(f, UR5E)
    back = back if isinstance(back, list) else [back]
    assert len(back) == len(blocks)
    for a, b in zip(blocks, back):
        _same(a, b)
    names = {Measurements: "points", PlaneContacts: "planes", DistanceData: "distances"}
    assert report.blocks == {names[type(b)]: len(b) for b in blocks}


def test_unknown_bar_length_round_trips_in_npz_and_csv(tmp_path):
    dd = DistanceData(np.eye(6)[:2] * 0.1, [[0, 1]], [-1e-4], length_known=False, meta={"bar": "A"})
    write_native(tmp_path / "d.npz", dd, UR5E)
    back, _ = read_measurements(tmp_path / "d.npz", UR5E)
    _same(dd, back)
    assert back.meta == {"bar": "A"}
    write_csv(tmp_path / "d.csv", dd, UR5E)
    assert (tmp_path / "d.csv").read_text().splitlines()[1].endswith(",pose_a,pose_b,distance_change")
    back, report = read_measurements(tmp_path / "d.csv", UR5E)
    _same(dd, back)  # length_known=False, and the value to the last bit
    assert report.columns["distance"] == ["pose", "pose_a", "pose_b", "distance_change"]


BAR = 0.3  # m, the bar's length the changes are relative to


def bar_changes(seed: int = 1, count: int = 24, n_pairs: int = 80):
    """Noise-free distance changes (true distance minus BAR) of a perturbed UR5e.

    Returns the ``DistanceData`` (length_known=False), the true parameter vector and the robot parameters
    the design determines (a fit of the nominal arm's own changes), the ones perturbed by 1e-3.
    """
    rng = np.random.default_rng(seed)
    lim = UR5E.sampling_limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (count, UR5E.n_joints))
    i = rng.integers(0, count, n_pairs)
    pairs = np.stack([i, (i + rng.integers(1, count, n_pairs)) % count], axis=1)

    def changes(model):
        p = forward_kinematics(model, q)[:, :3, 3]
        return np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1) - BAR

    nominal = DistanceData(q, pairs, changes(UR5E), length_known=False)
    base = [n for n in identify(UR5E, nominal, "all").names if n in UR5E.parameter_names]
    phi = UR5E.parameters.copy()
    phi[[UR5E.parameter_index(n) for n in base]] += rng.normal(0, 1e-3, len(base))
    return DistanceData(q, pairs, changes(UR5E.with_parameters(phi)), length_known=False), phi, base


def test_distance_changes_from_csv_recover_the_bar_length_and_the_arm(tmp_path):
    data, phi, base = bar_changes()
    assert (data.length < 0).any() and (data.length > 0).any()  # changes of either sign
    f = tmp_path / "bar.csv"
    write_csv(f, data, UR5E)
    back, report = read_csv(f, UR5E)
    assert isinstance(back, DistanceData) and back.length_known is False and report.blocks == {"distances": 80}
    np.testing.assert_array_equal(back.length, data.length)
    np.testing.assert_array_equal(back.q, data.q)
    np.testing.assert_array_equal(back.pairs, data.pairs)
    res = identify(UR5E, back, "all")
    assert res.converged and abs(res.nuisance["bar_length"] - BAR) < 1e-9
    robot = [n for n in res.names if n in UR5E.parameter_names]
    assert len(base) >= 15 and set(base) <= set(robot)
    errors = [abs(res.parameters[UR5E.parameter_index(n)] - phi[UR5E.parameter_index(n)]) for n in robot]
    assert max(errors) < 1e-9


def test_distance_changes_may_be_zero_or_negative_in_the_distance_unit(tmp_path):
    f = _write(
        tmp_path,
        ["# units: distance=mm", CHANGE_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", f"3,{_q(3)},,,"]
        + [",,,,,,,1,2,0", ",,,,,,,2,3,-12.5", ",,,,,,,3,1,2.5e1"],
    )
    data, report = read_csv(f, UR5E)
    assert isinstance(data, DistanceData) and data.length_known is False
    np.testing.assert_allclose(data.length, [0.0, -0.0125, 0.025], rtol=0, atol=1e-18)
    assert data.pairs.tolist() == [[0, 1], [1, 2], [2, 0]] and report.units["length"] == "mm"
    # a known bar length stays positive
    known = _write(tmp_path, [DIST_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,0"], "known.csv")
    with pytest.raises(DataError, match="row 4: column 'distance': 0 is not a positive length"):
        read_csv(known, UR5E)


def test_a_points_file_reads_as_before(tmp_path):
    pts = _blocks()[0]
    write_csv(tmp_path / "p.csv", pts, UR5E)
    back, report = read_csv(tmp_path / "p.csv", UR5E)
    assert isinstance(back, Measurements) and report.blocks == {} and "blocks" not in report.to_dict()
    _same(pts, back)


def test_units_convert_every_kind(tmp_path):
    pts, pc, dd = _blocks()
    write_csv(tmp_path / "mm.csv", [pts, pc, dd], UR5E, length_unit="mm", angle_unit="deg")
    back, report = read_csv(tmp_path / "mm.csv", UR5E)
    assert report.units == {"length": "mm", "angle": "deg"}
    np.testing.assert_allclose(back[0].position, pts.position, atol=1e-15)
    np.testing.assert_allclose(back[2].length, dd.length, atol=1e-15)
    np.testing.assert_allclose(back[1].q, pc.q, atol=1e-14)


def _q(k: int) -> str:
    return ",".join(f"{0.1 * k + 0.01 * j:.3f}" for j in range(6))


def _write(tmp_path, lines: list[str], name: str = "bad.csv"):
    f = tmp_path / name
    f.write_text("\n".join(lines) + "\n")
    return f


def _identify_error(tmp_path, capsys, f, *extra) -> str:
    code = main(["identify", "--model", "ur5e", "--data", str(f), "--out", str(tmp_path / "res"), *extra])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert not (tmp_path / "res").exists()
    return lines[0]


DIST_HEAD = f"pose,{JOINTS},pose_a,pose_b,distance"
CHANGE_HEAD = f"pose,{JOINTS},pose_a,pose_b,distance_change"
PLANE_HEAD = f"{JOINTS},plane"


@pytest.mark.parametrize(
    "lines,message",
    [
        (  # a distance row naming a pose that does not exist
            [DIST_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,0.3", ",,,,,,,1,7,0.3"],
            "row 5: column 'pose_b': pose 7 does not exist (no row has it in column 'pose')",
        ),
        (  # a plane with fewer than three contacts: the plane and its rows
            [PLANE_HEAD] + [f"{_q(k)},1" for k in range(4)] + [f"{_q(k)},2" for k in range(4, 6)],
            "row 6: column 'plane': plane 2 has 2 contacts (rows 6, 7); a plane needs at least 3",
        ),
        (  # a mixed file whose distance column is in another length unit than its points
            [
                "# units: length=mm angle=rad",
                "# units: distance=m",
                f"pose,{JOINTS},x,y,z,pose_a,pose_b,distance",
                f"1,{_q(1)},1,2,3,,,",
            ],
            "line 2: distance unit 'm' (column 'distance') disagrees with length unit 'mm' (line 1); the positions "
            "and distances of one file share one length unit",
        ),
        (
            ["# units: position=mm distance=cm", f"{JOINTS},x,y,z,plane", f"{_q(1)},1,2,3,"],
            "line 1: distance unit 'cm' (column 'distance') disagrees with position unit 'mm' (line 1)",
        ),
        (  # an empty joint cell in a contact row
            [PLANE_HEAD] + [f"{_q(k)},1" for k in range(3)] + ["0.1,0.2,,0.4,0.5,0.6,1"],
            "row 5: column 'elbow': '' is not a number",
        ),
        (  # NaN where a distance is needed
            [DIST_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,nan"],
            "row 4: column 'distance': 'nan' is not finite",
        ),
        (  # an empty pose id where a distance names two poses
            [DIST_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,0.3", ",,,,,,,2,,0.3"],
            "row 5: column 'pose_b' is empty; a distance row names two poses",
        ),
        (  # an empty joint cell in a distance file (joints may be empty there: the row rule names it)
            [DIST_HEAD, f"1,{_q(1)},,,", "2,0.1,,0.3,0.4,0.5,0.6,,,", ",,,,,,,1,2,0.3"],
            "row 3: column 'shoulder_lift' is empty; a pose row needs every joint value",
        ),
        (
            [DIST_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", f"3,{_q(3)},1,2,0.3"],
            "row 4: column 'shoulder_pan' holds a value, but a distance row (column 'distance' filled) holds only",
        ),
        (
            [DIST_HEAD, f"1,{_q(1)},,,", f"1,{_q(2)},,,", ",,,,,,,1,1,0.3"],
            "row 3: column 'pose': pose 1 is given again (row 2)",
        ),
        (
            [DIST_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,-0.3"],
            "row 4: column 'distance': -0.3 is not a positive length",
        ),
        (
            [DIST_HEAD, f"1,{_q(1)},,,", f"2.5,{_q(2)},,,", ",,,,,,,1,2,0.3"],
            "row 3: column 'pose': 2.5 is not a pose id (an integer)",
        ),
        (
            [DIST_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", f"3,{_q(3)},,,", ",,,,,,,1,2,0.3"],
            "row 4: column 'pose': pose 3 is named by no distance row, and nothing else is measured",
        ),
        (
            [PLANE_HEAD] + [f"{_q(k)},1" for k in range(3)] + [f"{_q(5)},1.5"],
            "row 5: column 'plane': 1.5 is not a plane label (an integer)",
        ),
        (
            [f"{JOINTS},x,y,z,plane"] + [f"{_q(k)},,,,1" for k in range(3)] + [f"{_q(5)},0.1,0.2,0.3,1"],
            "row 5: column 'x' holds a value, but a plane contact row (column 'plane' filled) measures no position",
        ),
        (
            [f"{JOINTS},x,y,z,plane"] + [f"{_q(k)},,,,1" for k in range(3)] + [f"{_q(0)},,,,1"],
            "row 5: the joint values repeat row 2 (a duplicated contact)",
        ),
        (
            [f"{JOINTS},pose_a,distance"],
            "line 1: distance rows need the columns pose, pose_a, pose_b and distance; no column 'pose'",
        ),
        # distance_change: changes from an unknown bar length
        (
            [f"{DIST_HEAD},distance_change", f"1,{_q(1)},,,,", f"2,{_q(2)},,,,", ",,,,,,,1,2,0.3,"],
            "line 1: the header has both columns 'distance' and 'distance_change'; a file's distances are either",
        ),
        (
            [CHANGE_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,-0.001", ",,,,,,,2,1,0.2mm"],
            "row 5: column 'distance_change': '0.2mm' is not a number",
        ),
        (  # in millimetres without saying so: the change's column named, not "positions"
            [CHANGE_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,-25", ",,,,,,,2,1,1.5"],
            "the values of column 'distance_change' reach 25 m with the length unit 'm', beyond 20 m",
        ),
        (
            [CHANGE_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,1,2,-0.001", ",,,,,,,1,7,0.002"],
            "row 5: column 'pose_b': pose 7 does not exist (no row has it in column 'pose')",
        ),
        (
            [CHANGE_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", ",,,,,,,,2,-0.001"],
            "row 4: column 'pose_a' is empty; a distance row names two poses",
        ),
        (
            [CHANGE_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},,,", f"3,{_q(3)},1,2,0"],
            "row 4: column 'shoulder_pan' holds a value, but a distance row (column 'distance_change' filled) holds "
            "only pose_a, pose_b and distance_change",
        ),
        (
            [CHANGE_HEAD, f"1,{_q(1)},,,", f"2,{_q(2)},1,,", ",,,,,,,1,2,0"],
            "row 3: column 'pose_a' holds a value, but column 'distance_change' is empty",
        ),
        (
            [f"{JOINTS},pose_a,pose_b,distance_change"],
            "line 1: distance rows need the columns pose, pose_a, pose_b and distance_change; no column 'pose'",
        ),
        (
            [f"pose,{JOINTS},pose_a,pose_b"],
            "line 1: distance rows need the columns pose, pose_a, pose_b and distance (or distance_change); no "
            "column 'distance'",
        ),
        (
            ["# units: length=mm", "# units: distance=m", CHANGE_HEAD, f"1,{_q(1)},,,"],
            "line 2: distance unit 'm' (column 'distance_change') disagrees with length unit 'mm' (line 1)",
        ),
    ],
)
def test_bad_set_files_exit_2_naming_file_row_and_column(tmp_path, capsys, lines, message):
    f = _write(tmp_path, lines)
    line = _identify_error(tmp_path, capsys, f)
    assert line.startswith(f"robotcal: error: {f}: {message}"), line


def test_drop_invalid_drops_a_distance_with_its_refused_pose(tmp_path):
    f = _write(
        tmp_path,
        [DIST_HEAD, f"1,{_q(1)},,,", "2,0.1,0.2,x,0.4,0.5,0.6,,,", f"3,{_q(3)},,,", ",,,,,,,1,2,0.3", ",,,,,,,1,3,0.4"],
    )
    data, report = read_csv(f, UR5E, drop_invalid=True)
    assert isinstance(data, DistanceData) and len(data) == 1 and data.length.tolist() == [0.4]
    assert [d["row"] for d in report.dropped] == [3, 5]
    assert "column 'pose_b': pose 2 (row 3) is refused" in report.dropped[1]["reason"]


def test_drop_invalid_drops_a_plane_with_too_few_contacts(tmp_path):
    f = _write(tmp_path, [PLANE_HEAD] + [f"{_q(k)},1" for k in range(4)] + [f"{_q(k)},2" for k in range(4, 6)])
    data, report = read_csv(f, UR5E, drop_invalid=True)
    assert isinstance(data, PlaneContacts) and data.names == ("1",) and len(data) == 4
    np.testing.assert_array_equal(data.plane, 0)
    assert [d["row"] for d in report.dropped] == [6, 7]
    assert "plane 2 has 2 contacts" in report.dropped[0]["reason"]
    only = _write(tmp_path, [PLANE_HEAD, f"{_q(1)},5", f"{_q(2)},5"], "only.csv")
    with pytest.raises(DataError, match="no valid rows"):
        read_csv(only, UR5E, drop_invalid=True)
