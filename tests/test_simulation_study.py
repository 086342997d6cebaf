"""The simulation study in Python (:func:`robotcal.simulation.study`) is ``robotcal simulate``.

The command line is a thin command over the function: for the same inputs, seeds and date, the
files that each writes are the same bytes. The study measures the drawn truth (its points are
the truth's kinematics, in the device frame), the seeds keep the robot, the poses and the noise
apart, and bad arguments are refused naming the Python parameter.
"""

from __future__ import annotations

import numpy as np
import pytest

import robotcal.simulation._study as study_module
from robotcal import load_builtin, load_robot
from robotcal.apps.cli import main
from robotcal.core import DataError
from robotcal.kinematics import forward_kinematics
from robotcal.simulation import Noise, PointPlan, SetPlan, study

DATE = "2026-01-01T00:00:00+00:00"

CASES = {
    "points": (
        "--model ur5e --random 8 --errors 1,1 --gain-errors 100 --marker 0,0,0.1 --device-frame 3,0,1,0,0,180 "
        "--orientation --noise-mm 0.05 --noise-mrad 0.1 --joint-noise-mrad 0.01 --seed 2 --noise-seed 5",
        "m.npz",
        lambda: study(
            load_builtin("ur5e"),
            points=PointPlan(random=8, device_frame=(3.0, 0.0, 1.0, 0.0, 0.0, np.radians(180.0)), orientation=True),
            noise=Noise(position=0.05 * 1e-3, joint=0.01 * 1e-3, orientation=0.1 * 1e-3),  # the CLI's mm -> m
            errors=(1e-3, 1e-3),
            gain_std=100 * 1e-6,
            marker=(0.0, 0.0, 0.1),
            seed=2,
            noise_seed=5,
            date=DATE,
        ),
    ),
    "mixed": (
        "--model ur5e --kind point,plane,distance --random 5 --planes 2 --contacts 3 --pairs 4 --errors 0.5,0.5 "
        "--noise-mm 0.02 --seed 1",
        "m.npz",
        lambda: study(
            load_builtin("ur5e"),
            kinds=("point", "plane", "distance"),
            points=PointPlan(random=5),
            sets=SetPlan(planes=2, contacts=3, pairs=4),
            noise=Noise(position=0.02 * 1e-3),
            errors=(0.5 * 1e-3, 0.5 * 1e-3),
            seed=1,
            date=DATE,
        ),
    ),
    "csv": (
        "--model paper-arm --as-built --trajectory heldout --duration 2 --sample-dt 0.5 --noise-mm 0.01",
        "m.csv",
        lambda: study(
            load_robot("paper-arm", as_built=True),
            points=PointPlan(trajectory="heldout", duration=2.0, sample_dt=0.5),
            noise=Noise(position=0.01 * 1e-3),
            date=DATE,
        ),
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_the_command_line_writes_the_bytes_of_the_python_study(case, tmp_path, monkeypatch, capsys):
    options, name, python = CASES[case]
    monkeypatch.setattr(study_module, "_now", lambda: DATE)  # the command line's date: now
    cli_out, cli_truth = tmp_path / f"cli_{name}", tmp_path / "cli_truth.yaml"
    argv = ["simulate", *options.split(), "--out", str(cli_out), "--truth", str(cli_truth), "--quiet"]
    units = ["--length-unit", "mm", "--angle-unit", "deg"] if name.endswith(".csv") else []
    assert main(argv + units) == 0, capsys.readouterr().err
    s = python()
    py_out, py_truth = tmp_path / f"py_{name}", tmp_path / "py_truth.yaml"
    units_py = {"length_unit": "mm", "angle_unit": "deg"} if name.endswith(".csv") else {}
    assert s.write(py_out, truth=py_truth, **units_py) == [py_out, py_truth]
    assert py_out.read_bytes() == cli_out.read_bytes()
    assert py_truth.read_bytes() == cli_truth.read_bytes()
    assert len(s.blocks) == (3 if case == "mixed" else 1)
    if case == "mixed":  # the set-up's truth is the truth file's first line
        assert py_truth.read_text().startswith(study_module.SETUP_COMMENT) and set(s.setup) >= {"planes", "pairs"}


@pytest.fixture(scope="module")
def ur5e():
    return load_builtin("ur5e")


def test_the_points_are_the_truths_kinematics_in_the_device_frame(ur5e):
    frame = (0.5, -0.2, 0.3, 0.1, -0.2, 0.3)
    s = study(ur5e, points=PointPlan(random=6, device_frame=frame), errors=(1e-3, 1e-3), marker=(0, 0, 0.1), seed=4)
    points = s.blocks[0]
    assert s.truth is not s.model and points.orientation is None and s.meta["measured"] == ["position"]
    world = forward_kinematics(s.truth, points.q)[:, :3, 3]  # the drawn truth at the recorded joint values
    seen = world @ np.linalg.inv(s.device)[:3, :3].T + np.linalg.inv(s.device)[:3, 3]
    np.testing.assert_allclose(points.position, seen, rtol=0, atol=1e-9)
    nominal = forward_kinematics(s.model, points.q)[:, :3, 3] @ np.linalg.inv(s.device)[:3, :3].T
    assert np.abs(points.position - nominal - np.linalg.inv(s.device)[:3, 3]).max() > 1e-3  # the errors show
    yaw = s.meta["device"].split("[")[1].rstrip("]").split(", ")
    assert [float(v) for v in yaw] == pytest.approx([0.5, -0.2, 0.3, *np.degrees(frame[3:])], rel=1e-11)


def test_a_csv_file_refuses_the_orientations_it_cannot_hold(ur5e, tmp_path):
    s = study(ur5e, points=PointPlan(random=3, orientation=True), noise=Noise(orientation=1e-4))
    assert s.blocks[0].orientation.shape == (3, 3, 3) and s.meta["measured"] == ["position", "orientation"]
    with pytest.raises(DataError, match=r"m.csv.*a CSV file holds positions only"):
        s.write(tmp_path / "m.csv")
    assert not (tmp_path / "m.csv").exists()
    assert s.write(tmp_path / "m.npz") == [tmp_path / "m.npz"]


@pytest.mark.slow
def test_the_seeds_keep_the_robot_the_poses_and_the_noise_apart(ur5e):
    def run(**k):
        return study(ur5e, points=PointPlan(random=30), errors=(1e-3, 1e-3), **k)

    quiet = run(seed=1)
    noisy = run(seed=1, noise=Noise(position=1e-4, joint=1e-5), noise_seed=9)
    assert np.array_equal(quiet.truth.parameters, noisy.truth.parameters)  # the same robot
    assert np.array_equal(quiet.blocks[0].command, noisy.blocks[0].command)  # at the same poses
    dp = noisy.blocks[0].position - quiet.blocks[0].position
    dq = noisy.blocks[0].q - quiet.blocks[0].q
    assert 0.75e-4 < dp.std() < 1.25e-4 and 0.75e-5 < dq.std() < 1.25e-5 and abs(dp.mean()) < 3e-5
    other = run(seed=1, error_seed=2)
    assert np.array_equal(other.blocks[0].command, quiet.blocks[0].command)
    assert not np.array_equal(other.truth.parameters, quiet.truth.parameters)  # another robot, the same poses
    again = run(seed=1, noise=Noise(position=1e-4, joint=1e-5), noise_seed=9)
    assert np.array_equal(again.blocks[0].position, noisy.blocks[0].position)  # same seeds, same numbers


@pytest.mark.parametrize(
    "call, pattern",
    [
        (lambda m: PointPlan(poses=np.zeros((2, 6)), random=3), r"give either poses= or random="),
        (lambda m: PointPlan(random=0), r"random= must be a positive number of poses, got 0"),
        (lambda m: PointPlan(trajectory="circle"), r"trajectory= must be one of paper, heldout"),
        (lambda m: PointPlan(device_frame=(0, 0, 0, 0, np.nan, 0)), r"device_frame= must be 6 finite numbers"),
        (lambda m: SetPlan(contacts=2), r"contacts= must be at least 3"),
        (lambda m: SetPlan(bar_length=-0.3), r"bar_length= must be a finite positive length"),
        (lambda m: Noise(position=-1e-4), r"position= must be a finite non-negative noise level"),
        (lambda m: study(m, kinds=("point", "laser")), r"kinds= must list some of point, plane, distance"),
        (lambda m: study(m, kinds=("plane",), points=PointPlan(random=3)), r"points= is the plan of kinds= 'point'"),
        (lambda m: study(m, noise=Noise(orientation=1e-3)), r"orientation noise needs .*orientation=True"),
        (lambda m: study(m, marker=(0.0, 0.1)), r"marker= must be 3 finite numbers"),
    ],
)
def test_bad_study_arguments_name_the_parameter(ur5e, call, pattern):
    with pytest.raises(DataError, match=pattern):
        call(ur5e)


@pytest.mark.parametrize("kind", ["plane", "distance"])
def test_a_pose_that_does_not_settle_says_what_it_was_for(ur5e, kind, tmp_path, capsys):
    from robotcal.simulation import SettleError

    with pytest.raises(SettleError) as e:
        study(ur5e, kinds=(kind,), settle_time=0.01)
    assert e.value.kind == kind and e.value.settle_time == 0.01 and e.value.gravity_compensation is False
    assert (
        main(["simulate", "--model", "ur5e", "--kind", kind, "--settle-time", "0.01", "--out", str(tmp_path / "m.npz")])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"robotcal: error: --kind {kind}: a pose did not settle within 0.01 s: joint ")
    assert err.rstrip().endswith("raise --settle-time, --servo-bandwidth or --kp, or give --gravity-compensation on")
    assert not (tmp_path / "m.npz").exists()
