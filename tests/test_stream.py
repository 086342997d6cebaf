"""The streamed CSV reader (robotcal.io.stream_csv): its chunks are the whole-file read's, its errors name the
same row and column as the whole-file reader's in any chunk, a bad row refuses the pass at its chunk, and a
streamed chunked fit gives identify's parameters (issue 19, point 3)."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import load_builtin
from robotcal.core import DataError
from robotcal.identification import identify, identify_chunked
from robotcal.io import read_csv, stream_csv
from robotcal.kinematics import candidate_poses, stacked_positions

N = 240
CHUNK = 25  # rows per chunk: row 2 + 2 * 25 + k (k >= 1) of the file is in the third chunk


@pytest.fixture(params=["8 MiB blocks", "3001-byte blocks"])
def blocks(request, monkeypatch):
    """The table reader's read block: the whole small file at once, or a few rows at a time (as a large file is)."""
    if request.param != "8 MiB blocks":
        monkeypatch.setattr("robotcal.io._table._BLOCK", 3001)
    return request.param


@pytest.fixture(scope="module")
def arm():
    return load_builtin("paper-arm")


@pytest.fixture(scope="module")
def measured(arm):
    """240 poses of the arm with d3 1 mm and tool_x 2 mm off, 0.02 mm noise (positions in the base frame, m)."""
    q = candidate_poses(arm, N, seed=3)
    truth = arm.parameters.copy()
    truth[arm.parameter_index("d3")] += 1e-3
    truth[arm.parameter_index("tool_x")] += 2e-3
    y = stacked_positions(arm, q[None], truth[None])[0][0] + np.random.default_rng(5).normal(0, 2e-5, (N, 3))
    return q, y


def _lines(arm, q, y, *, mm=False):
    head = ["# units: length=mm angle=deg"] if mm else []
    rows = [",".join(f"{v:.17g}" for v in r) for r in np.hstack([np.degrees(q), y * 1e3] if mm else [q, y])]
    return head + [",".join([*arm.joint_names, "x", "y", "z"])] + rows


def _write(tmp_path, lines, name="m.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _chunks(stream):
    return list(stream())


def test_chunks_are_the_whole_file_read(arm, measured, tmp_path, blocks):
    """Units, a comment and a quoted cell mid-file (the exact path), a chunk that is not a divisor of the rows."""
    lines = _lines(arm, *measured, mm=True)
    lines.insert(60, "# a comment among the rows")
    lines[100] = lines[100].replace(",", ',"', 1).replace(",", '",', 2).replace('",', ",", 1)  # one quoted cell
    path = _write(tmp_path, lines)
    whole, report = read_csv(path, arm)
    stream = stream_csv(path, arm, chunk=CHUNK)
    chunks = _chunks(stream)
    assert [len(c) for c in chunks] == [CHUNK] * (N // CHUNK) + [N % CHUNK]
    assert np.array_equal(np.vstack([c.q for c in chunks]), whole.q)
    assert np.array_equal(np.vstack([c.position for c in chunks]), whole.position)
    assert sum((c.meta["rows"] for c in chunks), []) == whole.meta["rows"]
    assert stream.report is not None and stream.report.to_dict() == report.to_dict()
    again = _chunks(stream)  # a second pass: the same bytes
    assert all(a.q.tobytes() == b.q.tobytes() and a.position.tobytes() == b.position.tobytes()
               for a, b in zip(chunks, again))  # fmt: skip


def _bad(lines, at, fault):
    """Line ``at`` (an index of ``lines``: the file's line ``at + 1``) with ``fault``."""
    cells = lines[at].split(",")
    if fault == "text cell":
        cells[3] = "abc"
    elif fault == "cell count":
        cells = cells[:-1]
    elif fault == "joint limit":
        cells[1] = "9.5"  # shoulder_2 far beyond its limits
    else:  # the joint values of the file's line 6, in the first chunk
        cells[:7] = lines[5].split(",")[:7]
    return ",".join(cells)


FAULTS = ["text cell", "cell count", "joint limit", "repeat of chunk 1"]


@pytest.mark.parametrize("fault", FAULTS)
def test_a_bad_row_in_chunk_3_is_refused_as_the_whole_file_reader_refuses_it(arm, measured, tmp_path, fault, blocks):
    lines = _lines(arm, *measured)
    lines[57] = _bad(lines, 57, fault)  # line 58 of the file, data row 57: the third chunk
    path = _write(tmp_path, lines)
    with pytest.raises(DataError) as whole:
        read_csv(path, arm)
    assert ": row 58: " in str(whole.value)
    handed = []
    with pytest.raises(DataError) as streamed:
        for c in stream_csv(path, arm, chunk=CHUNK)():
            handed.append(len(c))
    assert str(streamed.value) == str(whole.value)
    assert handed == [CHUNK, CHUNK]  # the two chunks before it, then the refusal: not skipped


def test_dropped_rows_are_listed_as_the_whole_file_reader_lists_them(arm, measured, tmp_path, blocks):
    lines = _lines(arm, *measured)
    for at, fault in zip((57, 90, 130, 200), FAULTS):
        lines[at] = _bad(lines, at, fault)
    path = _write(tmp_path, lines)
    whole, report = read_csv(path, arm, drop_invalid=True)
    stream = stream_csv(path, arm, chunk=CHUNK, drop_invalid=True)
    chunks = _chunks(stream)
    assert [d["row"] for d in report.dropped] == [58, 91, 131, 201] and stream.report is not None
    assert stream.report.to_dict() == report.to_dict()
    assert np.array_equal(np.vstack([c.q for c in chunks]), whole.q)
    assert sum(len(c) for c in chunks) == N - 4


def test_whole_column_checks_at_the_end_of_the_pass(arm, measured, tmp_path, monkeypatch):
    """Degrees read as radians and millimetres read as metres: the whole-file reader's messages, after the
    last chunk; a units line after streamed rows and a plane file are refused naming why."""
    q, y = measured
    path = _write(tmp_path, _lines(arm, *measured, mm=True)[1:])  # no units line: degrees read as radians
    with pytest.raises(DataError) as whole:
        read_csv(path, arm, joint_limits="ignore", max_position=1e9)
    with pytest.raises(DataError) as streamed:
        _chunks(stream_csv(path, arm, chunk=CHUNK, joint_limits="ignore", max_position=1e9))
    assert "look like degrees" in str(whole.value) and str(streamed.value) == str(whole.value)
    path = _write(tmp_path, _lines(arm, q, y * 1e3))
    with pytest.raises(DataError) as whole:
        read_csv(path, arm)
    with pytest.raises(DataError) as streamed:
        _chunks(stream_csv(path, arm, chunk=CHUNK))
    assert "look like millimetres" in str(whole.value) and str(streamed.value) == str(whole.value)
    late = _lines(arm, q, y * 1e3)
    late.insert(100, "# units: length=mm")
    path = _write(tmp_path, late)  # one read block: the units line is met before any chunk, and holds for all
    assert np.array_equal(
        np.vstack([c.position for c in _chunks(stream_csv(path, arm))]), read_csv(path, arm)[0].position
    )
    monkeypatch.setattr("robotcal.io._table._BLOCK", 3001)  # a few rows per block: met after chunks went out
    with pytest.raises(DataError, match=r"line 101: a '# units:' line \(length=mm\) after data rows"):
        _chunks(stream_csv(path, arm, chunk=CHUNK))
    planes = ["plane," + late[0], "1," + late[1]]  # refused at the header
    with pytest.raises(DataError, match="a streamed file holds points only"):
        _chunks(stream_csv(_write(tmp_path, planes), arm))
    with pytest.raises(DataError, match="chunk= must be a positive number of rows"):
        stream_csv(path, arm, chunk=0)


def test_a_streamed_chunked_fit_is_identify(arm, measured, tmp_path):
    """d1..d7 and the tool point: d7 and tool_z move the point alike, so both hold tool_z at nominal."""
    path = _write(tmp_path, _lines(arm, *measured, mm=True))
    names = "d*,tool_x,tool_y,tool_z"
    whole, _ = read_csv(path, arm)
    with pytest.raises(DataError, match="cannot determine every one of d1, .*tool_z"):
        identify_chunked(arm, stream_csv(path, arm, chunk=CHUNK), names)
    fit = identify_chunked(arm, stream_csv(path, arm, chunk=CHUNK), names, unidentifiable="reduce")
    ref = identify(arm, whole, names, prior="off")
    assert fit.status == ("converged",) and list(fit.names) == ref.names and ref.unidentifiable == ["tool_z"]
    np.testing.assert_allclose(fit.identified[0], ref.identified, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.std[0], ref.std, rtol=1e-9)
    assert abs(fit.identified[0][2] - (arm.parameters[arm.parameter_index("d3")] + 1e-3)) < 2e-5  # the truth


def _run(capsys, *argv):
    from robotcal.apps.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_identify_chunk_poses_is_identify_and_writes_the_same_bytes(arm, measured, tmp_path, capsys):
    """The streamed command line (3 chunks of 100) against the in-memory identify of the same options."""
    import json

    from robotcal.io import load_model

    path = _write(tmp_path, _lines(arm, *measured, mm=True))
    fit = ["identify", "--model", "paper-arm", "--data", path, "--params", "d*", "--frame", "known",
           "--holdout", "0", "--prior", "off", "--quiet"]  # fmt: skip
    assert _run(capsys, *fit, "--out", tmp_path / "whole")[0] == 0
    for out in ("s1", "s2"):
        assert _run(capsys, *fit, "--chunk-poses", 100, "--out", tmp_path / out)[0] == 0
    whole = json.loads((tmp_path / "whole" / "result.json").read_text())
    streamed = json.loads((tmp_path / "s1" / "result.json").read_text())
    assert [p["name"] for p in streamed["parameters"]] == [p["name"] for p in whole["parameters"]]
    assert streamed["unidentifiable"] == whole["unidentifiable"] == ["tool_z"]
    for a, b in zip(streamed["parameters"], whole["parameters"]):
        assert abs(a["identified"] - b["identified"]) <= 1e-12 and abs(a["std"] / b["std"] - 1) < 1e-9
    calibrated = [load_model(tmp_path / d / "calibrated.yaml").parameters for d in ("whole", "s1")]
    np.testing.assert_allclose(calibrated[1], calibrated[0], rtol=0, atol=1e-12)
    assert streamed["streamed"] == {"chunk_poses": 100, "passes": streamed["iterations"] + 1, "poses": N}
    assert any("a streamed fit" in w for w in streamed["warnings"])  # what it does not do, stated
    for name in ("result.json", "calibrated.yaml", "manifest.json"):
        assert (tmp_path / "s1" / name).read_bytes() == (tmp_path / "s2" / name).read_bytes()
    code, shown, _ = _run(capsys, *fit[:-1], "--chunk-poses", 100, "--out", tmp_path / "s3")  # not --quiet
    assert code == 0 and f"{N} rows read, {N} poses used, 0 dropped" in " ".join(shown.split())


@pytest.mark.slow
def test_validate_and_report_read_a_streamed_result(arm, measured, tmp_path, capsys):
    """validate: the streamed result's calibrated model on other poses, against the nominal robot (its before
    model, stated), to identify's figures; report: what the folder holds and what a streamed fit does not
    compute; compensate (which needs frames_only.yaml) refuses it by name (exit 2)."""
    import html
    import json

    from robotcal.io import load_model
    from robotcal.kinematics import forward_kinematics
    from robotcal.workflow import NOT_COMPUTED

    fit = ["identify", "--model", "paper-arm", "--data", _write(tmp_path, _lines(arm, *measured)), "--params",
           "d*", "--frame", "known", "--holdout", "0", "--prior", "off", "--quiet"]  # fmt: skip
    assert _run(capsys, *fit, "--chunk-poses", 100, "--out", tmp_path / "s")[0] == 0
    q = candidate_poses(arm, 40, seed=11)  # other poses of the same arm (d3 +1 mm, tool_x +2 mm)
    truth = arm.parameters.copy()
    truth[arm.parameter_index("d3")] += 1e-3
    truth[arm.parameter_index("tool_x")] += 2e-3
    y = stacked_positions(arm, q[None], truth[None])[0][0] + np.random.default_rng(6).normal(0, 2e-5, (40, 3))
    held = _write(tmp_path, _lines(arm, q, y), "held.csv")
    code, shown, _ = _run(capsys, "validate", "--result", tmp_path / "s", "--data", held)
    assert code == 0 and "before: the nominal robot" in " ".join(shown.split())
    v = json.loads((tmp_path / "s" / "validation.json").read_text())
    rms = lambda m: np.sqrt(np.mean(np.sum((forward_kinematics(m, q)[:, :3, 3] - y) ** 2, 1))) * 1e3  # noqa: E731
    calibrated = load_model(tmp_path / "s" / "calibrated.yaml")
    assert abs(v["after_mm"]["rms"] - rms(calibrated)) < 1e-9 and v["after_mm"]["rms"] < 0.05
    assert abs(v["before_mm"]["rms"] - rms(arm)) < 1e-9 and v["verdict"] == "better"  # before: the nominal robot
    assert "nominal robot" in v["before_model"] and v["frame"]["result_rule"] == "known"
    assert _run(capsys, "report", tmp_path / "s", "--quiet")[0] == 0
    page = (tmp_path / "s" / "report.html").read_text()
    assert "What a streamed fit does not compute" in page and all(html.escape(x) in page for x in NOT_COMPUTED)
    assert "Validation on other data (40 poses)" in page and "before (nominal)" in page and ">d3<" in page
    code, _, err = _run(capsys, "compensate", "--result", tmp_path / "s", "--targets", held, "--out", tmp_path / "c")
    assert code == 2 and "a streamed result (robotcal identify --chunk-poses)" in err and "frames_only.yaml" in err


def test_identify_chunk_poses_refuses_what_it_cannot_do(arm, measured, tmp_path, capsys):
    lines = _lines(arm, *measured)
    path = _write(tmp_path, lines)
    code, _, err = _run(capsys, "identify", "--model", "paper-arm", "--data", path, "--chunk-poses", 50, "--out",
                        tmp_path / "r")  # fmt: skip
    assert code == 2 and "it needs --frame known" in err and "--params NAMES" in err and "--prior off" in err
    lines[57] = _bad(lines, 57, "joint limit")
    path = _write(tmp_path, lines, "bad.csv")
    fit = ["identify", "--model", "paper-arm", "--data", path, "--params", "d*", "--frame", "known",
           "--holdout", "0", "--prior", "off", "--chunk-poses", 25, "--out", tmp_path / "r"]  # fmt: skip
    code, _, err = _run(capsys, *fit)
    assert code == 2 and "row 58: column 'shoulder_2'" in err and "Traceback" not in err
    assert not (tmp_path / "r" / "result.json").exists()
    code, _, err = _run(capsys, *fit[:-4], "--chunk-poses", 0, "--out", tmp_path / "r")
    assert code == 2 and "--chunk-poses must be a positive number of poses, got 0" in err


def test_spilled_passes_replay_the_first_and_a_changed_file_is_refused(arm, measured, tmp_path, monkeypatch):
    path = _write(tmp_path, _lines(arm, *measured, mm=True))
    stream = stream_csv(path, arm, chunk=CHUNK, spill=True)
    first = _chunks(stream)
    monkeypatch.setattr("robotcal.io._stream._TableReader", None)  # a later pass does not parse the CSV again
    again = _chunks(stream)
    assert len(again) == len(first) and all(
        a.q.tobytes() == b.q.tobytes() and a.position.tobytes() == b.position.tobytes() and a.meta == b.meta
        for a, b in zip(first, again)
    )
    monkeypatch.undo()
    plain = stream_csv(path, arm, chunk=CHUNK)
    _chunks(plain)
    with open(path, "a") as f:
        f.write("0,0,0,0,0,0,0,1,1,1\n")
    for s in (stream, plain):
        with pytest.raises(DataError, match="the file changed since the first pass over it"):
            _chunks(s)
    stream.close()


def test_orientations_and_a_repeat_with_a_bad_quaternion(arm, measured, tmp_path):
    """A file with qw, qx, qy, qz: the chunks' orientations are the whole file's; a row of chunk 3 that repeats a
    pose of chunk 1 with a quaternion off unit norm is refused as the repeat, as the whole-file reader refuses it."""
    q, y = measured
    quat = np.random.default_rng(2).normal(size=(N, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    lines = [",".join([*arm.joint_names, "x", "y", "z", "qw", "qx", "qy", "qz"])]
    lines += [",".join(f"{v:.17g}" for v in r) for r in np.hstack([q, y, quat])]
    path = _write(tmp_path, lines)
    whole, report = read_csv(path, arm)
    chunks = _chunks(stream_csv(path, arm, chunk=CHUNK))
    assert np.array_equal(np.vstack([c.orientation for c in chunks]), whole.orientation)
    cells = lines[57].split(",")
    cells[:7], cells[-1] = lines[5].split(",")[:7], "0.9"  # the pose of line 6, and a quaternion of norm > 1
    lines[57] = ",".join(cells)
    path = _write(tmp_path, lines, "bad.csv")
    with pytest.raises(DataError) as whole_error:
        read_csv(path, arm)
    with pytest.raises(DataError) as streamed:
        _chunks(stream_csv(path, arm, chunk=CHUNK))
    assert "row 58: the joint values repeat row 6" in str(whole_error.value)
    assert str(streamed.value) == str(whole_error.value)


def test_a_temperature_in_degrees_celsius_is_refused_with_the_whole_columns_lowest(arm, measured, tmp_path):
    """Read in K by default, a temperature column below 100 K is degrees Celsius: the message names the file's
    lowest value (in the last chunk here), not a chunk's."""
    q, y = measured
    t = np.linspace(40.0, 20.0, N)  # degrees Celsius without their unit; the lowest in the last chunk
    lines = [",".join([*arm.joint_names, "x", "y", "z", "temperature"])]
    lines += [",".join(f"{v:.17g}" for v in r) for r in np.hstack([q, y, t[:, None]])]
    path = _write(tmp_path, lines)
    with pytest.raises(DataError) as whole:
        read_csv(path, arm)
    with pytest.raises(DataError) as streamed:
        _chunks(stream_csv(path, arm, chunk=CHUNK))
    assert "holds 20, read in K" in str(whole.value) and str(streamed.value) == str(whole.value)
    lines.insert(0, "# units: temperature=degC")
    path = _write(tmp_path, lines, "celsius.csv")
    chunks = _chunks(stream_csv(path, arm, chunk=CHUNK))
    whole_data, _ = read_csv(path, arm)
    assert np.array_equal(
        np.concatenate([c.covariates["temperature"] for c in chunks]), whole_data.covariates["temperature"]
    )
