"""BLAS threads: small identification problems run on one thread (robotcal.core._threads)."""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_info

import robotcal
from robotcal.core import blas_threads
from robotcal.core._threads import ONE_THREAD_ELEMENTS
from robotcal.identification import _solve


def _blas_threads() -> list[int]:
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_small_problems_run_on_one_blas_thread_and_large_ones_on_the_librarys():
    outside = _blas_threads()
    assert outside  # numpy's BLAS is there to limit
    with blas_threads(3 * 200 * 40):
        assert set(_blas_threads()) == {1}
    assert _blas_threads() == outside  # restored
    with blas_threads(ONE_THREAD_ELEMENTS + 1):
        assert _blas_threads() == outside


def test_identify_solves_on_one_thread(monkeypatch):
    seen = []
    real = _solve.fixed_point

    def spy(*args, **kwargs):
        seen.append(_blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(_solve, "fixed_point", spy)
    model = robotcal.load_builtin("ur5e")
    q = np.random.default_rng(0).uniform(-2, 2, (40, 6))
    res = robotcal.identify(model, robotcal.Measurements(q, robotcal.forward_kinematics(model, q)[:, :3, 3]), "d*")
    assert res.converged and seen and all(set(s) == {1} for s in seen)
