"""Dynamic identification through the shared solver: joint-torque data, base parameters, two-step WLS.

The data are the as-built arm's torques from MuJoCo (``torque_cases``); the estimator starts from the
nominal model's inertials and zero friction.

How base-parameter exactness is checked: (1) noise-free, every base parameter equals the value of
the linear combination the identifiability report says it estimates (the truth's own parameter
plus its coefficients times the held parameters' offsets from nominal) to 1e-6 relative; (2) the
difference between the identified and the true parameter vector lies in the regressor's null space
on *random* states (not only on the trajectory): the identified model predicts the truth's torques
everywhere; (3) the base-set size equals the regressor's numerical rank on random states.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from robotcal.core import DataError, ParameterError
from robotcal.identification import TorqueModel, identify, measurement_model
from robotcal.io import load_builtin
from robotcal.kinematics import joint_torques, torque_regressor
from robotcal.measure import TorqueData
from robotcal.model import Inertial, Joint, RobotModel, dynamic_names, inertial_parameters, with_dynamics
from robotcal.report import write_report
from robotcal.workflow import calibrate, read_bundle, validate, write_bundle
from torque_cases import as_built, fourier, torque_data

SIGMA = np.array([1.0, 1.5, 0.8, 0.3, 0.2, 0.1])  # N m per joint: the two-step weights must tell them apart


@pytest.fixture(scope="module")
def ur5e():
    base = load_builtin("ur5e")
    return base, with_dynamics(base), as_built(base, 3)


def _random_states(model: RobotModel, count: int, seed: int):
    rng = np.random.default_rng(seed)
    lim = model.sampling_limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (count, model.n_joints))
    return q, rng.normal(0, 1.5, q.shape), rng.normal(0, 4, q.shape)


def _rank(Y: np.ndarray) -> int:
    A = Y.reshape(-1, Y.shape[-1])
    s = np.linalg.svd(A / np.maximum(np.linalg.norm(A, axis=0), 1e-300), compute_uv=False)
    return int(np.sum(s > 1e-9 * s[0]))


def _dynamic(model: RobotModel, res) -> np.ndarray:
    P = len(model.parameter_names) - len(dynamic_names(model))
    return res.parameters[P:]


@pytest.mark.slow
def test_noise_free_base_parameters_are_exact(ur5e):
    base, nominal, truth = ur5e
    data = torque_data(truth)
    res = identify(nominal, data, "inertia,friction")
    rep = res.identifiability
    names = dynamic_names(base)
    states = _random_states(base, 400, 9)
    assert len(rep.base) == _rank(torque_regressor(base, *states)) == 58
    est, pit, pi0 = _dynamic(nominal, res), inertial_parameters(truth), inertial_parameters(nominal)
    for b in rep.base:
        k = names.index(b)
        want = pit[k] + sum(
            c * (pit[names.index(j)] - pi0[names.index(j)]) for j, c in rep.combinations.get(b, {}).items()
        )
        assert abs(est[k] - want) <= 1e-6 * abs(want), b
    held = [names.index(n) for n in rep.unidentifiable]
    np.testing.assert_array_equal(est[held], pi0[held])  # the held ones stay at nominal
    Y = torque_regressor(base, *states)
    tau = Y @ pit
    assert np.abs(Y @ (est - pit)).max() < 1e-9 * np.abs(tau).max()  # the difference is in the null space
    assert res.converged and res.blocks[0].kind == "torque"


def _puma() -> RobotModel:
    """The PUMA 560's standard DH geometry (a2 0.4318, d3 0.15005, a3 0.0203, d4 0.4318 m), generic inertials."""
    a, d = (0, 0.4318, 0.0203, 0, 0, 0), (0, 0, 0.15005, 0.4318, 0, 0)
    alpha = (math.pi / 2, 0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0)
    x = Inertial(5.0, (0.01, 0.02, 0.03), (0.1, 0.12, 0.09, 0.0, 0.0, 0.0))
    joints = [
        Joint(name=f"j{i + 1}", theta=0.0, d=d[i], a=a[i], alpha=alpha[i], convention="dh", inertial=x)
        for i in range(6)
    ]
    return RobotModel("puma560", tuple(joints))


@pytest.mark.slow
def test_base_set_size_of_a_6r_industrial_arm_matches_the_literature():
    # 36 base inertial parameters of the PUMA 560's 60 standard ones (Gautier and Khalil 1990; Gautier 1991);
    # rotor inertias add 4 (Ia1 and Ia2 regroup with the links' ZZ terms), viscous, Coulomb and offset 3 per joint
    arm = with_dynamics(_puma())
    q, qd, qdd = _random_states(arm, 300, 1)
    data = TorqueData(q, qd, qdd, joint_torques(arm, q, qd, qdd))
    sizes = [
        len(identify(arm, data, spec).identifiability.base) for spec in ("inertia", "inertia,Ia*", "inertia,friction")
    ]
    assert sizes == [36, 40, 58]


@pytest.mark.slow
def test_noisy_torques_two_step_weights_and_held_out_error(ur5e):
    base, nominal, truth = ur5e
    res = identify(nominal, torque_data(truth, sigma=SIGMA, noise_seed=11), "inertia,friction")
    got = np.array([res.noise_sigmas[f"tau{c + 1}"] for c in range(6)])
    np.testing.assert_allclose(got, SIGMA, rtol=0.1)  # each joint's noise, estimated from its own residuals
    held = torque_data(truth, count=500, seed=7, sigma=SIGMA, noise_seed=12)  # another trajectory
    fitted = nominal.with_parameters(res.parameters)
    pred = joint_torques(fitted, held.q, held.qd, held.qdd)
    rms = np.sqrt(np.mean((held.tau - pred) ** 2, axis=0))
    assert np.all(rms <= 1.5 * SIGMA), rms / SIGMA
    clean = joint_torques(truth, held.q, held.qd, held.qdd)
    assert np.all(np.sqrt(np.mean((clean - pred) ** 2, axis=0)) <= 0.5 * SIGMA)


def _scatter_ratio(ur5e, seeds) -> float:
    """trace(mean predicted covariance) / trace(scatter of the estimates), both of the scaled base parameters."""
    _, nominal, truth = ur5e
    data = torque_data(truth, count=600, dt=0.03)
    clean = data.tau
    est, cov, names = [], [], None
    for s in seeds:
        noisy = TorqueData(
            data.q, data.qd, data.qdd, clean + np.random.default_rng(s).normal(0, 1, clean.shape) * SIGMA
        )
        res = identify(nominal, noisy, "inertia,friction", prior="off")
        assert names is None or res.names == names  # one base set for every seed
        names = res.names
        scale = np.array([nominal.parameter_scales[nominal.parameter_index(n)] for n in res.names])
        est.append(res.identified / scale)
        cov.append(res.covariance / np.outer(scale, scale))
    return float(np.trace(np.mean(cov, axis=0)) / np.trace(np.cov(np.array(est).T)))


@pytest.mark.study  # a multi-seed study
def test_standard_errors_match_the_scatter_over_a_few_seeds(ur5e):
    assert 0.6 <= _scatter_ratio(ur5e, range(12)) <= 1.5


@pytest.mark.study
def test_standard_errors_match_the_scatter_over_200_seeds(ur5e):
    assert 0.85 <= _scatter_ratio(ur5e, range(200)) <= 1.15


@pytest.mark.slow
def test_jacobian_columns_against_finite_differences(ur5e):
    base, nominal, truth = ur5e
    data = torque_data(truth, count=40)
    m = TorqueModel(data, kinematic=True)
    phi = nominal.parameters + np.r_[np.random.default_rng(2).normal(0, 1e-3, len(base.parameter_names)), np.zeros(84)]
    r, J, Jn = m.jacobian(nominal, phi)
    assert J.shape == (40, 6, len(phi)) and Jn.shape == (40, 6, 0)
    np.testing.assert_allclose(r, m.residual(nominal, phi), rtol=0, atol=1e-12)
    h = 1e-6
    k = len(base.parameter_names)  # every kinematic column; the torque is linear in the 84 others: a sample
    columns = np.r_[np.arange(k), k + np.random.default_rng(3).choice(84, 12, replace=False)]
    for c in columns:
        e = np.zeros_like(phi)
        e[c] = h
        fd = -(m.residual(nominal, phi + e) - m.residual(nominal, phi - e)) / (2 * h)
        np.testing.assert_allclose(J[:, :, c], fd, rtol=1e-5, atol=1e-5, err_msg=nominal.parameter_names[c])
    assert not TorqueModel(data).jacobian(nominal, phi)[1][:, :, : len(base.parameter_names)].any()
    res = identify(nominal, data, "inertia,friction", check_jacobian=True)
    assert res.jacobian_check["relative_error"] < 1e-6


@pytest.mark.slow
def test_calibrate_bundle_validate_and_report(ur5e, tmp_path):
    _, nominal, truth = ur5e
    data = torque_data(truth, sigma=SIGMA, noise_seed=4)
    c = calibrate(nominal, data, "inertia,friction", holdout=0.3, seed=0)
    hold = c.holdout.comparison
    assert (
        hold.kind == "torque" and hold.poses == 300 and list(c.poses.held_out) == list(range(700, 1000))
    )  # the last 30 %
    # the comparison's figures are the norms over the joints, times 1e3 (the validation layer's mm)
    assert hold.verdict == "better" and hold.after.rms < 1.2e3 * np.linalg.norm(SIGMA) < hold.before.rms / 3
    write_bundle(c, tmp_path / "dyn", data)
    bundle = read_bundle(tmp_path / "dyn")
    v = validate(bundle, torque_data(truth, count=300, seed=8, sigma=SIGMA))
    assert v["blocks"][0]["kind"] == "torque" and v["blocks"][0]["verdict"] == "better"
    page = write_report(tmp_path / "dyn").read_text()
    assert "torque error [N m]" in page
    assert "Residuals per fit sample and per quantity" in page and "per fit pose and per axis" not in page
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from robotcal.io import load_model

        written = load_model(tmp_path / "dyn" / "calibrated.yaml")
    np.testing.assert_allclose(inertial_parameters(written), inertial_parameters(c.calibrated), rtol=1e-12, atol=1e-12)


def test_bad_input_is_named(ur5e):
    base, nominal, truth = ur5e
    data = torque_data(truth, count=30)
    with pytest.raises(ParameterError, match=r"group 'inertia'.*with_dynamics\(model\)"):
        identify(base, data, "inertia")
    with pytest.raises(
        DataError, match=r"the vector of model 'ur5e' has none: add them with robotcal.model.with_dynamics"
    ):
        identify(base, data, "tool")
    t, q, qd, qdd = fourier(5, 30, 0.01, 0)
    with pytest.raises(DataError, match="torque data have 5 joint columns, model 'ur5e' has 6 joints"):
        measurement_model(nominal, TorqueData(q, qd, qdd, qd))
    swapped = TorqueData(data.q, data.qd, data.qdd, data.tau, joint_names=data.joint_names[::-1])
    with pytest.raises(DataError, match=r"torque data columns are joints \['wrist_3', .*in this order"):
        measurement_model(nominal, swapped)


@pytest.mark.slow
def test_physical_fit_of_a_short_low_excitation_trajectory(ur5e):
    from robotcal.identification import physical_fit
    from robotcal.model import pseudo_inertia

    _, nominal, truth = ur5e
    short = torque_data(truth, count=150, dt=0.02, seed=0, amp=0.15, sigma=SIGMA, noise_seed=100)  # 3 s, 0.15 rad
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the plain fit's weak-direction warnings
        res = identify(nominal, short, "inertia,friction")
    plain = inertial_parameters(nominal.with_parameters(res.parameters))
    worst = np.linalg.eigvalsh(pseudo_inertia(plain[:60].reshape(6, 10)))[:, 0]
    assert np.sum(worst < 0) >= 3  # the plain fit is no rigid body on several links
    assert any(j.inertial is None for j in nominal.with_parameters(res.parameters).joints)
    ph = physical_fit(nominal, short, res, max_evaluations=150)
    assert all(after > 0 for _, after in ph.min_eigenvalues.values())
    assert all(j.inertial is not None for j in ph.model.joints)  # every link a rigid body: it simulates
    assert {f"link {k} pseudo-inertia" for k in np.flatnonzero(worst < 0) + 1} <= set(ph.active)
    drive = ph.parameters[60:].reshape(6, 4)
    assert np.all(drive[:, [0, 1, 3]] >= 0)  # fv, fc, Ia
    held = torque_data(truth, count=500, seed=77, sigma=SIGMA, noise_seed=5)  # a rich trajectory held out
    err = lambda pi: np.sqrt(np.mean((held.tau - joint_torques(nominal, held.q, held.qd, held.qdd, dynamic=pi)) ** 2))  # noqa: E731
    assert err(ph.parameters) <= 1.1 * err(plain)
    assert ph.to_dict()["active_constraints"] == list(ph.active) and ph.regularisation == 0.01
