"""``robotcal dynamics``: a simulated torque log of a built-in arm, identified from the command line.

``robotcal simulate --kind torque`` drives the nominal UR5e in MuJoCo with viscous and Coulomb friction
and white torque noise; ``robotcal dynamics`` starts from the same inertials with *zero* friction, so
the held-out error is below the noise only if friction and inertia were identified (with the nominal
model the friction alone, 0.3 N m + 0.5 N m s/rad times up to 1 rad/s, is above 1.5 sigma).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from robotcal.apps.cli import main
from robotcal.core import DataError
from robotcal.io import load_builtin, load_robot, read_torque_log
from robotcal.kinematics import joint_torques
from robotcal.measure import filter_log

SIGMA = 0.2  # N m, every joint
FRICTION = ("--viscous", "0.5", "--coulomb", "0.3")


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("dyn") / "log.csv"
    code = main(
        ["simulate", "--model", "ur5e", "--kind", "torque", "--duration", "6", "--torque-noise", str(SIGMA)]
        + [*FRICTION, "--seed", "3", "--out", str(path), "--quiet"]
    )
    assert code == 0
    return path


@pytest.mark.pipeline
def test_held_out_torque_rms_within_the_noise(log, tmp_path, capsys):
    code, out, err = _run(
        capsys, "dynamics", "--model", "ur5e", "--data", log, "--out", tmp_path / "r", "--json", "--physical"
    )
    assert code == 0, err
    summary = json.loads(out)
    dyn = summary["dynamics"]
    assert json.loads((tmp_path / "r" / "result.json").read_text())["dynamics"] == dyn
    rms = np.array(dyn["calibrated"]["torque_rms"])
    assert rms.shape == (6,) and np.all(rms <= 1.5 * SIGMA), rms / SIGMA
    # the nominal model (no friction) on the same held-out samples is far off: the figure above can fail
    model = load_builtin("ur5e")
    held = filter_log(read_torque_log(log, model), cutoff=10.0).to_data()
    held = held.subset(np.arange(len(held) - dyn["held_out_samples"], len(held)))
    nominal = np.sqrt(np.mean((held.tau - joint_torques(model, held.q, held.qd, held.qdd)) ** 2, axis=0))
    assert np.all(nominal > 1.5 * SIGMA) and np.all(rms < nominal / 3), (nominal, rms)
    assert {"calibrated.yaml", "calibrated.urdf", "result.json", "report.html"} <= set(summary["files"])
    report = (tmp_path / "r" / "report.html").read_text()  # the dynamics report, beside result.json
    assert "Dynamics: joint torques" in report and "residual spectrum per joint" in report
    assert "physically consistent fit" in report and f"margin {dyn['physical']['margin']:g}" in report
    # --physical: every link a rigid body, written as a model that loads with its inertials
    phys = dyn["physical"]
    assert np.all(np.array(phys["torque_rms"]) < nominal), (phys["torque_rms"], nominal)
    written = load_robot(str(tmp_path / "r" / "physical.yaml"))
    assert all(j.inertial is not None for j in written.joints)
    if "physical.xml" in phys["files"]:  # MuJoCo compiled it
        assert all(j.inertial is not None for j in load_robot(str(tmp_path / "r" / "physical.xml")).joints)
    else:  # and if it did not, the result says why and no file is there
        assert "physical.xml is not written" in phys["notes"][0] and not (tmp_path / "r" / "physical.xml").exists()


@pytest.mark.pipeline
def test_bad_input_exits_2_naming_the_file_and_row(log, tmp_path, capsys):
    lines = log.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("time,")) + 1
    lines[first + 10], lines[first + 11] = lines[first + 11], lines[first + 10]  # time goes back
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    code, _, err = _run(capsys, "dynamics", "--model", "ur5e", "--data", bad, "--out", tmp_path / "r")
    assert code == 2 and "Traceback" not in err
    assert "bad.csv" in err and "row" in err and "time" in err, err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_a_log_with_an_excluded_joint_is_refused_by_name(log):
    model = load_builtin("ur5e")
    filtered = filter_log(read_torque_log(log, model), cutoff=10.0)
    data = filtered.to_data()
    assert data.joint_names == model.joint_names and len(data) == len(filtered)
    np.testing.assert_array_equal(data.qdd, filtered.qdd)
    with pytest.raises(DataError, match="wrist_3.*excluded"):
        type(filtered)(
            filtered.time,
            filtered.q,
            filtered.tau,
            filtered.joint_names,
            excluded=("wrist_3",),
            qd=filtered.qd,
            qdd=filtered.qdd,
        ).to_data()
    with pytest.raises(DataError, match="filter it first"):
        read_torque_log(log, model).to_data()


@pytest.mark.study  # the real-drive log, a long pipeline: make test-studies
def test_a_real_drives_log_is_identified_as_the_clean_one(tmp_path, capsys):
    """Ratio -48, a coupled wrist, currents with drive gains, 5 kHz, rests at both ends and 0.02 s of
    timestamp jitter, read with the dynamics options: the held-out error is within 10 % of the same
    identification on the clean simulated torques (joint-side, torques, even times)."""
    drive = ["--ratios", "100,100,-48,50,50,50", "--coupling", "6,5=0.5", "--gains", "0.5,0.5,0.3,0.1,0.1,0.08"]
    common = ["--model", "ur5e", "--kind", "torque", "--duration", "6", "--sample-rate", "5000", "--rest", "0.5,0.5"]
    common += [*FRICTION, "--torque-noise", str(SIGMA), "--seed", "3", "--quiet"]
    assert main(["simulate", *common, *drive, "--jitter", "0.02", "--out", str(tmp_path / "drive.csv")]) == 0
    assert main(["simulate", *common, "--out", str(tmp_path / "clean.csv")]) == 0
    read = ["--rest-velocity", "0.01", "--decimate", "10", "--json"]
    rms = {}
    for name, extra in (
        # the simulated arm has friction per joint only: the same model as the clean log's, no motor terms
        (
            "drive",
            [*drive, "--effort", "current", "--sample-time", "0.0002", "--time-tolerance", "0.02", "--no-motor-terms"],
        ),
        ("clean", []),
    ):
        argv = ["dynamics", "--model", "ur5e", "--data", tmp_path / f"{name}.csv", "--out", tmp_path / name]
        code, out, err = _run(capsys, *argv, *read, *extra)
        assert code == 0, err
        dyn = json.loads(out)["dynamics"]
        rms[name] = np.array(dyn["calibrated"]["torque_rms"])
        if (
            name == "drive"
        ):  # a motor of one joint alone (1-4; 6, which joint 6 alone reflects): the same relative error
            per = np.array(dyn["motor_terms"]["held_out_per_motor"]["relative_rms"])
            np.testing.assert_allclose(
                per[[0, 1, 2, 3, 5]], np.array(dyn["calibrated"]["relative_rms"])[[0, 1, 2, 3, 5]], rtol=1e-9
            )
    assert np.all(rms["clean"] <= 1.5 * SIGMA)
    assert np.all(np.abs(rms["drive"] - rms["clean"]) <= 0.1 * rms["clean"]), rms
