"""The stated prior on a base set: a base parameter that stands for a combination gets that combination's
prior, and the dynamic families (no tolerance about a CAD nominal) are fitted without one by default."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import identify, load_builtin
from robotcal.identification._prior import PriorState
from robotcal.model import dynamic_names, inertial_parameters, with_dynamics
from torque_cases import as_built, torque_data

SIGMA = 0.5
"""N m of torque noise on every joint."""
SCALES = {"mass": 1.0, "first moment of mass": 0.1, "moment of inertia": 0.01, "rotational viscous friction": 0.1,
          "torque": 0.1}  # fmt: skip
"""The dynamic families' nominal uncertainties, given as prior scales (SI)."""


def test_a_base_parameter_gets_the_prior_of_its_combination():
    tau = np.array([2.0, 3.0, 0.5, 0.0])  # the last one flat (a frame's)
    fams = ("length", "angle", "length", "")
    p = PriorState(mode="fixed", mean=np.zeros(4), tau=tau, families=fams, factors={"length": 2.0, "angle": 0.1})
    np.testing.assert_allclose(p.std([0, 1, 2, 3]), [4.0, 0.3, 1.0, np.inf], rtol=1e-15)
    q = PriorState(
        mode="fixed", mean=np.zeros(4), tau=tau, families=fams, factors={"length": 2.0, "angle": 0.1},
        absorbs={0: ((1, 10.0), (2, -4.0)), 2: ((3, 1.0),)},
    )  # fmt: skip
    got = q.std([0, 1, 2])
    # param 0 stands for p0 + 10 p1 - 4 p2: sqrt((2 * 2)^2 + (10 * 3 * 0.1)^2 + (4 * 0.5 * 2)^2)
    assert got[0] == pytest.approx(np.sqrt(16.0 + 9.0 + 16.0), rel=1e-15)
    assert got[1] == pytest.approx(0.3)  # absorbs nothing
    assert got[2] == np.inf  # absorbs a flat one: nothing bounds the combination
    np.testing.assert_allclose(q.rows([0, 1, 2]), [1 / got[0], 1 / 0.3, 0.0], rtol=1e-15)  # sigma / std, 0 where flat


@pytest.fixture(scope="module")
def ur5e_torques():
    base = load_builtin("ur5e")
    nominal, truth = with_dynamics(base), as_built(base, 3)
    return base, nominal, truth, torque_data(truth, count=600, dt=0.03, sigma=SIGMA, noise_seed=11)


def _z(base, nominal, truth, res) -> np.ndarray:
    """Each base parameter's estimate against the truth's value of its combination, in standard errors."""
    rep, names = res.identifiability, dynamic_names(base)
    pit, pi0 = inertial_parameters(truth), inertial_parameters(nominal)
    est, sd = dict(zip(res.names, res.identified)), dict(zip(res.names, res.std))
    z = []
    for b in rep.base:
        k = names.index(b)
        combo = rep.combinations.get(b, {}).items()
        want = pit[k] + sum(c * (pit[names.index(j)] - pi0[names.index(j)]) for j, c in combo)
        z.append((est[b] - want) / sd[b])
    return np.abs(np.array(z))


@pytest.mark.slow
def test_dynamic_parameters_are_fitted_without_a_prior_by_default(ur5e_torques):
    base, nominal, truth, data = ur5e_torques
    res = identify(nominal, data, "inertia,friction")
    off = identify(nominal, data, "inertia,friction", prior="off")
    np.testing.assert_allclose(res.identified, off.identified, rtol=1e-9, atol=1e-12)
    z = _z(base, nominal, truth, res)
    assert np.mean(z <= 2.0) >= 0.9 and z.max() < 3.5, z.max()  # 58 base parameters: intervals that cover
    prior = res.prior
    assert set(prior["without_prior"]) == set(res.names) and prior["families"] == {}
    assert prior["summary"].startswith("No prior on 58 dynamic parameter(s)")


@pytest.mark.slow
def test_given_scales_on_a_combination_are_the_combinations(ur5e_torques, monkeypatch):
    base, nominal, truth, data = ur5e_torques
    res = identify(nominal, data, "inertia,friction", prior="fixed", param_scales=SCALES)
    rep, space = res.identifiability, nominal.parameter_names
    combo = res.prior["combination_std"]
    scale = dict(zip(space, nominal.parameter_scales))
    assert "m3" in combo and len(rep.combinations["m3"]) >= 5  # m3 absorbs the inertias of links 1-4
    want = np.sqrt(scale["m3"] ** 2 + sum((c * scale[j]) ** 2 for j, c in rep.combinations["m3"].items()))
    assert combo["m3"] == pytest.approx(want, rel=1e-12)
    assert want > 2 * scale["m3"]  # the prior of m3 alone is too narrow for what it stands for
    z = _z(base, nominal, truth, identify(nominal, data, "inertia,friction", param_scales=SCALES))
    monkeypatch.setattr(PriorState, "for_base", lambda self, combinations, space: self)  # each name's own prior
    z_own = _z(base, nominal, truth, identify(nominal, data, "inertia,friction", param_scales=SCALES))
    assert z.max() < 0.5 * z_own.max() and np.mean(z <= 2) > np.mean(z_own <= 2), (z.max(), z_own.max())
