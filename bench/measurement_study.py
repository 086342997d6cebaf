"""Figures of issue 9: encoder gains, ball-bar noise and MjSpec export precision.

    python bench/measurement_study.py

Prints the relative error of 0.1 % encoder gains recovered from noise-free MuJoCo data (UR5e,
24 designed poses), the Monte Carlo trace ratio of their standard errors (300 noisy fits), the
held-out distance RMS of a ball-bar fit at 0.01 mm against the noise, and the precision
``MjSpec.to_xml`` keeps against robotcal's own MJCF writer.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robotcal import Measurements, forward_kinematics, identify, load_builtin
from robotcal.design import candidate_poses, design_poses
from robotcal.io import build_spec, mjcf_xml
from robotcal.measure import DistanceData
from robotcal.params import ParameterSpace, select_parameters
from robotcal.simulation import Simulator
from robotcal.validation import heldout_residuals


def _perturbed(model, rng, scale, names):
    phi = model.parameters
    for n in names:
        phi[model.parameter_index(n)] += rng.normal(0, scale)
    return model.with_parameters(phi)


def gains_from_the_simulator() -> float:
    nominal = load_builtin("ur5e")
    k = np.array([1e-3, -1e-3, 1e-3, -1e-3, 1e-3, -1e-3])
    dh = [nominal.parameter_names[i] for i in select_parameters(nominal, "dh")]
    truth = _perturbed(nominal, np.random.default_rng(5), 2e-4, dh).with_parameters(dict(zip(nominal.gain_names, k)))
    plan = design_poses(nominal, candidate_poses(nominal, 300, seed=1), 24, "dh,gains")
    res = identify(nominal, Simulator(truth).settle(plan.q), "dh,gains")
    got = dict(zip(res.names, res.identified))
    return float(np.max(np.abs(np.array([got[g] for g in nominal.gain_names]) - k) / np.abs(k)))


def gain_trace_ratio(trials: int = 300) -> float:
    nominal = load_builtin("ur5e")
    k = np.array([1e-3, -1e-3, 1e-3, -1e-3, 1e-3, 0.0])
    truth = nominal.with_parameters(dict(zip(nominal.gain_names, k)))
    spec = "gains,joint_offsets,-gain6,-theta6"  # the tool is on joint 6's axis
    q = design_poses(nominal, candidate_poses(nominal, 200, seed=2), 12, spec).q
    p = forward_kinematics(truth, q)[:, :3, 3]
    gains = list(nominal.gain_names[:5])
    est, cov = [], []
    for seed in range(trials):
        r = identify(nominal, Measurements(q, p + np.random.default_rng(seed).normal(0, 1e-4, p.shape)), spec)
        i = [r.names.index(g) for g in gains]
        est.append(r.identified[i])
        cov.append(r.covariance[np.ix_(i, i)])
    return float(np.trace(np.cov(np.array(est).T)) / np.trace(np.mean(cov, axis=0)))


def ball_bar_noise_ratio(sigma: float = 1e-5) -> float:
    nominal = load_builtin("ur5e")
    rng = np.random.default_rng(3)
    truth = _perturbed(nominal, rng, 1e-3, [n for n in nominal.parameter_names if not n.startswith("gain")])
    lim = nominal.sampling_limits

    def bar(count, n_pairs, seed):
        g = np.random.default_rng(seed)
        q = g.uniform(lim[:, 0], lim[:, 1], (count, nominal.n_joints))
        i = g.integers(0, count, n_pairs)
        pairs = np.stack([i, (i + g.integers(1, count, n_pairs)) % count], axis=1)
        p = forward_kinematics(truth, q)[:, :3, 3]
        L = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
        return DistanceData(q, pairs, L + g.normal(0, sigma, len(L)))

    res = identify(nominal, bar(40, 400, 4), "all")
    held = heldout_residuals(nominal, res, bar(60, 500, 5))
    return float(np.sqrt(np.mean(held**2)) / sigma)


def to_xml_loss() -> dict[str, float]:
    model = load_builtin("paper-arm")
    rng = np.random.default_rng(0)
    space = ParameterSpace.from_model(model)  # the arm's parameters, gains and device frame all perturbed
    model = model.with_parameters(space.nominal + rng.normal(0, 1e-3 / 3, len(space)))
    spec = build_spec(model)
    m = spec.compile()
    ours = mujoco.MjSpec.from_string(mjcf_xml(model)).compile()
    theirs = mujoco.MjSpec.from_string(spec.to_xml()).compile()
    fields = ("body_pos", "body_quat", "body_mass", "jnt_axis", "site_pos")
    return {
        f: (
            float(np.max(np.abs(getattr(ours, f) - getattr(m, f)))),
            float(np.max(np.abs(getattr(theirs, f) - getattr(m, f)))),
        )
        for f in fields
    }


if __name__ == "__main__":
    print(f"0.1 % encoder gains from noise-free MuJoCo data: largest relative error {gains_from_the_simulator():.2g}")
    print(f"gain standard errors, 300 noisy fits: trace(empirical) / trace(predicted) = {gain_trace_ratio():.3f}")
    print(f"ball bar at 0.01 mm: held-out distance RMS / noise = {ball_bar_noise_ratio():.3f}")
    for f, (ours, theirs) in to_xml_loss().items():
        print(f"{f}: largest change after export, robotcal's writer {ours:.2g}, MjSpec.to_xml {theirs:.2g}")
