"""End to end from the command line: simulate -> identify -> held-out check, for ball-bar distances, plane
contacts and a mixed file of points and plane contacts.

The as-built arm is the nominal one with errors in the parameters that the data determine (found by a
fit to the nominal arm's own data), so that noise-free data recover it exactly.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.design import candidate_poses
from robotcal.identification import identify
from robotcal.io import model_to_dict, read_measurements, write_csv
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements, PlaneContacts
from robotcal.simulation import contact_starts, plane_setup
from robotcal.workflow import calibrate
from test_setfiles import BAR, bar_changes

SERVO = ["--gravity-compensation", "on"]  # a touch then settles at once from rest


def _cli(capsys, *argv) -> int:
    code = main([str(a) for a in argv])
    capsys.readouterr()
    return code


def _as_built(tmp_path, capsys, model: str, kind: list[str], spec: str):
    """The nominal model, an as-built YAML with 1e-3 errors in the parameters ``spec`` determines from data
    of ``kind``, and those parameters."""
    nominal = load_builtin(model)
    f = tmp_path / "nominal.csv"
    assert _cli(capsys, "simulate", "--model", model, *kind, *SERVO, "--out", f) == 0
    data, _ = read_measurements(f, nominal)
    base = [n for n in identify(nominal, data, spec).names if n in nominal.parameter_names]
    phi = nominal.parameters.copy()
    rng = np.random.default_rng(5)
    for n in base:
        phi[nominal.parameter_index(n)] += rng.normal(0, 1e-3)
    truth = tmp_path / "truth.yaml"
    truth.write_text(yaml.safe_dump(model_to_dict(nominal.with_parameters(phi)), sort_keys=False))
    return nominal, truth, base, phi


def _recover(tmp_path, capsys, model, kind, spec, validate_kind):
    nominal, truth, base, phi = _as_built(tmp_path, capsys, model, kind, spec)
    meas, res = tmp_path / "meas.csv", tmp_path / "res"
    assert _cli(capsys, "simulate", "--model", truth, *kind, *SERVO, "--seed", 1, "--out", meas) == 0
    assert _cli(capsys, "identify", "--model", model, "--data", meas, "--params", spec, "--out", res) == 0
    s = json.loads((res / "result.json").read_text())
    got = {p["name"]: p["identified"] for p in s["parameters"]}
    errors = [abs(got[n] - phi[nominal.parameter_index(n)]) for n in base]
    held = s["holdout"]["blocks"][0]
    # held-out check on other poses of the same arm, through validate
    other = tmp_path / "other.csv"
    assert _cli(capsys, "simulate", "--model", truth, *validate_kind, *SERVO, "--seed", 2, "--out", other) == 0
    assert _cli(capsys, "validate", "--result", res, "--data", other) == 0
    v = json.loads((res / "validation.json").read_text())
    return base, errors, held, v


@pytest.mark.pipeline  # a whole command-line pipeline: not in make test-fast
def test_distances_recover_the_arm_from_the_command_line(tmp_path, capsys):
    kind = ["--kind", "distance", "--pairs", 60]
    base, errors, held, v = _recover(tmp_path, capsys, "ur5e", kind, "all", ["--kind", "distance", "--pairs", 20])
    assert len(base) >= 15 and not any(n.startswith("base_") for n in base)  # no base frame from distances
    assert max(errors) < 1e-9
    assert held["kind"] == "distance" and held["after_mm"]["rms"] < 1e-6 < 0.1 < held["before_mm"]["rms"]
    (block,) = v["blocks"]
    assert block["kind"] == "distance" and block["poses"] == 20 and block["verdict"] == "better"
    assert block["after_mm"]["rms"] < 1e-6 < 0.1 < block["before_mm"]["rms"]
    # every pair in the fit (--holdout 0), and the report of such a result
    res0 = tmp_path / "res0"
    meas = tmp_path / "meas.csv"
    assert (
        _cli(capsys, "identify", "--model", "ur5e", "--data", meas, "--params", "all", "--holdout", 0, "--out", res0)
        == 0
    )
    s = json.loads((res0 / "result.json").read_text())
    assert s["holdout"]["method"] == "none" and s["fit_residuals"]["after_mm"]["rms"] < 1e-9
    assert _cli(capsys, "report", res0) == 0 and (res0 / "report.html").stat().st_size > 10_000


@pytest.mark.pipeline  # a whole command-line pipeline: not in make test-fast
def test_distance_changes_fit_the_bar_length_from_the_command_line(tmp_path, capsys):
    """A CSV of changes from an unknown bar length (column distance_change, in mm and deg): identify fits
    bar_length, result.json and the report list it with the arm's parameters."""
    nominal = load_builtin("ur5e")
    data, phi, base = bar_changes()
    f, res = tmp_path / "bar.csv", tmp_path / "res"
    write_csv(f, data, nominal, length_unit="mm", angle_unit="deg")
    assert f.read_text().splitlines()[1].endswith(",pose_a,pose_b,distance_change")
    for holdout, out in ((["--holdout", 0], res), ([], tmp_path / "res-holdout")):
        argv = ["identify", "--model", "ur5e", "--data", f, "--params", "all", *holdout, "--out", out]
        assert _cli(capsys, *argv) == 0
        s = json.loads((out / "result.json").read_text())
        got = {p["name"]: p for p in s["parameters"]}
        assert got["bar_length"]["unit"] == "m" and abs(got["bar_length"]["identified"] - BAR) < 1e-9
        assert s["read"]["columns"]["distance"][-1] == "distance_change" and s["read"]["units"]["length"] == "mm"
        robot = [n for n in got if n != "bar_length"]
        assert set(base) <= set(robot)
        assert max(abs(got[n]["identified"] - phi[nominal.parameter_index(n)]) for n in robot) < 1e-9
    assert _cli(capsys, "report", res) == 0
    assert '<td class="l">bar_length</td><td class="l">mm</td>' in (res / "report.html").read_text()
    # validating needs distances of a known length: the file is named, exit 2
    code = main(["validate", "--result", str(res), "--data", str(f), "--length-unit", "mm", "--angle-unit", "deg"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"robotcal: error: {f}: validation of distances needs a known bar length")


@pytest.mark.pipeline  # a whole command-line pipeline: not in make test-fast
@pytest.mark.parametrize(
    "arm, spec",
    # plane contacts fix no scale and cannot tell the last d from the tool: one length and that d are
    # held; on the UR5e d2, d3 and d4 are one sum (parallel axes), of which d2 is kept from start to end
    [("franka-panda", "dh,tool,-d7,-d5"), ("ur5e", "dh,tool,-d6,-a2")],
)
def test_plane_contacts_recover_the_arm_from_the_command_line(tmp_path, capsys, arm, spec):
    kind = ["--kind", "plane", "--contacts", 20]
    base, errors, held, v = _recover(tmp_path, capsys, arm, kind, spec, ["--kind", "plane", "--contacts", 5])
    assert len(base) >= 15 and max(errors) < 1e-9
    assert held["kind"] == "plane" and held["after_mm"]["rms"] < 1e-6 < 0.01 < held["before_mm"]["rms"]
    (block,) = v["blocks"]
    assert block["kind"] == "plane" and block["poses"] == 15 and block["verdict"] == "better"
    assert block["after_mm"]["rms"] < 1e-6 < 0.01 < block["before_mm"]["rms"]


@pytest.mark.pipeline  # a whole command-line pipeline: not in make test-fast
def test_a_mixed_file_of_points_and_plane_contacts_is_one_fit(tmp_path, capsys):
    meas, res = tmp_path / "mixed.csv", tmp_path / "res"
    argv = ["simulate", "--model", "ur5e", "--errors", "1,1", "--kind", "point,plane", "--random", 25]
    assert _cli(capsys, *argv, "--contacts", 12, *SERVO, "--out", meas, "--truth", tmp_path / "t.yaml") == 0
    header = meas.read_text().splitlines()[1].split(",")
    assert header[-4:] == ["x", "y", "z", "plane"]
    code = main(["identify", "--model", "ur5e", "--data", str(meas), "--params", "all", "--out", str(res)])
    out = capsys.readouterr().out
    assert code == 0 and "Position error on 6 held-out poses" in out and "fitted plane on 9 held-out contacts" in out
    s = json.loads((res / "result.json").read_text())
    kinds = [b["kind"] for b in s["holdout"]["blocks"]]
    assert kinds == ["point", "plane"] and s["read"]["blocks"] == {"points": 25, "planes": 36}
    for b in s["holdout"]["blocks"]:
        assert b["after_mm"]["rms"] < 1e-6 < 0.01 < b["before_mm"]["rms"], b["kind"]


def test_auto_parameters_with_set_data_exit_2_naming_the_flag(tmp_path, capsys):
    f = tmp_path / "d.csv"
    assert _cli(capsys, "simulate", "--model", "ur5e", "--kind", "distance", "--pairs", 5, *SERVO, "--out", f) == 0
    code = main(["identify", "--model", "ur5e", "--data", str(f), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith(f"robotcal: error: {f}: --params auto cross-validates point data only")


@pytest.mark.slow
def test_simulated_files_are_the_same_bytes_for_the_same_seeds(tmp_path, capsys):
    argv = ["simulate", "--model", "ur5e", "--errors", "1,1", "--kind", "plane,distance", "--contacts", 3]
    argv += ["--pairs", 3, "--noise-mm", "0.01", *SERVO]
    for name in ("a", "b"):
        assert _cli(capsys, *argv, "--out", tmp_path / f"{name}.csv") == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_few_contacts_a_plane_hold_none_out():
    """6 contacts a plane at 25 %: 3 must stay in the fit and a held-out part needs 3, so none is held out."""
    ur5e = load_builtin("ur5e")
    cand = candidate_poses(ur5e, 200, seed=3)
    planes = plane_setup(ur5e, cand, 3, seed=3)
    q, which = contact_starts(ur5e, cand, planes, 6)  # on the planes, for the nominal arm itself
    contacts = PlaneContacts(q, which, ("1", "2", "3"))
    points = Measurements(cand[-20:], forward_kinematics(ur5e, cand[-20:])[:, :3, 3])
    c = calibrate(ur5e, [points, contacts], "dh,tool", holdout=0.25)
    assert [b.kind for b in c.holdout.blocks] == ["point"] and c.result.converged
    assert len(c.poses.held_out) == 5  # 5 of the 20 points, no contact
