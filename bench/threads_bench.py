"""BLAS threads in identification: robotcal's one-thread rule against the BLAS library's own threads.

A KUKA iiwa 14 (7 joints) with errors in every geometric parameter is identified (``all``: 44
parameters, its base set fitted) from N noisy tool positions, N from 50 to 2 x 10^4, with
:func:`robotcal.core._threads.blas_threads` as shipped (one BLAS thread up to
``ONE_THREAD_ELEMENTS`` elements of the stacked Jacobian) and with it switched off (the library's
default, ``OPENBLAS_NUM_THREADS`` or every core). Ratios are measured in one process, best of 3;
above 1 means the rule is faster. ``python bench/threads_bench.py``; run it with and without
other load on the machine, the case the rule is for.
"""

from __future__ import annotations

import time

import numpy as np

import robotcal
from robotcal.core import _threads
from robotcal.params import ParameterSpace


def best_of(fn, repeat: int = 3) -> float:
    fn()
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def main() -> None:
    model = robotcal.load_builtin("kuka-iiwa14")
    space = ParameterSpace.from_model(model)  # 1 mm / 1 mrad errors in every parameter but the gains
    errors = 1e-3 * np.random.default_rng(1).normal(size=len(space))
    errors[[space.index(g) for g in model.gain_names]] = 0.0
    truth = model.with_parameters(space.nominal + errors)
    lim = model.sampling_limits
    shipped = _threads.ONE_THREAD_ELEMENTS
    for n in (50, 200, 2000, 10000, 20000):
        q = np.random.default_rng(2).uniform(lim[:, 0], lim[:, 1], (n, model.n_joints))
        data = robotcal.Measurements(q, robotcal.forward_kinematics(truth, q)[:, :3, 3]).with_noise(5e-5, seed=3)
        run = lambda d=data: robotcal.identify(model, d, "all")  # noqa: E731
        _threads.ONE_THREAD_ELEMENTS = shipped
        rule = best_of(run)
        _threads.ONE_THREAD_ELEMENTS = -1  # every problem on the BLAS library's own threads
        threads = best_of(run)
        _threads.ONE_THREAD_ELEMENTS = shipped
        one = "one thread" if 3 * n * 44 <= shipped else "library threads"
        print(
            f"{n:6d} poses ({one} by the rule): {rule * 1e3:8.1f} ms; library threads {threads * 1e3:8.1f} ms; "
            f"ratio {threads / rule:.2f}"
        )


if __name__ == "__main__":
    main()
