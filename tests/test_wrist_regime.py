"""What a coupled wrist's held-out comparison rests on: errors per motor, and whether the joints turn with the motor.

A coupled joint's torque is a sum of motors' torques (tau5 = r5 tau_m5 + r6 C65 tau_m6), so its relative
error can be large where they cancel; and the split between a joint's own friction and its motor's
(fc5 and fcm6) is told apart only by the samples where the joint turns against the motor. ``robotcal
dynamics`` states both (``dynamics.motor_terms.held_out_per_motor``, ``turns_with_motor``,
``extrapolated``); these tests check them on constructed states, where the answers are known.
"""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from robotcal.apps._dynamics import motor_checks
from robotcal.io import load_builtin
from robotcal.kinematics import joint_torques
from robotcal.measure import Drive, TorqueData
from robotcal.model import turns_with_motor, with_dynamics, with_motors
from torque_cases import as_built

RATIOS = [50, 50, 50, 30, 30, 30]
C65 = 0.5  # motor 6 also turns 0.5 times joint 5


def _coupling() -> np.ndarray:
    C = np.eye(6)
    C[5, 4] = C65
    return C


def _states(count: int, qd5: float, qd6: float, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, (count, 6))
    qd = rng.uniform(0.2, 1.0, (count, 6)) * rng.choice([-1, 1], (count, 6))
    qd[:, 4], qd[:, 5] = qd5, qd6
    return q, qd, rng.normal(0, 1, (count, 6))


def _wrist() -> np.ndarray:
    qd = np.zeros((100, 6))
    qd[:70, 4], qd[:70, 5] = 1.0, 1.0  # motor 6 at 0.5 + 1 = 1.5: both joints turn with it
    qd[70:, 4], qd[70:, 5] = 1.0, -2.0  # motor 6 at 0.5 - 2 = -1.5: joint 5 against it, joint 6 with it
    return qd


def test_share_of_samples_turning_with_the_motor():
    qd = _wrist()
    assert turns_with_motor(_coupling(), qd) == {5: {4: pytest.approx(0.7), 5: 1.0}}
    C = _coupling()
    C[5, 4] = -C65  # a negative coupling: joint 5's share of the motor's speed is -0.5 qd5
    assert turns_with_motor(C, qd) == {5: {4: pytest.approx(0.3), 5: 1.0}}  # motor at -0.5 + 1, -0.5 - 2
    slow = qd.copy()
    slow[:40, 4] = 0.01  # inside a 0.05 rad/s dead band: not counted
    assert turns_with_motor(_coupling(), slow, deadband=0.05)[5][4] == pytest.approx(30 / 60)
    still = qd.copy()
    still[:, 4] = 0.0
    assert np.isnan(turns_with_motor(_coupling(), still)[5][4])  # joint 5 never moved
    assert turns_with_motor(np.eye(6), qd) == {}  # no motor drives two joints


def test_motor_torques_are_what_a_log_of_currents_holds():
    drive = Drive.of(
        [f"j{k}" for k in range(6)], ratios=RATIOS, coupling=_coupling(), gains=0.3, signs=[1, -1, 1, 1, -1, 1]
    )
    tau = np.random.default_rng(2).normal(0, 5, (20, 6))
    _, effort = drive.to_log(np.zeros((20, 6)), tau)
    tau_m = drive.motor_torques(tau)
    np.testing.assert_allclose(tau_m, drive.signs * effort * drive.gains, rtol=1e-12)
    np.testing.assert_allclose(tau_m @ drive.transmission, tau, rtol=1e-12)  # tau = K^T tau_m
    assert tau_m[0, 4] == pytest.approx((tau[0, 4] - C65 * tau[0, 5]) / 30)  # joint 5 carries motor 6's share


def test_motor_checks_state_the_errors_per_motor_and_the_extrapolated_split():
    base = load_builtin("ur5e")
    truth = with_motors(as_built(base, 3), _coupling(), {"Iam6": 0.0096, "fvm6": 0.62, "fcm6": 1.95})
    fit = TorqueData(*_states(80, 1.0, 1.0, 0), np.zeros((80, 6)))  # joint 5 with motor 6 (at 1.5)
    q, qd, qdd = _states(50, 1.0, -2.0, 1)  # joint 5 against motor 6 (at -1.5)
    err_m = np.array([0.01, -0.02, 0.03, 0.004, 0.005, -0.006])  # a constant error per motor, N m at the motor
    drive = Drive.of(base.joint_names, ratios=RATIOS, coupling=_coupling())
    held = TorqueData(q, qd, qdd, joint_torques(truth, q, qd, qdd) + err_m @ drive.transmission)
    args = argparse.Namespace(ratios=",".join(map(str, RATIOS)), coupling="6,5=0.5", gains=None, signs=None)
    args.offsets, args.dead_band = None, 0.0
    got = motor_checks(args, with_dynamics(base), truth, fit, held)
    per = got["held_out_per_motor"]
    np.testing.assert_allclose(per["torque_rms_at_motor"], np.abs(err_m), rtol=1e-9)
    ref = np.sqrt(np.mean(drive.motor_torques(held.tau) ** 2, axis=0))
    np.testing.assert_allclose(per["relative_rms"], np.abs(err_m) / ref, rtol=1e-9)
    assert got["turns_with_motor"] == {
        "motor6": {"wrist_2": {"fit": 1.0, "held_out": 0.0}, "wrist_3": {"fit": 1.0, "held_out": 1.0}}
    }
    assert got["extrapolated"] == [
        "wrist_2 turns with motor 6 in 100 % of the fitted samples and 0 % of the held-out ones: the held-out "
        "error extrapolates the split between its own friction and the motor's"
    ]
    same = motor_checks(args, with_dynamics(base), truth, fit, fit)  # compared on the fit's own regime: no note
    assert same["extrapolated"] == []
