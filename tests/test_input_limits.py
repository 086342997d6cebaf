"""Bounded, strict input (issue 8): every input path refuses what is not a regular file, every
read is bounded, cells are plain ASCII decimals, columns serve once, units lines agree.

Each case that used to hang or exhaust memory ends here because of the library's own limits;
``_bounded`` only turns a regression into a failure (SIGALRM) instead of a hung test run.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from robotcal import forward_kinematics, load_builtin, load_model
from robotcal.apps.cli import main
from robotcal.core import (
    MAX_COLUMNS,
    MAX_DEPTH,
    MAX_LINE_BYTES,
    DataError,
    Limits,
    ModelError,
    RobotcalError,
    raised_limits,
)
from robotcal.io import load_robot, read_csv, read_measurements, read_native, read_poses, write_native, write_poses
from robotcal.measure import Measurements

MODEL = load_builtin("kuka-iiwa14")
JOINTS = list(MODEL.joint_names)
HEADER = ",".join(JOINTS + ["x", "y", "z"])
Q = np.random.default_rng(0).uniform(-1, 1, size=(12, 7))
P = forward_kinematics(MODEL, Q)[:, :3, 3]
BODY = [",".join(f"{v:.17g}" for v in np.concatenate([q, p])) for q, p in zip(Q, P)]

URDF = """<robot name="two">
  <link name="base"/><link name="l1"/><link name="l2"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""
MJCF = """<mujoco model="two"><worldbody>
  <body name="l1" pos="0 0 0.3"><joint name="j1" axis="0 0 1" range="-3 3"/><geom size="0.05" mass="1"/>
    <body name="l2" pos="0.4 0 0"><joint name="j2" axis="0 1 0" range="-3 3"/><geom size="0.05" mass="1"/></body>
  </body></worldbody></mujoco>
"""


@contextlib.contextmanager
def _bounded(seconds: float = 20.0):
    """Fail (not hang) if the library's limits regress; the limits themselves end each case."""

    def alarm(*_):
        raise AssertionError(f"no answer within {seconds} s: a read is not bounded")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _csv(tmp_path: Path, lines: list[str], name: str = "m.csv") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def _one_line(capsys, argv, pattern):
    code = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    lines = [l for l in err.splitlines() if l.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("robotcal: error: ") and "Traceback" not in err, err
    assert re.search(pattern, lines[0]), lines[0]
    return lines[0]


# ----------------------------------------------------------------------------- strict numbers


@pytest.mark.parametrize(
    "cell,reason",
    [
        ("1_0", "is not a number"),  # Python's digit separator: float() reads 10
        ("\u0661\u0660", "is not a number"),  # Arabic-Indic digits: float() reads 10
        ("\uff11.5", "is not a number"),  # a fullwidth digit
        ("\u00a01.5", "is not a number"),  # a no-break space around it
        ("0x1", "is not a number"),
        ("1.5f", "is not a number"),
        ("nan", "is not finite"),
        ("-Infinity", "is not finite"),
        ("1e400", "is not finite"),
    ],
)
def test_a_cell_must_be_a_plain_ascii_decimal(tmp_path, cell, reason):
    cells = BODY[3].split(",")
    cells[8] = cell  # column 'y' of the 4th data row, line 5
    p = _csv(tmp_path, [HEADER] + BODY[:3] + [",".join(cells)] + BODY[4:])
    with pytest.raises(DataError) as e:
        read_csv(p, MODEL)
    assert str(e.value).startswith(f"{p}: row 5: column 'y': ") and reason in str(e.value), str(e.value)
    report = read_csv(p, MODEL, drop_invalid=True)[1]
    assert [d["row"] for d in report.dropped] == [5] and report.used == 11


def test_plain_forms_are_read_exactly(tmp_path):
    forms = ["+0.25", "0.25", ".25", "25e-2", "2.5E-1", " 0.25 ", "0.250000000000000000000001"]
    lines = [HEADER]
    for k, f in enumerate(forms):
        cells = BODY[k].split(",")
        cells[8] = f
        lines.append(",".join(cells))
    data, _ = read_csv(_csv(tmp_path, lines), MODEL)
    np.testing.assert_array_equal(data.position[:, 1], np.full(len(forms), 0.25))


# ----------------------------------------------------------------------------- columns and units


@pytest.mark.parametrize(
    "opts,pattern",
    [
        ({"position": ["x", "x", "z"]}, r"column 'x' is used twice in the position"),
        ({"joints": JOINTS[:6] + [JOINTS[0]]}, r"column 'iiwa_joint_1' is used twice in the joints"),
        ({"joints": JOINTS[:6] + ["x"]}, r"column 'x' is used for both the joints and the position"),
        (
            {"position": ["x", "y", "iiwa_joint_7"]},
            r"column 'iiwa_joint_7' is used for both the joints and the position",
        ),
        ({"orientation": ["y", "x", "z"]}, r"column 'y' is used for both the position and the orientation"),
    ],
)
def test_a_column_serves_once(tmp_path, opts, pattern):
    p = _csv(tmp_path, [HEADER] + BODY)
    with pytest.raises(DataError, match=pattern) as e:
        read_csv(p, MODEL, **opts)
    assert str(p) in str(e.value)


def test_columns_found_by_default_names_are_not_taken_twice(tmp_path):
    # A joint column named 't' is not also read as the time; explicit naming still refuses it.
    header = HEADER.replace("iiwa_joint_7", "t")
    p = _csv(tmp_path, [header] + BODY)
    joints = JOINTS[:6] + ["t"]
    data, report = read_csv(p, MODEL, joints=joints)
    assert data.time is None and report.columns["joints"][-1] == "t"
    np.testing.assert_array_equal(data.q, Q)


def test_cli_position_x_x_z_exits_2(tmp_path, capsys):
    p = _csv(tmp_path, [HEADER] + BODY)
    _one_line(
        capsys,
        ["identify", "--model", "kuka-iiwa14", "--data", p, "--position", "x,x,z", "--out", tmp_path / "o"],
        r"m\.csv: column 'x' is used twice in the position",
    )
    assert not (tmp_path / "o" / "result.json").exists()


def test_contradictory_units_lines_name_both(tmp_path):
    mm = [HEADER] + [
        ",".join(c if k < 7 else f"{float(c) * 1e3:.17g}" for k, c in enumerate(b.split(","))) for b in BODY
    ]
    p = _csv(tmp_path, ["# units: length=mm", "# device: tracker", "# units: length=m angle=rad"] + mm)
    with pytest.raises(DataError, match=r"c\.csv: line 3: length unit 'm' contradicts line 1, which declares 'mm'"):
        read_csv(p.rename(tmp_path / "c.csv"), MODEL)
    late = _csv(tmp_path, ["# units: angle=rad"] + mm[:5] + ["# units: angle=deg"] + mm[5:], "late.csv")
    with pytest.raises(DataError, match=r"late\.csv: line 7: angle unit 'deg' contradicts line 1"):
        read_csv(late, MODEL)
    one = _csv(tmp_path, ["# units: length=mm angle=rad length=m"] + mm, "one.csv")
    with pytest.raises(DataError, match=r"one\.csv: line 1: length unit 'm' contradicts 'mm' on the same line"):
        read_csv(one, MODEL)
    same = _csv(tmp_path, ["# units: length=mm", "# units: length=mm angle=rad"] + mm, "same.csv")
    data, report = read_csv(same, MODEL)  # an identical repeat is accepted
    assert report.units == {"length": "mm", "angle": "rad"}
    np.testing.assert_allclose(data.position, P, rtol=1e-15)


# ----------------------------------------------------------------------------- not a regular file


def _inputs(tmp_path: Path) -> dict[str, tuple]:
    """Every input path: the reader, the error type and the suffix it dispatches on."""
    return {
        "csv": (lambda p: read_csv(p, MODEL), DataError, ".csv"),
        "npz": (lambda p: read_native(p, MODEL), DataError, ".npz"),
        "poses": (lambda p: read_poses(p, MODEL), DataError, ".csv"),
        "yaml": (lambda p: load_model(p), ModelError, ".yaml"),
        "urdf": (lambda p: load_robot(p), ModelError, ".urdf"),
        "mjcf": (lambda p: load_robot(p), ModelError, ".xml"),
    }


@pytest.mark.parametrize("kind", ["csv", "npz", "poses", "yaml", "urdf", "mjcf"])
def test_a_fifo_without_writer_is_refused_at_once(tmp_path, kind):
    read, err, suffix = _inputs(tmp_path)[kind]
    fifo = tmp_path / f"pipe{suffix}"
    os.mkfifo(fifo)
    t0 = time.perf_counter()
    with _bounded(), pytest.raises(err, match=r"pipe\.\w+: a FIFO \(named pipe\), not a regular file; refused"):
        read(fifo)
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("kind", ["csv", "npz", "poses", "yaml", "urdf", "mjcf"])
@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_devices_and_directories_are_refused(tmp_path, kind, device):
    read, err, suffix = _inputs(tmp_path)[kind]
    with _bounded(), pytest.raises(err, match="a character device, not a regular file; refused"):
        read(device)
    d = tmp_path / f"dir{suffix}"
    d.mkdir()
    with _bounded(), pytest.raises(err, match=r"dir\.\w+: a directory, not a regular file"):
        read(d)


def test_cli_refuses_dev_zero_and_a_fifo(tmp_path, capsys):
    os.mkfifo(tmp_path / "arm.yaml")
    with _bounded():
        _one_line(
            capsys,
            ["identify", "--model", "kuka-iiwa14", "--data", "/dev/zero", "--out", tmp_path / "o"],
            r"/dev/zero: a character device, not a regular file",
        )
        _one_line(
            capsys,
            ["identify", "--model", tmp_path / "arm.yaml", "--data", "/dev/zero", "--out", tmp_path / "o"],
            r"arm\.yaml: a FIFO",
        )
        _one_line(
            capsys,
            ["simulate", "--model", "ur5e", "--poses", "/dev/urandom", "--out", tmp_path / "x.npz"],
            r"/dev/urandom: a character device",
        )


# ----------------------------------------------------------------------------- permission denied


def _files(tmp_path: Path) -> dict[str, Path]:
    data = Measurements(Q, P)
    files = {
        "csv": _csv(tmp_path, [HEADER] + BODY, "m.csv"),
        "npz": write_native(tmp_path / "m.npz", data, MODEL),
        "poses": write_poses(tmp_path / "p.csv", Q, MODEL),
        "yaml": tmp_path / "arm.yaml",
        "urdf": tmp_path / "arm.urdf",
        "mjcf": tmp_path / "arm.xml",
    }
    from robotcal.io import builtin_path

    files["yaml"].write_text(builtin_path("paper-arm").read_text())
    files["urdf"].write_text(URDF)
    files["mjcf"].write_text(MJCF)
    return files


@pytest.mark.parametrize("kind", ["csv", "npz", "poses", "yaml", "urdf", "mjcf"])
def test_permission_denied_is_one_line(tmp_path, monkeypatch, kind):
    read, err, _ = _inputs(tmp_path)[kind]
    path = _files(tmp_path)[kind]
    read(path)  # readable: the file itself is good
    real_open = os.open

    def deny(p, *a, **k):
        if os.fspath(p) == str(path):
            raise PermissionError(13, "Permission denied", str(p))
        return real_open(p, *a, **k)

    monkeypatch.setattr(os, "open", deny)
    with pytest.raises(err) as e:
        read(path)
    assert str(e.value) == f"{path}: cannot read the {_what(kind)}: permission denied"


def _what(kind: str) -> str:
    return {
        "csv": "measurement file",
        "npz": "measurement file",
        "poses": "poses file",
        "yaml": "model file",
        "urdf": "URDF file",
        "mjcf": "MJCF file",
    }[kind]


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a chmod 000 file; the monkeypatched variant covers it")
def test_chmod_000_is_one_line(tmp_path, capsys):
    files = _files(tmp_path)
    for p in files.values():
        p.chmod(0)
    _one_line(
        capsys,
        ["identify", "--model", files["urdf"], "--data", files["npz"], "--out", tmp_path / "o"],
        "arm.urdf: cannot read the URDF file: permission denied",
    )
    _one_line(
        capsys,
        ["identify", "--model", "kuka-iiwa14", "--data", files["csv"], "--out", tmp_path / "o"],
        "m.csv: cannot read the measurement file: permission denied",
    )


def test_cli_permission_denied_exits_2(tmp_path, capsys, monkeypatch):
    files = _files(tmp_path)
    real_open = os.open
    denied = {str(files["mjcf"]), str(files["poses"])}
    monkeypatch.setattr(
        os,
        "open",
        lambda p, *a, **k: (
            (_ for _ in ()).throw(PermissionError(13, "Permission denied"))
            if os.fspath(p) in denied
            else real_open(p, *a, **k)
        ),
    )
    _one_line(
        capsys,
        ["identify", "--model", files["mjcf"], "--data", files["npz"], "--out", tmp_path / "o"],
        r"arm\.xml: cannot read the MJCF file: permission denied",
    )
    _one_line(
        capsys,
        ["simulate", "--model", "kuka-iiwa14", "--poses", files["poses"], "--out", tmp_path / "x.npz"],
        r"p\.csv: cannot read the poses file: permission denied",
    )


# ----------------------------------------------------------------------------- sizes, lines, columns


def test_a_50_mb_line_is_refused_fast(tmp_path):
    p = tmp_path / "long.csv"
    with open(p, "wb") as f:
        f.write((HEADER + "\n" + BODY[0] + "\n").encode())
        f.write(b"1," * (25 * 2**20))
    t0 = time.perf_counter()
    with (
        _bounded(),
        pytest.raises(DataError, match=rf"long\.csv: line 3: longer than the limit of {MAX_LINE_BYTES} bytes"),
    ):
        read_csv(p, MODEL)
    assert time.perf_counter() - t0 < 3.0


def test_file_size_limit_and_how_to_raise_it(tmp_path, monkeypatch):
    p = _csv(tmp_path, [HEADER] + BODY)
    size = p.stat().st_size
    with pytest.raises(
        DataError, match=rf"m\.csv: {size} bytes, more than the limit of 1000 bytes .*ROBOTCAL_MAX_DATA_BYTES"
    ):
        read_csv(p, MODEL, limits=Limits(max_data_bytes=1000))
    monkeypatch.setenv("ROBOTCAL_MAX_DATA_BYTES", "1000")
    with pytest.raises(DataError, match="more than the limit of 1000 bytes"):
        read_measurements(p, MODEL)
    with raised_limits(max_data_bytes=size):  # exactly the size: accepted
        assert len(read_csv(p, MODEL)[0]) == 12
    for bad in ("lots", "0", "-5"):
        monkeypatch.setenv("ROBOTCAL_MAX_DATA_BYTES", bad)
        with pytest.raises(RobotcalError, match=f"ROBOTCAL_MAX_DATA_BYTES='{bad}' is not a positive integer"):
            read_csv(p, MODEL)
    monkeypatch.delenv("ROBOTCAL_MAX_DATA_BYTES")
    big = tmp_path / "big.urdf"
    big.write_text(URDF.replace("</robot>", "<!--" + "x" * 5000 + "--></robot>"))
    with pytest.raises(ModelError, match=r"big\.urdf: \d+ bytes, more than the limit of 4096 bytes for a URDF file"):
        load_robot(big, limits=Limits(max_model_bytes=4096))
    assert load_robot(big, limits=Limits(max_model_bytes=10_000)).n_joints == 2


def test_a_40000_column_header_is_handled_in_well_under_a_second(tmp_path):
    cols = [f"c{k}" for k in range(40_000)]
    wide = _csv(tmp_path, [",".join(cols), ",".join("0" * 40_000)], "wide.csv")
    t0 = time.perf_counter()
    with pytest.raises(DataError, match=rf"wide\.csv: line 1: 40000 columns, more than the limit of {MAX_COLUMNS}"):
        read_csv(wide, MODEL)
    dup = _csv(tmp_path, [",".join(cols + ["c17"]), ",".join("0" * 40_001)], "dup.csv")
    with raised_limits(max_columns=50_000):
        with pytest.raises(DataError, match=r"dup\.csv: line 1: column 'c17' appears twice in the header"):
            read_csv(dup, MODEL)
        with pytest.raises(DataError, match=r"no joint columns; expected .*\(columns: c0, c1, .*\(40000 columns\)\)"):
            read_csv(wide, MODEL)
    assert time.perf_counter() - t0 < 1.0


def test_npz_bombs_and_pickles_are_refused(tmp_path):
    p = tmp_path / "bomb.npz"
    np.savez_compressed(p, q=np.zeros((200_000, 7)), position=np.zeros((200_000, 3)), meta=np.array("{}"))
    assert p.stat().st_size < 100_000
    with pytest.raises(DataError, match=r"bomb\.npz: the arrays hold more than the limit of 1000000 bytes"):
        read_native(p, MODEL, limits=Limits(max_data_bytes=1_000_000))
    obj = tmp_path / "obj.npz"
    np.savez(obj, q=np.array([object()], dtype=object))
    with pytest.raises(DataError, match=r"obj\.npz: entry 'q.npy' holds Python objects"):
        read_native(obj, MODEL)
    (tmp_path / "text.npz").write_text("not a zip\n")
    with pytest.raises(DataError, match=r"text\.npz: not a readable \.npz file"):
        read_native(tmp_path / "text.npz", MODEL)


# ----------------------------------------------------------------------------- YAML and XML


def _yaml(tmp_path: Path, text: str, name: str = "arm.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_a_2_kb_anchor_bomb_is_refused_fast(tmp_path):
    lines = ['a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, 10):
        prev, cur = chr(96 + k), chr(97 + k)
        lines.append(f"{cur}: &{cur} [{', '.join([f'*{prev}'] * 9)}]")
    text = "\n".join(lines) + "\nname: bomb\njoints: [*j]\n"
    assert len(text) < 2048
    p = _yaml(tmp_path, text)
    t0 = time.perf_counter()
    with (
        _bounded(),
        pytest.raises(ModelError, match=r"arm\.yaml: line \d+: more than 100000 YAML nodes once aliases are expanded"),
    ):
        load_model(p)
    assert time.perf_counter() - t0 < 1.0
    with pytest.raises(ModelError, match="recursive alias"):
        load_model(_yaml(tmp_path, "name: &n [x, *n]\n", "rec.yaml"))


def test_deep_yaml_and_a_5001_digit_integer_are_one_line_errors(tmp_path, capsys):
    deep = _yaml(tmp_path, "[" * 100_000 + "]" * 100_000, "deep.yaml")
    with _bounded():
        _one_line(
            capsys,
            ["identify", "--model", deep, "--data", "x.csv", "--out", tmp_path / "o"],
            rf"deep\.yaml: (line 1: YAML nesting deeper than the limit of {MAX_DEPTH}"
            r"|not valid YAML \(.*exceeded maximum nesting depth)",
        )  # libyaml stops at 1000 by itself
    from robotcal.io import builtin_path

    doc = builtin_path("paper-arm").read_text()
    digits = "9" * 5001
    big = _yaml(tmp_path, re.sub(r"(?m)^(\s*d: )\S+", lambda m: m.group(1) + digits, doc, count=1), "big.yaml")
    line = _one_line(
        capsys,
        ["identify", "--model", big, "--data", "x.csv", "--out", tmp_path / "o"],
        r"big\.yaml: joints\[1\]\.d: value is not finite \('9999.*\(5001 characters\) is beyond the float range\)",
    )
    assert len(line) < 300
    with (
        raised_limits(max_depth=200_001),  # raised: the parser's own bound then stops it, still one line
        pytest.raises(
            ModelError, match=r"deep\.yaml: not (a valid description \(RecursionError|valid YAML \(.*nesting)"
        ),
    ):
        load_model(deep)


@pytest.mark.parametrize(
    "text,value", [("d: 1_0", "'1_0'"), ("d: 1:30", "'1:30'"), ("d: 0x1F", "'0x1F'"), ("d: '\u0661'", "'\u0661'")]
)
def test_yaml_numbers_are_plain_decimals(tmp_path, text, value):
    from robotcal.io import builtin_path

    doc = builtin_path("paper-arm").read_text()
    p = _yaml(tmp_path, re.sub(r"(?m)^(\s*)d: \S+", lambda m: m.group(1) + text, doc, count=1))
    with pytest.raises(ModelError, match=rf"joints\[1\]\.d: expected a number, got {re.escape(value)}"):
        load_model(p)
    # YAML 1.1 would read 010 as octal 8; it is the decimal 10 here, as anyone reading the file means
    m = load_model(
        _yaml(tmp_path, re.sub(r"(?m)^(\s*)d: \S+", lambda m: m.group(1) + "d: 010", doc, count=1), "o.yaml")
    )
    assert m.joints[0].d == pytest.approx(10.0 * (1e-3 if "length: mm" in doc else 1.0))


def test_deep_and_large_xml_is_refused(tmp_path):
    n = 100_000
    deep = tmp_path / "deep.urdf"
    deep.write_text("<robot name='r'>" + "<a>" * n + "</a>" * n + "</robot>")
    with (
        _bounded(),
        pytest.raises(ModelError, match=rf"deep\.urdf: <a> is nested {MAX_DEPTH + 1} elements deep, beyond the limit"),
    ):
        load_robot(deep)
    mj = tmp_path / "deep.xml"
    mj.write_text("<mujoco><worldbody>" + "<body>" * 200 + "</body>" * 200 + "</worldbody></mujoco>")
    with _bounded(), pytest.raises(ModelError, match=r"deep\.xml: <body> is nested \d+ elements deep"):
        load_robot(mj)
    ok = tmp_path / "ok.urdf"
    ok.write_text(URDF)
    assert load_robot(ok).n_joints == 2


# ----------------------------------------------------------------------------- the fast path is exact


def test_vectorised_and_line_by_line_paths_agree(tmp_path):
    rng = np.random.default_rng(5)
    q = rng.uniform(-1, 1, size=(3000, 7))
    p = forward_kinematics(MODEL, q)[:, :3, 3]
    rows = [",".join(f"{v:.17g}" for v in np.concatenate([a, b])) for a, b in zip(q, p)]
    fast = _csv(tmp_path, ["# units: length=m", HEADER] + rows, "fast.csv")
    # A quoted cell in the last row sends its block through the exact, line-by-line path.
    cells = rows[-1].split(",")
    slow = _csv(
        tmp_path, ["# units: length=m", HEADER] + rows[:-1] + [",".join(cells[:-1] + [f'"{cells[-1]}"'])], "slow.csv"
    )
    a, ra = read_csv(fast, MODEL)
    b, rb = read_csv(slow, MODEL)
    np.testing.assert_array_equal(a.q, q)
    np.testing.assert_array_equal(a.position, p)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.position, b.position)
    assert a.meta["rows"] == b.meta["rows"] == list(range(3, 3003))
    # the same with CRLF line ends, a blank line and a text column: still every row, same values
    text = "x_label," + HEADER + "\r\n" + "\r\n".join(f"pose {k}," + r for k, r in enumerate(rows)) + "\r\n\r\n"
    c, _ = read_csv(_csv(tmp_path, [text], "crlf.csv"), MODEL)
    np.testing.assert_array_equal(c.position, p)
    assert c.meta["rows"][-1] == 3001


def test_errors_of_the_fast_path_name_row_and_column(tmp_path):
    rows = list(BODY)
    rows[7] = rows[7].replace(rows[7].split(",")[2], "4.0", 1)  # iiwa_joint_3 beyond 2.97 rad
    p = _csv(tmp_path, [HEADER] + rows)
    with pytest.raises(DataError, match=r"m\.csv: row 9: column 'iiwa_joint_3': 4 rad is outside the joint limits"):
        read_csv(p, MODEL)
    rows = list(BODY)
    rows[9] = ",".join(rows[9].split(",")[:7] + ["", "", ""])
    rows[10] = ",".join(rows[10].split(",")[:7] + ["1", "", "2"])
    data, report = read_csv(_csv(tmp_path, [HEADER] + rows, "e.csv"), MODEL, drop_invalid=True)
    assert report.dropped == [
        {"row": 11, "reason": "no marker position in this row"},
        {"row": 12, "reason": "column 'y' is empty but the marker's other coordinates are not"},
    ]
    assert len(data) == 10
    rows = list(BODY)
    rows[4] = ",".join(rows[4].split(",")[:1] + [""] + rows[4].split(",")[2:])
    with pytest.raises(DataError, match=r"row 6: column 'iiwa_joint_2': '' is not a number"):
        read_csv(_csv(tmp_path, [HEADER] + rows, "j.csv"), MODEL)


def test_files_an_mjcf_names_are_checked_before_mujoco_opens_them(tmp_path):
    body = MJCF.split("<worldbody>")[1]
    os.mkfifo(tmp_path / "inc.xml")
    (tmp_path / "a.xml").write_text('<mujoco model="a"><include file="inc.xml"/><worldbody>' + body)
    with (
        _bounded(),
        pytest.raises(ModelError, match=r"a\.xml: <include file='inc\.xml'>: .*inc\.xml is not a regular file"),
    ):
        load_robot(tmp_path / "a.xml")
    os.mkfifo(tmp_path / "tex.png")
    (tmp_path / "b.xml").write_text(
        '<mujoco model="b"><asset><texture name="t" type="2d" file="tex.png"/></asset><worldbody>' + body
    )
    with (
        _bounded(),
        pytest.raises(ModelError, match=r"b\.xml: <texture file='tex\.png'>: .*tex\.png is not a regular file"),
    ):
        load_robot(tmp_path / "b.xml")
    (tmp_path / "c.xml").write_text('<mujoco model="c"><include file="d.xml"/><worldbody>' + body)
    (tmp_path / "d.xml").write_text('<mujoco><include file="c.xml"/></mujoco>')
    with _bounded(), pytest.raises(ModelError, match=r"d\.xml: <include file='c\.xml'> closes an include cycle"):
        load_robot(tmp_path / "c.xml")
    (tmp_path / "e.xml").write_text('<mujoco model="e"><include file="f.xml"/><worldbody>' + body)
    (tmp_path / "f.xml").write_text("<mujoco><default><joint damping='0.1'/></default></mujoco>")
    assert load_robot(tmp_path / "e.xml").n_joints == 2  # a good include still loads


def test_a_block_with_comments_quotes_and_bad_rows_keeps_its_order(tmp_path):
    rows = list(BODY)
    rows[2] = ",".join(f'"{c}"' for c in rows[2].split(","))  # quoted: unquoted, then parsed with the rest
    rows[5] = rows[5].replace(rows[5].split(",")[0], "1_0", 1)  # bad: read alone, named, dropped
    lines = [HEADER] + rows[:4] + ["# a comment", ""] + rows[4:]
    p = _csv(tmp_path, lines)
    with pytest.raises(DataError, match=r"m\.csv: row 9: column 'iiwa_joint_1': '1_0' is not a number"):
        read_csv(p, MODEL)
    data, report = read_csv(p, MODEL, drop_invalid=True)
    want = [k for k in range(12) if k != 5]
    assert report.dropped[0]["row"] == 9 and len(report.dropped) == 1
    assert data.meta["rows"] == [2, 3, 4, 5, 8, 10, 11, 12, 13, 14, 15]
    np.testing.assert_array_equal(data.q, Q[want])
    np.testing.assert_array_equal(data.position, P[want])


@pytest.mark.parametrize("loader", range(len(__import__("robotcal.core._safe_io", fromlist=["_LOADERS"])._LOADERS)))
def test_both_yaml_parsers_bound_and_read_alike(tmp_path, monkeypatch, loader):
    from robotcal.core import _safe_io as safe_io
    from robotcal.io import builtin_path

    monkeypatch.setattr(safe_io, "_LOADERS", [safe_io._LOADERS[loader]])
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + k)}: &{chr(98 + k)} [{', '.join([f'*{chr(97 + k)}'] * 10)}]\n" for k in range(6)
    )
    with _bounded(), pytest.raises(ModelError, match=r"more than 100000 YAML nodes"):
        load_model(_yaml(tmp_path, bomb, "bomb.yaml"))
    with _bounded(), pytest.raises(ModelError, match=r"nesting deeper than the limit"):
        load_model(_yaml(tmp_path, "a:\n" + "".join(" " * (k + 1) + "- \n" for k in range(150)), "deep.yaml"))
    with pytest.raises(ModelError, match=r"joints\[1\]\.d: expected a number, got '1_0'"):
        load_model(
            _yaml(tmp_path, re.sub(r"(?m)^(\s*)d: \S+", r"\1d: 1_0", builtin_path("paper-arm").read_text(), count=1))
        )
    dup = "name: r\njoints:\n  - {theta: 0, d: 0.1, a: 0, alpha: 0, limits: [-1, 1], d: 0.2}\n"
    with pytest.raises(ModelError, match=r"dup\.yaml: line 3: key 'd' appears twice in a mapping \(first on line 3\)"):
        load_model(_yaml(tmp_path, dup, "dup.yaml"))
    with pytest.raises(ModelError, match=r"line 6: key 'name' appears twice in a mapping \(first on line 1\)"):
        load_model(_yaml(tmp_path, dup.replace("{", "{").replace("d: 0.2}", "d2: 0}") + "\n\nname: s\n", "dup2.yaml"))
    assert load_model(builtin_path("ur5e")).n_joints == 6


_META = '{"format": "robotcal-measurements", "version": 1}'


@pytest.mark.parametrize(
    "case,arrays,pattern",
    [
        ("deep-meta", {"meta": "[" * 100_000 + "]" * 100_000}, r"no valid 'meta' entry"),
        ("list-meta", {"meta": "[1]"}, r"no valid 'meta' entry"),
        ("text-q", {"q": np.array([["a"] * 7] * 3)}, r"the array 'q' holds <U1 values, not real numbers"),
        ("complex-q", {"q": np.zeros((3, 7), complex)}, r"the array 'q' holds complex128 values"),
        ("text-time", {"time": np.array(["x"] * 3)}, r"the array 'time' holds <U1 values"),
        (
            "names",
            {"meta": '{"format": "robotcal-measurements", "joint_names": 5}'},
            r"'joint_names' is not a list of names",
        ),
    ],
)
def test_malformed_npz_is_one_line(tmp_path, case, arrays, pattern):
    base = {"q": Q[:3], "position": P[:3], "meta": _META}
    base.update(arrays)
    p = tmp_path / f"{case}.npz"
    np.savez(p, **{k: np.array(v) for k, v in base.items()})
    with pytest.raises(DataError, match=pattern) as e:
        read_native(p, MODEL)
    assert str(e.value).startswith(f"{p}: ") and "\n" not in str(e.value)
    ok = tmp_path / "ok.npz"
    np.savez(ok, q=Q[:3], position=P[:3], meta=np.array(_META))
    np.testing.assert_array_equal(read_native(ok, MODEL)[0].q, Q[:3])


def test_mjcf_includes_are_checked_with_the_asset_folders_of_the_including_file(tmp_path):
    """An included file's mesh is looked up under the main file's meshdir, where a FIFO waits."""
    import os

    from robotcal.io import read_mjcf

    (tmp_path / "assets").mkdir()
    os.mkfifo(tmp_path / "assets" / "m.stl")
    (tmp_path / "a.xml").write_text('<mujoco><asset><mesh name="m" file="m.stl"/></asset></mujoco>')
    (tmp_path / "main.xml").write_text(
        '<mujoco><compiler meshdir="assets"/><include file="a.xml"/>'
        '<worldbody><body><joint/><geom size="0.1"/></body></worldbody></mujoco>'
    )
    with pytest.raises(ModelError, match="not a regular file"):
        read_mjcf(tmp_path / "main.xml")


def test_an_mjcf_included_many_times_is_read_once(tmp_path):
    """Fourteen levels, each including the next twice: checked in well under a second, not 2^14 reads."""
    import time

    from robotcal.io import parse_xml

    for k in range(14):
        inner = f'<include file="l{k + 1}.xml"/><include file="l{k + 1}.xml"/>' if k < 13 else ""
        (tmp_path / f"l{k}.xml").write_text(f"<mujoco>{inner}</mujoco>")
    t = time.perf_counter()
    parse_xml(tmp_path / "l0.xml", "MJCF")
    assert time.perf_counter() - t < 1.0
