"""Bad input: every case names the problem, raises a robotcal error, and the CLI exits with 2."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import random_model
from robotcal import forward_kinematics, load_builtin, load_model, save_model
from robotcal.apps.cli import main
from robotcal.core import ModelError, RobotcalError
from robotcal.io import builtin_path, load_as_built


def _doc() -> dict:
    return yaml.safe_load(builtin_path("paper-arm").read_text())


def _write(tmp_path: Path, doc: object) -> Path:
    p = tmp_path / "arm.yaml"
    p.write_text(yaml.safe_dump(doc) if not isinstance(doc, str) else doc)
    return p


def _mutations():
    def drop(key):
        return lambda d: d["joints"][2].pop(key)

    def setj(key, value, i=2):
        def f(d):
            d["joints"][i][key] = value

        return f

    def top(key, value):
        def f(d):
            d[key] = value

        return f

    return [
        ("missing-d", drop("d"), r"joints\[3\]: missing field 'd'"),
        ("missing-alpha", drop("alpha"), r"joints\[3\]: missing field 'alpha'"),
        ("nan-theta", setj("theta", float("nan")), r"joints\[3\]\.theta: value is not finite"),
        ("inf-a", setj("a", float("inf")), r"joints\[3\]\.a: value is not finite"),
        ("text-d", setj("d", "long"), r"joints\[3\]\.d: expected a number, got 'long'"),
        ("bad-convention", setj("convention", "craig"), r"joints\[3\]\.convention: unknown value 'craig'"),
        ("bad-type", setj("type", "spherical"), r"joints\[3\]\.type: unknown value 'spherical'"),
        ("short-limits", setj("limits", [0]), r"joints\[3\]\.limits: expected a list of 2 numbers"),
        ("reversed-limits", setj("limits", [10, -10]), r"joints\[3\]\.limits: lower limit must be below"),
        ("long-xyz", top("base", {"xyz": [0, 0, 0, 1]}), r"base\.xyz: expected a list of 3 numbers"),
        ("nan-rpy", top("tool", {"rpy": [0, float("nan"), 0]}), r"tool\.rpy\[1\]: value is not finite"),
        ("no-joints", top("joints", []), r"missing field 'joints'"),
        ("no-name", lambda d: d.pop("name"), r"missing or empty field 'name'"),
        ("unknown-top", top("jionts", 1), r"unknown field\(s\) jionts"),
        ("unknown-joint-field", setj("lenght", 1.0), r"joints\[3\]: unknown field\(s\) lenght"),
        ("top-convention", top("convention", "hartenberg"), r"convention: unknown value 'hartenberg'"),
        ("bad-unit", top("units", {"length": "inch"}), r"units\.length: unknown value 'inch'"),
        ("negative-mass", lambda d: d["joints"][0]["inertial"].update(mass=-1), r"inertial\.mass: must be positive"),
        (
            "bad-inertia",
            lambda d: d["joints"][0]["inertial"].update(inertia=[1, 1, 1, 5, 0, 0]),
            r"not positive definite",
        ),
        ("duplicate-joint", setj("name", "shoulder_1", i=1), r"duplicate joint name 'shoulder_1'"),
        ("as-built-unknown", top("as_built", {"d9": 0.1}), r"as_built: unknown parameter 'd9'"),
    ]


@pytest.mark.parametrize("case,mutate,pattern", _mutations(), ids=[m[0] for m in _mutations()])
def test_malformed_description_is_named(tmp_path, case, mutate, pattern):
    doc = _doc()
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(ModelError, match=pattern) as exc:
        load_model(path)
    assert str(path) in str(exc.value)


def test_not_yaml_and_not_a_mapping(tmp_path):
    with pytest.raises(ModelError, match="not valid YAML"):
        load_model(_write(tmp_path, "name: [unclosed"))
    with pytest.raises(ModelError, match="expected a mapping at the top level"):
        load_model(_write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(ModelError, match="no such model file"):
        load_model(tmp_path / "missing.yaml")
    with pytest.raises(ModelError, match="unknown model 'nope'"):
        builtin_path("nope")


def test_exponent_without_dot_is_a_number(tmp_path):
    """PyYAML reads 1e-3 as text; the loader accepts it as the number a user meant."""
    doc = _doc()
    doc["joints"][0]["d"] = "1e-3"
    assert load_model(_write(tmp_path, doc)).joints[0].d == pytest.approx(1e-3)


def test_units_are_converted_at_the_edge(tmp_path):
    doc = _doc()
    doc["units"] = {"length": "mm", "angle": "deg"}
    for j in doc["joints"]:
        j["d"] *= 1000.0
        j["inertial"]["com"] = [c * 1000.0 for c in j["inertial"]["com"]]
        j["inertial"]["inertia"] = [v * 1e6 for v in j["inertial"]["inertia"]]
    doc["as_built"] = {k: v * 1000.0 for k, v in doc["as_built"].items()}
    mm = load_model(_write(tmp_path, doc))
    ref = load_builtin("paper-arm")
    np.testing.assert_allclose(mm.parameters, ref.parameters, atol=1e-15)
    np.testing.assert_allclose(mm.joints[2].inertial.inertia, ref.joints[2].inertial.inertia, rtol=1e-12)
    assert load_as_built(_write(tmp_path, doc)).joints[2].d == pytest.approx(0.3636)
    assert ref.joints[1].alpha == pytest.approx(math.pi / 2)


def test_yaml_round_trip(tmp_path):
    for conv in ("mdh", "dh", "urdf"):
        model = random_model(np.random.default_rng(8), 5, conv, (2,))
        save_model(model, tmp_path / f"{conv}.yaml")
        back = load_model(tmp_path / f"{conv}.yaml")
        q = np.random.default_rng(9).uniform(-0.4, 0.4, (200, 5))
        np.testing.assert_allclose(forward_kinematics(back, q), forward_kinematics(model, q), atol=1e-12)
        assert back.joint_names == model.joint_names
        assert [j.type for j in back.joints] == [j.type for j in model.joints]
        np.testing.assert_allclose(back.joint_limits, model.joint_limits, atol=1e-12)


# ----------------------------------------------------------------------------- CLI


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _assert_one_line_error(code, err, pattern):
    assert code == 2
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("robotcal: error: ")
    assert "Traceback" not in err
    import re

    assert re.search(pattern, lines[0]), lines[0]


def test_cli_bad_model_file(tmp_path, capsys):
    doc = _doc()
    doc["joints"][4]["convention"] = "craig"
    path = _write(tmp_path, doc)
    code, _, err = _run(capsys, "demo", "--model", str(path), "--out", str(tmp_path / "out"), "--quiet")
    _assert_one_line_error(code, err, r"arm\.yaml: joints\[5\]\.convention: unknown value 'craig'")
    assert not (tmp_path / "out").exists()


def test_cli_unknown_parameter(tmp_path, capsys):
    code, _, err = _run(capsys, "demo", "--params", "d*,zeta3", "--out", str(tmp_path / "o"), "--quiet")
    _assert_one_line_error(code, err, r"parameter 'zeta3' matches no parameter")


def test_cli_markers_on_a_model_without_markers_and_a_urdf_rows_fields(tmp_path, capsys):
    code, _, err = _run(capsys, "demo", "--params", "d*,markers", "--out", str(tmp_path / "o"), "--quiet")
    _assert_one_line_error(code, err, r"group 'markers' is empty: model 'paper-arm' has no marker besides the tool")
    from robotcal.core import ParameterError
    from robotcal.params import select_parameters

    urdf = random_model(np.random.default_rng(0), 3, "urdf")
    with pytest.raises(
        ParameterError, match=r"\(parameters: theta<i>, x<i>, y<i>, z<i>, rx<i>, ry<i>, rz<i> for rows 1\.\.3, gain"
    ):
        select_parameters(urdf, "d9")


def test_cli_values_that_start_with_a_dash_are_values(tmp_path, capsys):
    """After an option that takes a value, ``-foo`` is that value: the error is about it, not "expected one argument"."""
    code, _, err = _run(
        capsys, "simulate", "--model", "ur5e", "--random", "5", "--marker", "-foo,0,0", "--out", str(tmp_path / "m.npz")
    )
    _assert_one_line_error(code, err, r"--marker: expected 3 comma-separated numbers, got '-foo,0,0'")
    code, _, err = _run(capsys, "simulate", "--model", "-ur5e", "--random", "5", "--out", str(tmp_path / "m.npz"))
    _assert_one_line_error(code, err, r"unknown model '-ur5e'")


def test_cli_takes_negative_numbers_in_comma_lists(tmp_path, capsys):
    """``--marker -0.05,0,0`` is a value, not an option (argparse alone wants ``--marker=-0.05,0,0``)."""
    out = tmp_path / "m.npz"
    code, _, err = _run(
        capsys, "simulate", "--model", "ur5e", "--random", "4", "--marker", "-0.05,0,0.1",
        "--device-frame", "-2,1.5,0.3,20,-10,75", "--out", str(out), "--truth", str(tmp_path / "t.yaml"),
    )  # fmt: skip
    assert code == 0, err
    from robotcal.core import xyz_rpy_to_matrix
    from robotcal.io import read_native

    truth = load_model(tmp_path / "t.yaml")  # the simulated robot, in the world frame, marker included
    model = load_builtin("ur5e")
    np.testing.assert_allclose(truth.tool[:3, 3] - model.tool[:3, 3], model.tool[:3, :3] @ [-0.05, 0, 0.1], atol=1e-12)
    data, _ = read_native(out, model)
    D = xyz_rpy_to_matrix([-2, 1.5, 0.3], np.radians([20, -10, 75]))  # the device's pose, negative numbers and all
    p = (forward_kinematics(truth, data.q)[:, :3, 3] - D[:3, 3]) @ D[:3, :3]  # seen in the device's frame
    np.testing.assert_allclose(data.position, p, atol=1e-6)  # the simulator's settling, not the frame


def test_cli_too_few_poses(tmp_path, capsys):
    code, _, err = _run(capsys, "demo", "--poses", "2", "--out", str(tmp_path / "o"), "--quiet")
    _assert_one_line_error(
        code, err, r"2 poses give 6 equations, not more than the 6 parameters they can determine \(of 7 asked\)"
    )


@pytest.mark.slow
def test_cli_singular_problem(tmp_path, capsys):
    code, _, err = _run(capsys, "demo", "--params", "d1,base_z", "--strict", "--out", str(tmp_path / "o"), "--quiet")
    _assert_one_line_error(code, err, r"not identifiable: (d1|base_z)")
    # without --strict the base set is solved and the result says what was held
    assert main(["demo", "--params", "d1,base_z", "--out", str(tmp_path / "p"), "--quiet"]) == 0
    import json

    s = json.loads((tmp_path / "p" / "identified.json").read_text())
    assert s["unidentifiable"] in (["d1"], ["base_z"])
    assert any("not identifiable by any poses" in w for w in s["warnings"])


def test_cli_bad_noise_and_unknown_model(tmp_path, capsys):
    code, _, err = _run(capsys, "demo", "--noise-mm", "-1", "--out", str(tmp_path / "o"), "--quiet")
    _assert_one_line_error(code, err, r"--noise-mm must be a non-negative number")
    code, _, err = _run(capsys, "demo", "--model", "robot-that-is-not", "--out", str(tmp_path / "o"), "--quiet")
    _assert_one_line_error(code, err, r"unknown model 'robot-that-is-not'")


def test_cli_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--noise-mm", "lots"])
    assert exc.value.code == 2


def test_every_error_is_a_robotcal_error():
    from robotcal import core as errors

    for name in ("ModelError", "ParameterError", "DataError", "IdentifiabilityError", "SimulationError"):
        assert issubclass(getattr(errors, name), RobotcalError)


def test_library_errors_name_the_parameter_and_the_cli_its_option(tmp_path, capsys):
    """The library says ``holdout=``; the CLI shows the same error with its option ``--holdout``."""
    from conftest import measure
    from robotcal import calibrate
    from robotcal.apps.cli import PARAMETER_FLAGS, cli_message
    from robotcal.core import DataError
    from robotcal.design import candidate_poses
    from robotcal.io import write_csv

    model = load_builtin("ur5e")
    data = measure(model, candidate_poses(model, 12, seed=1))
    with pytest.raises(DataError, match=r"^holdout= must be a fraction in \[0, 0\.9\], got 0\.95$"):
        calibrate(model, data, "joint_offsets", holdout=0.95)
    with pytest.raises(DataError, match=r"^parameters='auto' needs at least 10 fit poses"):
        calibrate(model, data.subset(np.arange(8)), "auto", holdout=0.0)
    csv = write_csv(tmp_path / "m.csv", data, model)
    common = ["identify", "--model", "ur5e", "--data", str(csv), "--out", str(tmp_path / "o")]
    code, _, err = _run(capsys, *common, "--params", "joint_offsets", "--holdout", "0.95")
    _assert_one_line_error(code, err, r"m\.csv: --holdout must be a fraction in \[0, 0\.9\], got 0\.95$")
    assert "holdout=" not in err and not (tmp_path / "o").exists()
    code, _, err = _run(capsys, *common, "--params", "auto", "--holdout", "0.5")
    _assert_one_line_error(code, err, r"--params auto needs at least 10 fit poses for its cross-validation, got 6")
    # the mapping: values follow the option, switches stand alone, a name that is not a keyword stays
    assert cli_message("declare length_unit='mm' or angle_unit='deg'") == "declare --length-unit mm or --angle-unit deg"
    assert cli_message("pass repair_inertia=True to fix it") == "pass --repair-inertia to fix it"
    assert cli_message("no link 'base_link'; pass base_link=, or tip_link=l2") == (
        "no link 'base_link'; pass --base-link, or --tip-link l2"
    )
    assert cli_message("(tip_link='a b' for the arm)") == "(--tip-link 'a b' for the arm)"
    assert all(flag.startswith("--") and "_" not in flag for flag in PARAMETER_FLAGS.values())


@pytest.mark.parametrize(
    "argv, said",
    [
        (
            ["simulate", "--model", "ur5e", "--random", "5", "--errors", "-1,1"],
            r"--errors -1,1: the standard deviations",
        ),
        (["simulate", "--model", "ur5e", "--random", "5", "--errors", "1e300,1"], r"between 0 and 1000 \(mm, mrad\)"),
        (
            ["simulate", "--model", "ur5e", "--random", "5", "--seed", "-3"],
            r"--seed must be a non-negative integer, got -3",
        ),
        (
            ["simulate", "--model", "ur5e", "--random", "5", "--noise-seed", "-2"],
            r"--noise-seed must be a non-negative",
        ),
        (["poses", "--model", "ur5e", "--count", "10", "--seed", "-1"], r"--seed must be a non-negative integer"),
    ],
)
def test_cli_negative_seeds_and_implausible_errors_are_one_line(tmp_path, capsys, argv, said):
    code, _, err = _run(
        capsys, *argv, "--out", str(tmp_path / "o.npz" if argv[0] == "simulate" else tmp_path / "p.csv")
    )
    _assert_one_line_error(code, err, said)
    assert not list(tmp_path.iterdir())


def test_library_seeds_numpy_refuses_are_named():
    from robotcal import Measurements, calibrate
    from robotcal.core import DataError
    from robotcal.design import candidate_poses

    model = load_builtin("ur5e")
    q = candidate_poses(model, 12, seed=1)
    data = Measurements(q, forward_kinematics(model, q)[:, :3, 3])
    for call in (
        lambda: candidate_poses(model, 5, seed=-1),
        lambda: data.with_noise(1e-5, seed=-2),
        lambda: calibrate(model, data, "d*", seed=-3),
        lambda: calibrate(model, data, "d*", seed="x"),
    ):
        with pytest.raises(DataError, match=r"^seed= must be a non-negative integer, got "):
            call()
