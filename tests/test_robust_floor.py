"""A robust loss on noise-free data must converge: the robust scale estimate needs a floor.

Issue 8, item 3: ``--loss cauchy`` on noise-free data ends ``max_iterations`` on a 5e-13 mm
fit, because the scale estimated from residuals near zero collapses with them. The fix belongs
in ``robotcal.identification._solve._robust_scale``: the scale is floored at 1e-10 of the workspace
size (``RESOLUTION``), below which residuals are rounding, not noise.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import base_set, calibration_space, measure, perturbed_vector
from robotcal import identify, load_builtin
from robotcal.design import candidate_poses


@pytest.mark.parametrize("loss", ["cauchy", "huber"])
def test_robust_loss_converges_on_noise_free_data(loss):
    model = load_builtin("kuka-iiwa14")
    q = candidate_poses(model, 60, seed=30)
    names = base_set(model, q, "all")
    phi = perturbed_vector(model, np.random.default_rng(31), names=names)
    clean = measure(model.with_parameters(phi), q, 0.0, 0)
    res = identify(model, clean, names, loss=loss)
    idx = [calibration_space(model).index(n) for n in names]
    assert np.abs(res.identified - phi[idx]).max() < 1e-9  # the truth is found ...
    assert res.converged, res.message  # ... and the fit says so, instead of running out of iterations
