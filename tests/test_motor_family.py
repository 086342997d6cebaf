"""The coupled wrist's motor family: rotor inertia and friction at a motor's speed, reflected by C^T.

Motor 6 of a coupled wrist turns at (C qd)_6 = c65 qd5 + qd6; its terms load joints 5 and 6 through
C^T. The columns are checked against the formula and against the power the motor dissipates, the
family against a noise-free synthetic log (recovered to 1e-6), and a model without coupling is the
same vector and the same regressor.
"""

from __future__ import annotations

import numpy as np
import pytest

from robotcal.core import ModelError
from robotcal.identification import identify
from robotcal.io import load_builtin, load_model, save_model
from robotcal.kinematics import joint_torques, torque_regressor
from robotcal.measure import TorqueData
from robotcal.model import Motors, dynamic_names, inertial_parameters, with_dynamics, with_motors
from torque_cases import as_built, fourier

C65 = 0.5  # motor 6 also turns 0.5 times joint 5


def _coupling(n: int = 6) -> np.ndarray:
    C = np.eye(n)
    C[5, 4] = C65
    return C


@pytest.fixture(scope="module")
def arm():
    base = load_builtin("ur5e")
    return base, with_motors(with_dynamics(base), _coupling())


def test_family_names_and_no_family_without_coupling(arm):
    base, m = arm
    assert [p.name for p in m.families[-1].params(m)] == ["Iam6", "fvm6", "fcm6"]
    assert dynamic_names(m)[-3:] == ("Iam6", "fvm6", "fcm6") and len(dynamic_names(m)) == 14 * 6 + 3
    plain = with_dynamics(base)
    assert with_motors(plain, np.eye(6)) is plain  # no motor drives two joints: nothing added
    _, q, qd, qdd = fourier(6, 50, 0.01, 4)
    a, b = torque_regressor(plain, q, qd, qdd), torque_regressor(m, q, qd, qdd)
    assert b.shape[-1] == a.shape[-1] + 3
    np.testing.assert_array_equal(b[..., :-3], a)  # the other columns unchanged, to the bit
    with pytest.raises(ModelError, match="coupling is 5x5, the model has 6 joints"):
        _ = with_motors(plain, np.eye(5) + np.eye(5, k=1)).parameter_names


def test_columns_formula_power_and_finite_differences(arm):
    _, m = arm
    _, q, qd, qdd = fourier(6, 200, 0.01, 5)
    qd[:5, 4], qd[:5, 5] = 0.02, -0.01  # motor speed 0.02 * 0.5 - 0.01 = 0: in any dead band
    Y = torque_regressor(m, q, qd, qdd, deadband=1e-3)[..., -3:]
    v, a = C65 * qd[:, 4] + qd[:, 5], C65 * qdd[:, 4] + qdd[:, 5]
    for k, x in enumerate((a, v, np.where(np.abs(v) > 1e-3, np.sign(v), 0.0))):
        np.testing.assert_allclose(Y[:, 4, k], C65 * x, rtol=0, atol=1e-15)
        np.testing.assert_allclose(Y[:, 5, k], x, rtol=0, atol=1e-15)
        assert not Y[:, :4, k].any()
    assert not Y[:5, :, 2].any()  # at rest within the dead band
    # the power the joints deliver to the motor's terms is the motor's own: qd . tau = qd_m tau_m
    vals = {"Iam6": 0.01, "fvm6": 0.6, "fcm6": 2.0}
    tau = Y @ np.array(list(vals.values()))
    tau_m = vals["Iam6"] * a + vals["fvm6"] * v + vals["fcm6"] * np.where(np.abs(v) > 1e-3, np.sign(v), 0.0)
    np.testing.assert_allclose(np.sum(qd * tau, axis=1), v * tau_m, rtol=1e-12, atol=1e-14)
    # joint_torques of the folded model adds exactly these; central differences in each value recover its column
    k0 = len(dynamic_names(m)) - 3
    pi = inertial_parameters(m)
    for k in range(len(vals)):
        up, dn = pi.copy(), pi.copy()
        up[k0 + k] += 1e-6
        dn[k0 + k] -= 1e-6
        fd = (
            joint_torques(m, q, qd, qdd, dynamic=up, deadband=1e-3)
            - joint_torques(m, q, qd, qdd, dynamic=dn, deadband=1e-3)
        ) / 2e-6
        np.testing.assert_allclose(fd, Y[..., k], rtol=1e-7, atol=1e-7)


@pytest.mark.slow
def test_noise_free_recovery_of_the_motor_terms(arm):
    base, m = arm
    truth_vals = {"Iam6": 0.0096, "fvm6": 0.62, "fcm6": 1.95}
    truth = with_motors(as_built(base, 3), _coupling(), truth_vals)
    t, q, qd, qdd = fourier(6, 400, 0.02, 7)
    data = TorqueData(q, qd, qdd, joint_torques(truth, q, qd, qdd), time=t, joint_names=base.joint_names)
    res = identify(m, data, "inertia,friction,motor", prior="off", check_jacobian=True)
    assert res.jacobian_check["relative_error"] < 1e-6  # the torque model's Jacobian, motor columns too, against FD
    rep = res.identifiability
    assert {"Iam6", "fvm6", "fcm6"} <= set(rep.base) and len(rep.base) == 58 + 3  # 58: the arm's without them
    got = dict(zip(m.parameter_names, res.parameters))
    for name, want in truth_vals.items():
        assert not rep.combinations.get(name)  # in no combination: identified on their own
        assert abs(got[name] - want) <= 1e-6 * abs(want), (name, got[name])
    pred = joint_torques(m.with_parameters(res.parameters), q, qd, qdd)
    assert np.abs(pred - data.tau).max() <= 1e-6 * np.abs(data.tau).max()
    # without the motor family the same data are not explained
    plain = identify(with_dynamics(base), data, "inertia,friction", prior="off")
    assert np.sqrt(np.mean(plain.residuals**2)) > 100 * max(np.sqrt(np.mean(res.residuals**2)), 1e-12)


def test_yaml_round_trip_keeps_the_coupling_and_values(arm, tmp_path):
    _, m = arm
    m2 = m.with_parameters({"Iam6": 0.01, "fvm6": 0.5, "fcm6": 1.5})
    save_model(m2, tmp_path / "m.yaml")
    back = load_model(tmp_path / "m.yaml")
    fam = next(f for f in back.families if f.kind == "motor")
    assert isinstance(fam, Motors) and np.array_equal(np.array(fam.coupling), _coupling())
    assert fam.value("fvm6") == 0.5 and back.parameter_names == m2.parameter_names


def _log(path, model, coupling, values, count=3000, seed=8):
    """A coupled wrist's log written as a real one: motor-side positions (ratios, coupling), motor torques."""
    from robotcal.io import write_torque_log
    from robotcal.measure import Drive

    truth = with_motors(as_built(model, 3), coupling, values)
    t, q, qd, qdd = fourier(6, count, 0.002, seed, f0=0.25, amp=0.4)
    drive = Drive.of(model.joint_names, ratios=[50, 50, 50, 30, 30, 30], coupling=coupling)
    theta, effort = drive.to_log(q, joint_torques(truth, q, qd, qdd))
    return write_torque_log(path, t, theta, effort, model.joint_names)


@pytest.mark.study  # two CLI runs with reports, about 5 s of CPU alone: make test-studies
def test_cli_adds_the_motor_terms_of_a_coupled_log_and_states_it(arm, tmp_path, capsys):
    import json

    from robotcal.apps.cli import main

    base, _ = arm
    want = {"Iam6": 0.0096, "fvm6": 0.62, "fcm6": 1.95}
    path = _log(tmp_path / "wrist.csv", base, _coupling(), want, count=1500)
    argv = [
        "dynamics",
        "--model",
        "ur5e",
        "--data",
        str(path),
        "--ratios",
        "50,50,50,30,30,30",
        "--coupling",
        "6,5=0.5",
        "--cutoff",
        "40",
    ]
    rms = {}
    for name, extra in (("motor", []), ("plain", ["--no-motor-terms"])):
        assert main([*argv, *extra, "--out", str(tmp_path / name)]) == 0
        out = capsys.readouterr().out
        res = json.loads((tmp_path / name / "result.json").read_text())
        mt, rms[name] = res["dynamics"]["motor_terms"], np.array(res["dynamics"]["calibrated"]["relative_rms"])
        assert mt["motors"] == [6] and mt["joints"] == {"motor6": ["wrist_2", "wrist_3"]}
        assert mt["added"] is (name == "motor") and "Coupled wrist: motor 6 turns with wrist_2, wrist_3" in out
        par = {p["name"]: p for p in res["parameters"]}
        assert "Coupled wrist: motor 6 turns with wrist_2, wrist_3" in (tmp_path / name / "report.html").read_text()
        per = mt["held_out_per_motor"]  # the logged efforts' errors: noise-free, as small as the joints'
        assert per["motors"][4:] == ["motor5", "motor6"] and "Held-out RMS per motor" in out
        assert name == "plain" or max(per["relative_rms"][4:]) < 0.06, per
        if name == "motor":
            assert mt["parameters"] == ["Iam6", "fvm6", "fcm6"] and "added Iam6, fvm6, fcm6" in out
            for k, v in want.items():  # filtered, differentiated positions, smoothed Coulomb jumps: close, not exact
                assert abs(par[k]["identified"] - v) <= max(0.1 * v, 3 * par[k]["std"]), (k, par[k])
        else:
            assert "Iam6" not in par
    assert rms["motor"][4:].max() < 0.06 and rms["plain"][4:].min() > 4 * rms["motor"][4:].max(), rms


@pytest.mark.study  # two CLI runs with reports, about 6 s of CPU: make test-studies (the regressor's bits: above)
def test_cli_without_coupling_writes_the_same_bytes(arm, tmp_path):
    from robotcal.apps.cli import main

    base, _ = arm
    path = _log(tmp_path / "plain.csv", base, np.eye(6), {}, count=600)
    argv = ["dynamics", "--model", "ur5e", "--data", str(path), "--ratios", "50,50,50,30,30,30", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--no-motor-terms", "--out", str(tmp_path / "b")]) == 0
    a, b = ((tmp_path / d / "result.json").read_bytes() for d in "ab")
    assert a == b and b"motor" not in a


@pytest.mark.slow
def test_physical_fit_keeps_the_motor_terms_non_negative(arm):
    from robotcal.identification import physical_fit

    base, m = arm
    truth = with_motors(as_built(base, 3), _coupling(), {"Iam6": 0.0096, "fvm6": -0.3, "fcm6": 1.95})  # fvm6 < 0
    t, q, qd, qdd = fourier(6, 300, 0.02, 7)
    data = TorqueData(q, qd, qdd, joint_torques(truth, q, qd, qdd), time=t, joint_names=base.joint_names)
    res = identify(m, data, "inertia,friction,motor", prior="off")
    assert abs(dict(zip(m.parameter_names, res.parameters))["fvm6"] + 0.3) < 1e-6  # the plain fit follows the data
    ph = physical_fit(m, data, res)
    got = dict(zip(ph.names, ph.parameters))
    assert 0.0 <= got["fvm6"] <= 1e-9 and "fvm6 >= 0" in ph.active, (got["fvm6"], ph.active)
    assert abs(got["fcm6"] - 1.95) < 0.05 * 1.95
