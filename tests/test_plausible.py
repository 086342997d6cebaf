"""Units and scale against the robot (issue 16): the data's extent before the fit, implausible fits after it."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from conftest import measure, perturbed
from robotcal.core import DataError, ImplausibleError
from robotcal.design import candidate_poses
from robotcal.io import load_builtin, load_model, read_csv, read_urdf, write_csv
from robotcal.kinematics import forward_kinematics
from robotcal.measure import DistanceData
from robotcal.simulation import bar_poses
from robotcal.validation._plausible import (
    EXTENT_RATIO,
    LENGTH_CHANGE_FRACTION,
    data_extents,
    likely_unit,
    reach,
)
from robotcal.workflow import calibrate
from test_mimic import ARM

UR5E = load_builtin("ur5e")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "robotcal.apps.cli", *args], capture_output=True, text=True, timeout=600
    )


def _as_built_points(model, count: int = 40, sigma: float = 5e-5, seed: int = 1):
    truth = perturbed(model, np.random.default_rng(seed))
    return measure(truth, candidate_poses(model, count, seed=seed), sigma, seed)


def _declared(path, unit: str) -> None:
    """Rewrite the ``# units:`` line of a CSV written in metres: the numbers stay, the declaration changes."""
    text = path.read_text()
    path.write_text(re.sub(r"length=m\b", f"length={unit}", text, count=1))


@pytest.fixture(scope="module")
def points_m(tmp_path_factory):
    """A ur5e point file in metres (as-built errors of 1 mm and 1 mrad, 0.05 mm noise), and its data."""
    data = _as_built_points(UR5E)
    path = tmp_path_factory.mktemp("pts") / "m.csv"
    write_csv(path, data, UR5E)
    return path, data


def test_reach_is_the_sum_of_the_chain_lengths():
    # ur5e: DH rows, each a translation of hypot(a, d), then the tool's
    rows = sum(np.hypot(j.a, j.d) for j in UR5E.joints)
    assert reach(UR5E) == pytest.approx(rows + np.linalg.norm(UR5E.tool[:3, 3]), rel=1e-12)
    assert 1.0 < reach(UR5E) < 1.5


def test_likely_unit_inverts_the_declared_factor():
    assert likely_unit(1e-3, "mm") == "m"  # metres read as millimetres come out 1000 times small
    assert likely_unit(1e3, "m") == "mm"
    assert likely_unit(0.1, "mm") == "cm"
    assert likely_unit(1e-2, "cm") == "m"
    assert likely_unit(0.5, "m") is None and likely_unit(1.0, "mm") is None  # no unit explains it


def test_legitimate_points_have_an_extent_ratio_near_one(points_m):
    path, data = points_m
    read, _ = read_csv(path, UR5E)
    (e,) = data_extents(UR5E, [read])
    assert e.kind == "point" and e.unit == "m" and abs(e.ratio - 1) < 0.01
    c = calibrate(UR5E, read, "dh", seed=0)
    assert c.status == "converged" and c.plausibility is not None and not c.plausibility.implausible
    assert "plausibility" not in c.to_dict()  # a plausible fit leaves result.json as it was
    assert all(
        abs(v - a) < LENGTH_CHANGE_FRACTION * reach(UR5E) / 50 for v, a in zip(c.result.identified, c.result.initial)
    )


@pytest.mark.slow
def test_metres_declared_as_millimetres_are_refused_before_the_fit(points_m, tmp_path):
    path, _ = points_m
    mm = tmp_path / "mm.csv"
    mm.write_text(path.read_text())
    _declared(mm, "mm")
    data, _ = read_csv(mm, UR5E)
    (e,) = data_extents(UR5E, [data])
    assert e.ratio == pytest.approx(1e-3, rel=0.02)
    with pytest.raises(DataError, match=r"0\.001 times.*look like metres.*length=m") as err:
        calibrate(UR5E, data, "dh", seed=0)
    assert "length_unit='m'" in str(err.value)
    out = tmp_path / "res"
    r = _cli("identify", "--model", "ur5e", "--data", str(mm), "--params", "dh", "--out", str(out))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "--length-unit m" in r.stderr and "`# units: length=m`" in r.stderr and "0.001 times" in r.stderr
    assert not out.exists()  # nothing was written


def test_millimetres_given_as_metres_from_python_name_the_unit():
    data = _as_built_points(UR5E, 20)
    big = replace(data, position=data.position * 1e3)  # millimetre numbers in a Measurements (SI)
    with pytest.raises(DataError, match=r"1e\+03 times.*look like millimetres; give them in metres \(times 0\.001\)"):
        calibrate(UR5E, big, "dh", seed=0)


@pytest.mark.pipeline  # a whole command-line pipeline: not in make test-fast
def test_centimetres_declared_as_millimetres_fit_an_implausible_robot(points_m, tmp_path):
    """A factor of 10 passes the extent check, but the fitted links shrink by 90 %: implausible, exit 1."""
    path, _ = points_m
    text = path.read_text().splitlines()
    head, rows = text[:2], [r.split(",") for r in text[2:]]
    cm = tmp_path / "cm.csv"  # the numbers in centimetres, declared millimetres: 10 times too small
    cm.write_text(
        "\n".join(head + [",".join(r[:6] + [repr(float(v) * 100) for v in r[6:]]) for r in rows]).replace(
            "length=m", "length=mm", 1
        )
        + "\n"
    )
    data, _ = read_csv(cm, UR5E)
    assert data_extents(UR5E, [data])[0].ratio == pytest.approx(0.1, rel=0.02)
    with pytest.raises(
        ImplausibleError, match=r"implausible calibration: .*a2 -0\.425 m ->.*look like centimetres"
    ) as e:
        calibrate(UR5E, data, "dh", seed=0)
    c = e.value.result
    assert c.status == "implausible"
    moved = {m["name"]: m for m in c.plausibility.lengths}
    assert moved["a2"]["fraction"] > LENGTH_CHANGE_FRACTION  # a2 -0.425 m shrinks towards -0.0425 m
    assert moved["a2"]["identified"] == pytest.approx(-0.0425, abs=5e-3)
    out = tmp_path / "res"
    r = _cli("identify", "--model", "ur5e", "--data", str(cm), "--params", "dh", "--out", str(out))
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert "--length-unit cm" in r.stderr and "nothing was written" in r.stderr and not out.exists()
    r = _cli(
        "identify", "--model", "ur5e", "--data", str(cm), "--params", "dh", "--out", str(out), "--accept-implausible"
    )
    assert r.returncode == 1, r.stderr
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "implausible" and doc["plausibility"]["accepted"] is True
    assert doc["plausibility"]["extent"][0]["ratio"] == pytest.approx(0.1, rel=0.02)
    assert doc["warnings"][0].startswith("accepted although implausible")
    r = _cli("report", str(out))
    assert r.returncode == 0, r.stderr
    page = (out / "report.html").read_text()
    assert 'id="implausible"' in page and "written anyway (--accept-implausible)" in page


def _bar(model, truth, count: int = 30):
    poses, pairs = bar_poses(model, candidate_poses(model, 2 * count + 20, seed=4), count, 0.3)
    p = forward_kinematics(truth, poses)[:, :3, 3]
    return DistanceData(poses, pairs, np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1), length_known=True)


@pytest.mark.slow
def test_ball_bar_read_as_millimetres_is_refused_and_the_right_unit_fits(tmp_path):
    truth = perturbed(UR5E, np.random.default_rng(2), names=[n for n in UR5E.parameter_names if n[0] in "ad"])
    bar = _bar(UR5E, truth)
    path = tmp_path / "bar.csv"
    write_csv(path, bar, UR5E)
    good, _ = read_csv(path, UR5E)
    (e,) = data_extents(UR5E, [good])
    assert e.kind == "distance" and e.data_m == pytest.approx(0.3, rel=0.01) and abs(e.ratio - 1) < 0.01
    assert calibrate(UR5E, good, "d*,a*", seed=0).status == "converged"
    _declared(path, "mm")  # the bar reads 0.3 mm
    bad, _ = read_csv(path, UR5E)
    assert bad.length.max() < 1e-3
    with pytest.raises(
        DataError, match=r"the bar lengths measure 0\.000(29|30|31)\d* m .*0\.001 times.*look like metres"
    ):
        calibrate(UR5E, bad, "d*,a*", seed=0)
    out = tmp_path / "res"
    r = _cli("identify", "--model", "ur5e", "--data", str(path), "--params", "d*,a*", "--out", str(out))
    assert r.returncode == 2 and "--length-unit m" in r.stderr and not out.exists(), r.stderr


@pytest.fixture()
def mimic_files(tmp_path):
    """The mimic arm (j3 follows j2) and a file measured on the arm whose j3 moves on its own."""
    arm = tmp_path / "arm.urdf"
    arm.write_text(ARM)
    free = read_urdf(_write(tmp_path / "free.urdf", re.sub(r'<mimic joint="j2"[^/]*/>', "", ARM)), tip_link="tool0")
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.2, 1.2, (40, 4))
    p = forward_kinematics(free, q)[:, :3, 3] + rng.normal(0, 5e-5, (40, 3))
    body = [",".join(repr(float(v)) for v in np.r_[a, b]) for a, b in zip(q, p)]
    named = _write(tmp_path / "named.csv", "\n".join(["# units: length=m", "j1,j2,j3,j4,x,y,z", *body]) + "\n")
    numbered = _write(tmp_path / "numbered.csv", "\n".join(["# units: length=m", "q1,q2,q3,q4,x,y,z", *body]) + "\n")
    return arm, free, named, numbered


def _write(path, text: str):
    path.write_text(text)
    return path


@pytest.mark.slow
def test_a_mimic_joints_column_is_named_and_the_misfit_fails(mimic_files, tmp_path):
    arm, free, named, numbered = mimic_files
    model = read_urdf(arm, tip_link="tool0")
    data, report = read_csv(named, model)
    assert data.q.shape == (40, 3) and report.columns["joints"] == ["j1", "j2", "j4"]
    (w,) = [w for w in report.warnings if "column 'j3' is not used" in w]
    assert "joint 'j3' of model 'mimic-arm' follows 'j2' as a mimic" in w and "j3" in data.meta["ignored_columns"]
    with pytest.raises(ImplausibleError, match="the model does not fit these data") as e:
        calibrate(model, data, "all", seed=0)
    assert "column 'j3' is not used" in str(e.value)  # the misfit names the column it did not read
    noise = e.value.result.plausibility.findings[-1]
    assert float(re.search(r"residuals are ([\d.]+) mm", noise).group(1)) > 5  # far above 5 mm
    out = tmp_path / "res"
    r = _cli(
        "identify",
        "--model",
        str(arm),
        "--tip-link",
        "tool0",
        "--data",
        str(named),
        "--params",
        "all",
        "--out",
        str(out),
    )
    assert r.returncode == 1 and "the model does not fit these data" in r.stderr and not out.exists(), r.stderr
    assert "column 'j3' is not used" in r.stderr
    r = _cli("identify", "--model", str(arm), "--tip-link", "tool0", "--data", str(numbered), "--out", str(out))
    assert r.returncode == 2 and "would be read shifted" in r.stderr and "--joints" in r.stderr, r.stderr
    # the model that knows j3 moves on its own reads every column and fits
    data, report = read_csv(named, free)
    assert not report.warnings and calibrate(free, data, "all", seed=0).status == "converged"


def test_a_small_arm_and_a_heavy_arm_are_not_refused():
    kr = load_model("tests/models/kr210-like.yaml")
    for model in (kr, UR5E):
        data = _as_built_points(model, 40, seed=3)
        c = calibrate(model, data, "dh", seed=0)
        assert c.status == "converged" and not c.plausibility.implausible, model.name
        assert abs(c.plausibility.extent[0].ratio - 1) < 0.01
        assert 1 / EXTENT_RATIO < c.plausibility.extent[0].ratio < EXTENT_RATIO
