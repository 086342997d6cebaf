"""The stated prior of identify(): the evidence and its fixed point, the rules against each other on
as-built errors of several sizes, exact data beside noisy data, and the options' bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robotcal import DataError, identify, load_builtin
from robotcal.design import candidate_poses
from robotcal.identification import parse_param_scales
from robotcal.identification._prior import FACTOR_BOUNDS, evidence_fixed_point, neg_log_evidence
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements
from robotcal.params import ParameterSpace
from robotcal.simulation import as_built_values
from robotcal.validation import predicted_model_rms


def _linear_problem(seed=0, n=60, k=6):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(n, k))
    z = rng.normal(0, [2.0, 2.0, 0.5, 0.5, 1.0, 3.0])
    y = J @ z + rng.normal(0, 0.3, n)
    v0 = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])  # the last one flat
    fam = np.array([0, 0, 1, 1, 0, 0])
    return J.T @ J, J.T @ y, float(y @ y), n, v0, fam


def test_evidence_gradient_matches_finite_differences():
    G, h, yy, n, v0, fam = _linear_problem()
    theta = np.array([np.log(0.4), 0.3, -0.5])
    value, grad = neg_log_evidence(theta, G, h, yy, n, v0, fam, None)
    eps = 1e-6
    num = [
        (
            neg_log_evidence(theta + e, G, h, yy, n, v0, fam, None)[0]
            - neg_log_evidence(theta - e, G, h, yy, n, v0, fam, None)[0]
        )
        / (2 * eps)
        for e in np.eye(3) * eps
    ]
    assert np.isfinite(value)
    np.testing.assert_allclose(grad, num, rtol=1e-6, atol=1e-6)


def test_fixed_point_is_a_maximum_of_the_evidence():
    """MacKay's updates stop where the exact gradient vanishes, and no nearby point has more evidence."""
    G, h, yy, n, v0, fam = _linear_problem(1)
    s2, lam2, settled = evidence_fixed_point(
        G, h, yy, n, v0, fam, np.ones(2), 1.0, estimate_factors=True, sigma_known=None, sigma_floor=1e-12
    )
    assert settled and np.all((lam2 > FACTOR_BOUNDS[0] ** 2) & (lam2 < FACTOR_BOUNDS[1] ** 2))
    theta = np.concatenate([[0.5 * np.log(s2)], 0.5 * np.log(lam2)])
    value, grad = neg_log_evidence(theta, G, h, yy, n, v0, fam, None)
    assert np.max(np.abs(grad)) < 1e-4
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert neg_log_evidence(theta + rng.normal(0, 0.05, 3), G, h, yy, n, v0, fam, None)[0] > value
    # the noise estimate is the residual scale (0.3 simulated)
    assert 0.2 < np.sqrt(s2) < 0.4


def _as_built_case(model, seed, errors, poses, noise):
    rng = np.random.default_rng(seed)
    truth = model.with_parameters(as_built_values(model, rng, errors[0], errors[1]))
    q = candidate_poses(model, poses, seed=seed)
    qv = candidate_poses(model, 200, seed=10_000 + seed)
    p = forward_kinematics(truth, q)[:, :3, 3] + rng.normal(0, noise, (poses, 3))
    return Measurements(q=q, position=p), qv, forward_kinematics(truth, qv)[:, :3, 3]


def _model_error(model, res, qv, pv):
    p = forward_kinematics(res.calibrated_model(model), qv)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((p - pv) ** 2, axis=1))))


def _rules_study(errors, seeds, poses=15, noise=5e-4):
    model = load_builtin("ur5e")
    est, off, conv, ratio = [], [], 0, []
    for seed in range(seeds):
        data, qv, pv = _as_built_case(model, seed, errors, poses, noise)
        a = identify(model, data, "all")
        b = identify(model, data, "all", prior="off")
        est.append(_model_error(model, a, qv, pv))
        off.append(_model_error(model, b, qv, pv))
        conv += a.converged
        ratio.append(est[-1] / predicted_model_rms(model, a, qv))
    return np.array(est), np.array(off), conv, np.array(ratio)


@pytest.mark.study  # a multi-seed study (12 seeds): make test-studies
def test_estimated_prior_keeps_the_gain_where_errors_are_nominal():
    """ur5e, errors of 1 mm and 1 mrad, 15 poses, 0.5 mm: the estimated prior beats no prior (median ratio
    at most 0.9) and every seed converges (without a prior, about half do not)."""
    est, off, conv, ratio = _rules_study((1e-3, 1e-3), 12)
    assert conv == 12
    assert np.median(est / off) <= 0.9
    assert 0.67 <= np.median(ratio) <= 1.5  # the posterior predicts the error it makes


@pytest.mark.study  # a multi-seed study (12 seeds): make test-studies
def test_estimated_prior_is_no_bet_on_the_size_of_the_errors():
    """ur5e, errors of 3 mm and 3 mrad (three times the nominal uncertainties): the estimated prior is no
    worse than no prior (median ratio at most 1.0) where a fixed prior at the scales is far worse."""
    est, off, conv, ratio = _rules_study((3e-3, 3e-3), 12)
    assert conv == 12
    assert np.median(est / off) <= 1.0
    assert 0.67 <= np.median(ratio) <= 1.5
    model = load_builtin("ur5e")
    data, qv, pv = _as_built_case(model, 0, (3e-3, 3e-3), 15, 5e-4)
    fixed = identify(model, data, "all", prior="fixed")
    assert fixed.prior["families"]["length"]["factor"] == 1.0
    assert _model_error(model, fixed, qv, pv) > 2 * est[0]


@pytest.mark.study
def test_estimated_prior_over_thirty_seeds():
    """The issue's figures: 30 seeds each; 3 mm/3 mrad: median ratio to no prior <= 1.0 and mean-square
    ratio <= 1.05; 1 mm/1 mrad: median ratio <= 0.9, every seed converged."""
    est, off, conv, _ = _rules_study((3e-3, 3e-3), 30)
    assert conv == 30 and np.median(est / off) <= 1.0 and np.mean(est**2) / np.mean(off**2) <= 1.05
    est, off, conv, _ = _rules_study((1e-3, 1e-3), 30)
    assert conv == 30 and np.median(est / off) <= 0.9


@pytest.mark.slow
def test_large_joint_offsets_are_identified_not_held():
    """Joint offsets of 10 mrad and link errors of 3 mm, 40 poses, 0.5 mm: the estimated prior widens to the
    errors (angle factor well above 1) and its model error is within 10 % of the best fixed rule's."""
    model = load_builtin("ur5e")
    ratios = []
    for seed in range(4):
        data, qv, pv = _as_built_case(model, seed, (3e-3, 10e-3), 40, 5e-4)
        a = identify(model, data, "all")
        best = min(_model_error(model, identify(model, data, "all", prior=r), qv, pv) for r in ("off", "fixed"))
        assert a.converged and a.prior["families"]["angle"]["factor"] > 4
        ratios.append(_model_error(model, a, qv, pv) / best)
    assert np.median(ratios) <= 1.1


def test_noise_free_recovery_is_exact_under_the_prior():
    model = load_builtin("ur5e")
    data, qv, pv = _as_built_case(model, 5, (3e-3, 3e-3), 30, 0.0)
    res = identify(model, data, "all")
    assert res.converged and res.rms_residual < 1e-9
    assert _model_error(model, res, qv, pv) < 1e-9


def test_exact_orientations_beside_noisy_positions():
    """Exact orientations (noise 0) with 0.05 mm positions: floored at 1e-9 rad, they no longer drown the
    positions: every parameter the two determine is fitted and the model is at least as good as the
    positions-only fit's (within 10 %); the warning says the orientations were taken as exact."""
    model = load_builtin("ur5e")
    rng = np.random.default_rng(3)
    truth = model.with_parameters(as_built_values(model, rng, 1e-3, 1e-3))
    q = candidate_poses(model, 40, seed=3)
    T = forward_kinematics(truth, q)
    data = Measurements(q=q, position=T[:, :3, 3] + rng.normal(0, 5e-5, (40, 3)), orientation=T[:, :3, :3])
    qv = candidate_poses(model, 200, seed=99)
    pv = forward_kinematics(truth, qv)[:, :3, 3]
    both = identify(model, data, "all")
    points = identify(model, Measurements(q=q, position=data.position), "all")
    assert both.converged and len(both.names) > len(points.names)  # the tool's rotation too
    assert _model_error(model, both, qv, pv) <= 1.1 * _model_error(model, points, qv, pv)
    # neither inflated nor deflated by the orientations (5.02e-5 for a true 5e-5): each quantity's degrees of
    # freedom are its equations less their leverages, and the exact orientations take those of what they fix
    assert 4e-5 < both.noise_sigmas["position"] < 6e-5 and both.noise_sigma == 1.0
    assert any(w.startswith("orientation: residuals at") and "exact data" in w for w in both.warnings)
    assert set(both.to_dict()["exact_quantities"]) == {"orientation"}


def test_result_states_the_prior_and_the_combinations():
    model = load_builtin("ur5e")
    data, _, _ = _as_built_case(model, 1, (1e-3, 1e-3), 20, 2e-4)
    res = identify(model, data, "all")
    d = json.loads(json.dumps(res.to_dict()))
    assert d["prior"]["rule"] == "estimated" and set(d["prior"]["families"]) == {"length", "angle"}
    for fam in d["prior"]["families"].values():
        assert fam["std"] == pytest.approx(fam["scale"] * fam["factor"])
    assert "Gaussian prior" in d["prior"]["summary"]
    combos = {p["name"]: p["stands_for"] for p in d["parameters"] if "stands_for" in p}
    assert combos.get("d1", "").startswith("d1 + 1 base_z")  # d1 and the frame's z are one translation
    assert res.label("d1").startswith("d1 (+1 base_z")
    assert any("not identifiable by any poses" in w for w in res.warnings)
    off = identify(model, data, "all", prior="off")
    assert off.to_dict()["prior"]["rule"] == "off"


def test_param_scales_by_family_and_name():
    model = load_builtin("ur5e")
    space = ParameterSpace.from_model(model)
    scales = parse_param_scales("length=2mm, angle=0.5mrad, d3=5mm", space)
    assert scales == pytest.approx({"length": 2e-3, "angle": 5e-4, "d3": 5e-3})
    data, _, _ = _as_built_case(model, 2, (1e-3, 1e-3), 20, 2e-4)
    res = identify(model, data, "d* a*", prior="fixed", param_scales={"length": 2e-3})
    assert res.prior["families"]["length"]["std"] == pytest.approx(2e-3)
    res = identify(model, data, "d* a*", prior="fixed", param_scales={"length": 2e-3, "d1": 5e-3})
    assert res.prior["families"]["length"]["std"] is None  # per-parameter scales now


@pytest.mark.parametrize(
    "text, match",
    [
        ("length=0mm", "must be positive"),
        ("length=-1mm", "must be positive"),
        ("length=infmm", "KEY=VALUE"),
        ("angle=2mm", "not a unit of its parameters"),
        ("elbow=1mm", "no family"),
        ("length", "KEY=VALUE"),
    ],
)
def test_param_scales_bad_input_names_the_parameter(text, match):
    space = ParameterSpace.from_model(load_builtin("ur5e"))
    with pytest.raises(DataError, match=match) as e:
        parse_param_scales(text, space)
    assert "param_scales=" in str(e.value)


def test_bad_prior_names_the_parameter():
    model = load_builtin("ur5e")
    data, _, _ = _as_built_case(model, 0, (1e-3, 1e-3), 10, 1e-4)
    with pytest.raises(DataError, match="prior= must be one of"):
        identify(model, data, "d*", prior="wide")
    with pytest.raises(DataError, match="param_scales= gives 'length' the scale nan"):
        identify(model, data, "d*", param_scales={"length": float("nan")})


def test_cli_prior_options(tmp_path, capsys):
    from robotcal.apps.cli import main
    from robotcal.io import write_csv

    model = load_builtin("ur5e")
    data, _, _ = _as_built_case(model, 4, (1e-3, 1e-3), 30, 2e-4)
    csv = write_csv(tmp_path / "m.csv", data, model)
    base = ["identify", "--model", "ur5e", "--data", str(csv), "--params", "all"]
    code = main(base + ["--param-scales", "length=2mrad", "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert code == 2 and "--param-scales" in err and "Traceback" not in err and not (tmp_path / "a").exists()
    code = main(base + ["--prior", "fixed", "--param-scales", "length=2mm", "--out", str(tmp_path / "b")])
    out = capsys.readouterr().out
    assert code == 0
    s = json.loads((tmp_path / "b" / "result.json").read_text())
    assert s["prior"]["rule"] == "fixed" and s["prior"]["families"]["length"]["std"] == pytest.approx(2e-3)
    assert "Prior: Gaussian prior" in out
    assert main(base + ["--out", str(tmp_path / "c"), "--quiet"]) == 0
    assert json.loads((tmp_path / "c" / "result.json").read_text())["prior"]["rule"] == "estimated"


def test_data_fractions_from_the_posterior_equal_the_svd_of_the_rows():
    # estimate() takes the data fractions from the posterior's Cholesky factor; data_fractions() from an SVD
    from robotcal.identification._prior import data_fractions, estimate, initial_prior

    model = load_builtin("paper-arm")
    space = ParameterSpace.from_model(model)
    idx = [space.index(n) for n in space.names if n.startswith(("d", "a"))]
    rng = np.random.default_rng(3)
    Js = rng.normal(size=(60, len(idx))) * np.r_[np.ones(len(idx) - 2), 1e-3, 1e-4]  # two weak directions
    y = Js @ rng.normal(size=len(idx)) + 0.1 * rng.normal(size=60)
    scales = space.scales[idx]
    state = estimate(initial_prior("estimated", space, None, space.nominal), Js, y, idx, scales,
                     [space.names[i] for i in idx], sigma_known=None, sigma_floor=1e-12)  # fmt: skip
    svd = data_fractions(state, Js, idx, scales)
    got = np.array([state.gamma[space.names[i]] for i in idx])
    np.testing.assert_allclose(got, svd, rtol=1e-9, atol=1e-12)
    assert got.min() < 0.5 < got.max()  # both weak and data-determined parameters are in the comparison
