"""A measurement type's file columns registered from outside the package (issue 15, point 1).

The type is a laser tracker's direction-only observation: the station that saw the marker, the unit
vector from the station to it (``ux, uy, uz``) and, optionally, the range (a length). Nothing under
``src/`` names it; it goes through the public readers and writers, CSV and native, alone and mixed
with points, and its bad rows are refused naming the file, the row and the column.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robotcal.core import DataError
from robotcal.io import (
    Column,
    FileColumns,
    columns_of,
    load_builtin,
    read_csv,
    read_measurements,
    read_native,
    register_columns,
    registered_columns,
    unregister_columns,
    write_csv,
    write_native,
)
from robotcal.measure import Measurements

MODEL = load_builtin("kuka-iiwa14")
SRC = Path(__file__).resolve().parents[1] / "src"


@dataclass(frozen=True)
class TrackerDirections:
    """Direction-only observations: joint values (N, n), station (N,), unit vectors (N, 3), range (N,) m."""

    q: np.ndarray
    station: np.ndarray
    u: np.ndarray
    range: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.q)


def _unit_norm(q: np.ndarray, cells: dict[str, np.ndarray]) -> dict[int, str]:
    norm = np.linalg.norm(np.column_stack([cells["ux"], cells["uy"], cells["uz"]]), axis=1)
    return {
        int(k): f"columns 'ux', 'uy', 'uz': norm {norm[k]:.6g} is not 1" for k in np.flatnonzero(abs(norm - 1) > 1e-9)
    }


COLUMNS = FileColumns(
    data_type=TrackerDirections,
    block="directions",
    row="direction row",
    columns=(
        Column(name="station", integer=True),
        Column(name="ux"),
        Column(name="uy"),
        Column(name="uz"),
        Column(name="range", unit="length", required=False),
    ),
    arrays=("direction_q", "direction_station", "direction_u", "direction_range"),
    to_rows=lambda d: (
        d.q,
        {"station": d.station, "ux": d.u[:, 0], "uy": d.u[:, 1], "uz": d.u[:, 2], "range": d.range},
    ),
    from_rows=lambda q, c, meta: TrackerDirections(
        q, c["station"].astype(np.int64), np.column_stack([c["ux"], c["uy"], c["uz"]]), c["range"], meta
    ),
    to_arrays=lambda d: (
        {"direction_q": d.q, "direction_station": d.station, "direction_u": d.u, "direction_range": d.range},
        {"meta": dict(d.meta)},
    ),
    from_arrays=lambda a, info, meta: TrackerDirections(
        a["direction_q"], a["direction_station"], a["direction_u"], a["direction_range"], info.get("meta", {})
    ),
    check=_unit_norm,
)


@pytest.fixture
def registered():
    register_columns(COLUMNS)
    yield COLUMNS
    unregister_columns(TrackerDirections)


def _directions(n: int = 12, seed: int = 0) -> TrackerDirections:
    rng = np.random.default_rng(seed)
    lo, hi = np.array([j.limits for j in MODEL.independent_joints]).T
    q = rng.uniform(0.8 * lo, 0.8 * hi, size=(n, len(lo)))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    rng_m = rng.uniform(0.5, 3.0, size=n)
    rng_m[::4] = np.nan  # the range is optional: empty cells
    return TrackerDirections(q, rng.integers(1, 4, size=n), u, rng_m)


def _points(n: int = 5, seed: int = 1) -> Measurements:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, size=(n, MODEL.n_joints))
    return Measurements(q, rng.uniform(-1, 1, size=(n, 3)))


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_a_csv_of_the_new_type_reads_back_bit_for_bit(registered, tmp_path):
    d = _directions()
    path = write_csv(tmp_path / "dirs.csv", d, MODEL)
    assert _lines(path)[1] == ",".join([*MODEL.joint_names, "station", "ux", "uy", "uz", "range"])
    assert _lines(path)[2].endswith(",")  # row 0 has no range: an empty cell
    got, report = read_csv(path, MODEL)
    assert type(got) is TrackerDirections and columns_of(got) is COLUMNS
    np.testing.assert_array_equal(got.q, d.q)
    np.testing.assert_array_equal(got.u, d.u)
    np.testing.assert_array_equal(got.station, d.station)
    np.testing.assert_array_equal(got.range, d.range)  # NaN where empty, equal elsewhere
    assert report.blocks == {"directions": 12} and report.used == 12
    assert report.columns["directions"] == ["station", "ux", "uy", "uz", "range"]
    assert got.meta["rows"] == list(range(3, 15))  # the lines in the file


def test_its_length_column_is_converted_by_the_file_units(registered, tmp_path):
    d = _directions()
    path = write_csv(tmp_path / "dirs_mm.csv", d, MODEL, length_unit="mm", angle_unit="deg")
    assert _lines(path)[0] == "# units: length=mm angle=deg"
    cells = _lines(path)[3].split(",")
    assert float(cells[-1]) == pytest.approx(d.range[1] * 1000, rel=1e-15)  # written in mm
    assert float(cells[-2]) == pytest.approx(d.u[1, 2], rel=1e-15)  # a plain number: not scaled
    got, report = read_measurements(path, MODEL)
    assert report.units == {"length": "mm", "angle": "deg"}
    np.testing.assert_allclose(got.range, d.range, rtol=1e-14)
    np.testing.assert_allclose(got.q, d.q, rtol=1e-14, atol=1e-15)


def test_mixed_with_points_in_csv_and_native(registered, tmp_path):
    d, p = _directions(), _points()
    path = write_csv(tmp_path / "mixed.csv", [d, p], MODEL)
    assert _lines(path)[1] == ",".join([*MODEL.joint_names, "x", "y", "z", "station", "ux", "uy", "uz", "range"])
    got, report = read_csv(path, MODEL)
    assert [type(b) for b in got] == [Measurements, TrackerDirections]  # the registry's order
    np.testing.assert_array_equal(got[0].position, p.position)
    np.testing.assert_array_equal(got[1].u, d.u)
    assert report.blocks == {"points": 5, "directions": 12}
    npz = write_native(tmp_path / "mixed.npz", [d, p], MODEL)
    back, nreport = read_native(npz, MODEL)
    assert [type(b) for b in back] == [Measurements, TrackerDirections]
    np.testing.assert_array_equal(back[1].u, d.u)
    np.testing.assert_array_equal(back[1].station, d.station)
    assert nreport.blocks == {"points": 5, "directions": 12}
    alone, _ = read_measurements(write_native(tmp_path / "dirs.npz", d), MODEL)
    np.testing.assert_array_equal(alone.q, d.q)


BODY_OK = "0.1,0.2,0.3,0.4,0.5,0.6,0.7,{station},{ux},{uy},{uz},{x},{y},{z}"
HEADER = ",".join([*MODEL.joint_names, "station", "ux", "uy", "uz", "x", "y", "z"])


def _bad_file(tmp_path: Path, bad: dict[str, str]) -> Path:
    rows = []
    for k in range(6):
        cells = {"station": "1", "ux": "0", "uy": "0.6", "uz": "0.8", "x": "", "y": "", "z": ""}
        if k == 3:
            cells.update(bad)
        rows.append(BODY_OK.format(**cells).replace("0.1,", f"{0.1 * (k + 1):.2f},", 1))
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(["# a tracker", HEADER, *rows]) + "\n")
    return path


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"ux": "abc"}, "column 'ux': 'abc' is not a number"),
        ({"uy": ""}, "column 'uy' is empty; a direction row needs it"),
        ({"station": "1.5"}, "column 'station': 1.5 is not an integer"),
        ({"uz": "0.9"}, "columns 'ux', 'uy', 'uz': norm 1.08167 is not 1"),
        (
            {"x": "0.25", "y": "0", "z": "0.5"},
            "column 'x' holds a value, but a direction row holds only the joint values and station",
        ),
    ],
)
def test_a_bad_row_is_refused_naming_file_row_and_column(registered, tmp_path, bad, message):
    path = _bad_file(tmp_path, bad)
    with pytest.raises(DataError) as e:
        read_csv(path, MODEL)
    assert str(e.value).startswith(f"{path}: row 6: ")  # the header is line 2: the fourth row is line 6
    assert message in str(e.value)
    got, report = read_csv(path, MODEL, drop_invalid=True)
    assert [r["row"] for r in report.dropped] == [6] and message in report.dropped[0]["reason"]
    assert len(got) == 5 and report.used == 5
    assert got.meta["rows"] == [3, 4, 5, 7, 8]


def test_a_header_without_a_required_column_is_refused(registered, tmp_path):
    path = tmp_path / "no_uz.csv"
    path.write_text(",".join([*MODEL.joint_names, "station", "ux", "uy"]) + "\n" + "0,0,0,0,0,0,0,1,0,0.6\n")
    with pytest.raises(DataError, match=r"line 1: direction rows need the columns station, ux, uy, uz; no column 'uz'"):
        read_csv(path, MODEL)


def test_registering_twice_or_with_a_clashing_name_is_an_error_naming_both(registered):
    with pytest.raises(DataError, match=r"TrackerDirections \(block 'directions'\) is registered already"):
        register_columns(COLUMNS)

    class Other:
        pass

    def spec(**changes: Any) -> FileColumns:
        base = {**COLUMNS.__dict__, "data_type": Other, "block": "other", "arrays": ("other_q",)}
        base["columns"] = (Column(name="w"),)
        return FileColumns(**{**base, **changes})

    cases = [
        (spec(columns=(Column(name="x"),)), "its column 'x' clashes with column 'x' of the built-in Measurements"),
        (spec(columns=(Column(name="plane"),)), "column 'plane' of the built-in PlaneContacts (block 'planes')"),
        (spec(columns=(Column(name="ux"),)), "column 'ux' of the registered TrackerDirections (block 'directions')"),
        (spec(columns=(Column(name="q3"),)), "its column 'q3' clashes with the built-in joint and marker columns"),
        (spec(block="points"), "its block name 'points' is that of the built-in Measurements"),
        (spec(arrays=("position",)), "its array 'position' clashes with array 'position' of the built-in Measurements"),
        (spec(arrays=("meta",)), "its array 'meta' clashes with the native file's meta entry"),
    ]
    before = registered_columns()
    for bad, message in cases:
        with pytest.raises(DataError) as e:
            register_columns(bad)
        assert message in str(e.value) and "Other" in str(e.value)
    assert registered_columns() == before  # a refused registration leaves the registry as it was


def test_a_declaration_is_checked_when_made():
    with pytest.raises(DataError, match="column name '1x' is not a name"):
        Column(name="1x")
    with pytest.raises(DataError, match="column 'r': unit 'mm' is not one of"):
        Column(name="r", unit="mm")
    with pytest.raises(DataError, match="column 'ux' is declared twice"):
        FileColumns(**{**COLUMNS.__dict__, "columns": (Column(name="ux"), Column(name="ux"))})


def test_an_unregistered_type_is_refused_by_the_writers(tmp_path):
    d = _directions()
    for write in (write_csv, write_native):
        args = (MODEL,) if write is write_csv else ()
        with pytest.raises(DataError, match="must be Measurements, PlaneContacts, DistanceData or a list of them"):
            write(tmp_path / "d.csv", d, *args)
    path = tmp_path / "dirs.csv"
    path.write_text(",".join([*MODEL.joint_names, "station", "ux", "uy", "uz"]) + "\n0,0,0,0,0,0,0,1,0,0.6,0.8\n")
    with pytest.raises(DataError, match="no position columns"):  # unregistered: its columns are unknown ones
        read_csv(path, MODEL)


def test_nothing_in_the_package_names_the_plugin():
    for path in SRC.rglob("*.py"):
        assert "TrackerDirections" not in path.read_text(encoding="utf-8"), path


def test_its_rows_are_poses_that_distances_may_name(registered, tmp_path):
    q = "0.1,0.2,0.3,0.4,0.5,0.6,{k}"
    header = ",".join(["pose", *MODEL.joint_names, "station", "ux", "uy", "uz", "pose_a", "pose_b", "distance"])
    rows = [f"{k},{q.format(k=0.1 * k)},2,0,0.6,0.8,,," for k in (1, 2, 3)]
    rows += [",,,,,,,,,,,,1,2,0.25", ",,,,,,,,,,,,2,3,0.5"]
    path = tmp_path / "dist_dirs.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    (dist, dirs), report = read_csv(path, MODEL)
    assert type(dirs) is TrackerDirections and len(dirs) == 3
    np.testing.assert_array_equal(dist.q, dirs.q)  # the distances' poses are the direction rows
    np.testing.assert_array_equal(dist.pairs, [[0, 1], [1, 2]])
    np.testing.assert_array_equal(dist.length, [0.25, 0.5])
    assert report.blocks == {"distances": 2, "directions": 3}
    path.write_text("\n".join([header, *rows[:2], rows[2].replace(",2,0,0.6", ",,0,0.6"), *rows[3:]]) + "\n")
    with pytest.raises(DataError, match=r"row 4: column 'station' is empty; a direction row needs it"):
        read_csv(path, MODEL)
