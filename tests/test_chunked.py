"""Identification in bounded memory: the normal equations accumulated over chunks equal identify's fit."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from robotcal import identify, load_builtin
from robotcal.core import DataError
from robotcal.identification import identify_chunked
from robotcal.kinematics import candidate_poses, stacked_positions
from robotcal.measure import Measurements
from robotcal.simulation import as_built_values


@pytest.fixture(scope="module")
def data():
    model = load_builtin("paper-arm")
    rng = np.random.default_rng(1)
    q = candidate_poses(model, 600, seed=4)
    truth = model.with_parameters(as_built_values(model, rng)).parameters
    y = stacked_positions(model, q[None], truth[None])[0][0] + rng.normal(0.0, 2e-5, (600, 3))
    return model, q, y


@pytest.mark.slow
@pytest.mark.parametrize("selection", ["d*", "d*,a1,a2,a3,a4,a5,a6", "theta2,theta3,theta4,d*"])
@pytest.mark.parametrize("prior", ["off", "fixed"])
def test_chunked_equals_identify(data, selection, prior):
    """600 poses in chunks of 128 (the last one short) give identify's parameters to 1e-12 and its std to 1e-9."""
    model, q, y = data
    kw = {"noise_sigma": 2e-5} if prior == "fixed" else {}
    whole = identify(model, Measurements(q, y), selection, prior=prior, **kw)
    chunked = identify_chunked(model, (q, y), selection, chunk=128, prior=prior, **kw)
    assert chunked.status == ("converged",) and list(chunked.names) == list(whole.names)
    np.testing.assert_allclose(chunked.identified[0], whole.identified, rtol=0, atol=1e-12)
    np.testing.assert_allclose(chunked.std[0], whole.std, rtol=1e-9)
    assert chunked.iterations[0] == whole.iterations
    np.testing.assert_allclose(chunked.noise_sigma[0], whole.noise_sigma, rtol=1e-9)


def test_chunk_size_and_streamed_chunks_do_not_matter(data):
    model, q, y = data
    one = identify_chunked(model, Measurements(q, y), chunk=600)
    calls = []

    def stream():
        calls.append(1)
        return ((q[i : i + 50], y[i : i + 50]) for i in range(0, 600, 50))

    streamed = identify_chunked(model, stream)
    np.testing.assert_allclose(streamed.identified, one.identified, rtol=0, atol=1e-15)
    assert len(calls) == 1 + streamed.iterations[0]  # one pass at the start, one per iteration


def test_chunked_refuses_bad_data(data):
    model, q, y = data
    with pytest.raises(DataError, match="2 poses give 6 equations"):
        identify_chunked(model, (q[:2], y[:2]))
    with pytest.raises(DataError, match="chunk 1: q"):
        identify_chunked(model, lambda: iter([(q[:10], y[:10]), (q[:5], y[:4])]))
    bad = y.copy()
    bad[3] = np.nan
    with pytest.raises(DataError, match="must be finite"):
        identify_chunked(model, (q, bad))
    with pytest.raises(DataError, match="cannot determine every one of"):
        identify_chunked(model, (q, y), "theta*,d*,a*")


@pytest.mark.slow  # a fresh interpreter
def test_a_fresh_process_that_imports_only_identify_chunked_knows_points():
    # type_of came from the registry before any built-in type had registered: Measurements were "no data"
    code = (
        "import numpy as np\n"
        "from robotcal import load_builtin\n"
        "from robotcal.identification import identify_chunked\n"
        "from robotcal.kinematics import candidate_poses, stacked_positions\n"
        "from robotcal.measure import Measurements\n"
        "arm = load_builtin('paper-arm')\n"
        "q = candidate_poses(arm, 60, seed=1)\n"
        "y = stacked_positions(arm, q[None], arm.parameters[None])[0][0]\n"
        "print(identify_chunked(arm, Measurements(q=q, position=y), 'd*', unidentifiable='reduce').names)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "'d3'" in run.stdout
