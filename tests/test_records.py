"""Typed records of results: Holdout, Poses and ResultSummary give and take today's JSON, key order included."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import measure, perturbed
from limits_cases_folders import rehash
from robotcal import forward_kinematics, load_builtin
from robotcal.apps.cli import main
from robotcal.core import DataError
from robotcal.design import candidate_poses
from robotcal.measure import DistanceData
from robotcal.workflow import (
    CalibrationResult,
    ErrorComparison,
    Holdout,
    Poses,
    ResultSummary,
    calibrate,
    read_bundle,
    write_bundle,
)

MODEL = "ur5e"


@pytest.fixture(scope="module")
def setup():
    model = load_builtin(MODEL)
    truth = perturbed(model, np.random.default_rng(11))
    q = candidate_poses(model, 40, seed=12)
    return model, truth, q, measure(truth, q, 5e-5, 13)


def _distances(truth, q, n_pairs=80, sigma=1e-5, seed=14):
    rng = np.random.default_rng(seed)
    i = rng.integers(0, len(q), n_pairs)
    j = (i + rng.integers(1, len(q), n_pairs)) % len(q)
    p = forward_kinematics(truth, q)[:, :3, 3]
    L = np.linalg.norm(p[i] - p[j], axis=1) + rng.normal(0, sigma, n_pairs)
    return DistanceData(q, np.stack([i, j], axis=1), L)


def _same_json(a, b) -> bool:
    """Equal as JSON text: the same keys, in the same order, with the same values."""
    return json.dumps(a, indent=2) == json.dumps(b, indent=2)


@pytest.mark.slow
@pytest.mark.parametrize(
    "case", ["holdout", "no holdout", "folds", "distances and points"], ids=lambda c: c.replace(" ", "-")
)
def test_result_documents_round_trip_and_read_by_attribute(setup, tmp_path, case):
    model, truth, q, data = setup
    if case == "holdout":
        c = calibrate(model, data, "dh,tool", holdout=0.25, seed=1)
    elif case == "no holdout":
        c = calibrate(model, data, "dh,tool", holdout=0.0, seed=1)
    elif case == "folds":
        c = calibrate(model, data, "dh,tool", folds=4, seed=1)
    else:
        c = calibrate(model, [data, _distances(truth, q)], "dh,tool", holdout=0.25, seed=1)
    doc = c.to_dict()
    # CalibrationResult's records are today's JSON
    assert _same_json(Holdout.from_dict(doc["holdout"]).to_dict(), doc["holdout"])
    assert Holdout.from_dict(c.holdout.to_dict()) == c.holdout
    assert _same_json(Poses.from_dict(doc["poses"]).to_dict(), doc["poses"])
    assert c.poses.total == len(data) + (80 if case == "distances and points" else 0)
    assert sorted(c.poses.used + c.poses.held_out) == list(range(c.poses.total))
    summary = write_bundle(c, tmp_path / "res", data, accuracy_samples=50)
    raw = (tmp_path / "res" / "result.json").read_text()
    s = read_bundle(tmp_path / "res").summary
    assert isinstance(s, ResultSummary) and json.dumps(s.to_dict(), indent=2) + "\n" == raw
    assert _same_json(ResultSummary.from_dict(summary).to_dict(), summary)
    # attributes hold the document's values
    h = doc["holdout"]
    assert s.holdout.method == h["method"] and s.poses.used == tuple(doc["poses"]["used"])
    assert [p.name for p in s.parameters] == c.result.names and s.seed == 1
    assert s.frame is not None and s.frame.rule == "fit" and s.model_written.model == c.written["model"]
    if case == "no holdout":
        assert (
            s.holdout.comparison is None
            and s.holdout.count == s.holdout.poses == 0
            and h
            == {
                "method": "none",
                "count": 0,
                "poses": 0,
            }
        )
        assert s.fit_residuals.after_mm.rms == pytest.approx(doc["fit_residuals"]["after_mm"]["rms"], rel=0, abs=0)
        return
    cmp = s.holdout.comparison
    assert cmp.after.rms == h["after_mm"]["rms"] and cmp.after.rms_ci95 == tuple(h["after_mm"]["rms_ci95"])
    assert cmp.difference.ci95 == tuple(h["difference_mm"]["ci95"]) and cmp.verdict == h["verdict"] == "better"
    assert cmp.after.rms < 0.2 < 1.0 < cmp.before.rms  # mm: 0.05 mm noise against the uncalibrated errors
    if case == "folds":
        assert s.holdout.method == "4-fold cross-validation" and s.holdout.fraction is None and cmp.poses == 40
    if case == "distances and points":
        assert [b.kind for b in s.holdout.blocks] == ["point", "distance"] and cmp.kind == "point"
        assert s.holdout.blocks[1].count == 20 and s.poses.total == 120  # 40 points and 80 pairs
        assert _same_json(s.holdout.blocks[1].to_dict(), h["blocks"][1])


def test_records_are_frozen_and_keyword_only(setup):
    model, _, _, data = setup
    c = calibrate(model, data, "dh,tool", holdout=0.25, seed=1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.holdout.method = "none"  # type: ignore[misc]
    with pytest.raises(TypeError, match="positional"):
        Holdout("none")  # type: ignore[misc]
    with pytest.raises(TypeError, match="positional"):
        CalibrationResult(c.model, c.result, c.before, c.registration, "all")  # type: ignore[misc]
    cmp = c.holdout.comparison
    assert isinstance(cmp, ErrorComparison) and ErrorComparison.from_dict(cmp.to_dict()) == cmp
    assert all(f.kw_only for f in dataclasses.fields(CalibrationResult))


def test_a_malformed_nested_field_is_named_not_a_traceback(setup, tmp_path, capsys):
    model, _, _, data = setup
    write_bundle(calibrate(model, data, "dh,tool", holdout=0.25, seed=1), tmp_path / "res", accuracy_samples=50)
    doc = json.loads((tmp_path / "res" / "result.json").read_text())
    del doc["holdout"]["before_mm"]  # the method is there (the schema's check), its figures are not
    (tmp_path / "res" / "result.json").write_text(json.dumps(doc))
    rehash(tmp_path / "res")
    with pytest.raises(DataError, match=r"result\.json: a field is malformed \(KeyError: 'before_mm'\)"):
        read_bundle(tmp_path / "res")
    assert main(["report", str(tmp_path / "res")]) == 2
    err = capsys.readouterr().err
    assert "result.json: a field is malformed" in err and "Traceback" not in err


def test_every_record_with_more_than_four_fields_is_keyword_only():
    """At most the leading data of a measurement container or a robot stay positional (three fields)."""
    import importlib
    import pkgutil

    import robotcal

    positional = {}
    for info in pkgutil.walk_packages(robotcal.__path__, "robotcal."):
        if info.name.startswith("robotcal.report"):
            continue  # matplotlib, the [report] extra; its module defines no dataclass
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == info.name:
                fields = [f for f in dataclasses.fields(obj) if f.init]
                if len(fields) > 4:
                    positional[obj.__qualname__] = [f.name for f in fields if not f.kw_only]
    assert len(positional) >= 30  # the walk found the package's records
    allowed = {"Measurements": ["q", "position"], "DistanceData": ["q", "pairs", "length"]}
    allowed |= {"RobotModel": ["name", "joints"], "_DHRow": ["revolute"], "ModifiedDH": ["revolute"]}
    allowed |= {"StandardDH": ["revolute"], "OriginAxis": ["revolute"], "TorqueData": ["q", "qd", "qdd", "tau"]}
    allowed |= {"TorqueModel": ["data"]}  # a measurement model is built over its data, as PointModel(data)
    allowed |= {"TorqueLog": ["time", "q", "tau", "joint_names"]}
    assert {k: v for k, v in positional.items() if v} == allowed
