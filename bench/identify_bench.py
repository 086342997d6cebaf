"""Identification side by side: robotcal against the tools a user would pick instead, on one problem.

The problem is bench/iiwa_problem.py's: a KUKA iiwa 7 in modified DH, 28 row parameters with 1 mm /
1 mrad errors, tool points measured with 0.02 mm noise, 200 held-out poses. The methods, each from the
nominal start, least squares of measured minus modelled tool points:

* ``robotcal``: ``robotcal.identify(model, data, "theta*,d*,a*,alpha*")`` as shipped (Gauss-Newton; it
  also finds the identifiable base set, 25 of the 28, estimates the prior's scale, and computes the
  covariance, the identifiability report and outlier scores); ``robotcal prior=off`` without the prior;
* ``plain numpy GN``: bench/plain_gn.py, the yardstick (batched 4 x 4 products, analytic 3 x 28 Jacobian,
  ``numpy.linalg.lstsq``; nothing else);
* ``pinocchio + scipy trf`` / ``lm``: ``scipy.optimize.least_squares`` over Pinocchio's forward
  kinematics called per pose in a Python loop (joint placements set from the 28 parameters), Jacobian by
  scipy's default finite differences; in an environment with ``pinocchio`` (``make bench-venvs``);
* ``pybotics + scipy trf``: the same over pybotics' ``Robot.fk``; in an environment with ``pybotics``
  (numpy < 2: its own, ``make bench-venvs``).

Every method must reach the same held-out RMS as ``robotcal prior=off`` (to ``--rms-tol``, relative, default 1e-5: scipy's default tolerances stop trf a little early); robotcal's
default fit differs by its prior's shrinkage, printed beside its RMS;
the script exits 1 otherwise. The methods are interleaved and repeated (``--repeat``), and the table
gives the minimum and median wall time, the ratios to robotcal's, and the peak memory of one more
(untimed) run under ``tracemalloc``: what Python and numpy allocate, not Pinocchio's own C++ heap. The methods that loop over poses
in Python run up to ``--loop-max`` poses. The machine, its load (``os.getloadavg``) and the BLAS threads
are printed first: quote only ratios from one run.

``python bench/identify_bench.py [--poses 100,1000,10000] [--repeat 5] [--loop-max 1000] [--clock cpu]``

``--clock cpu`` times each run by the process's CPU time (``time.process_time``) instead of the wall clock:
on a loaded machine the wall time of a run is mostly the waits for a core, and every method here but a
threaded BLAS runs on one thread (robotcal's one-thread rule covers 100 to 10^4 poses).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import sys
import time
import tracemalloc
from collections.abc import Callable

import numpy as np
import scipy
from scipy.optimize import least_squares

import iiwa_problem
import plain_gn
import robotcal


def machine() -> str:
    """One line: the machine, the versions and the load."""
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (
        f"{platform.machine()} {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}, OPENBLAS_NUM_THREADS={blas}; load average {load}"
    )


def loop_fit(points: Callable[[np.ndarray], np.ndarray], problem, method: str) -> np.ndarray:
    """``least_squares`` over ``points(mdh)`` (N, 3) from the nominal rows: the fitted model vector (P,)."""
    model = problem.model
    x0 = iiwa_problem.mdh_matrix(model, model.parameters).ravel()
    measured = problem.fit.position.ravel()
    res = least_squares(lambda x: measured - points(x.reshape(-1, 4)).ravel(), x0, method=method)
    return iiwa_problem.with_mdh(model, res.x.reshape(-1, 4))


def pinocchio_points(q: np.ndarray):
    """Tool points of Pinocchio's model of the rows ``mdh`` (n, 4) (bench/iiwa_problem.py); one call per pose."""
    import pinocchio as pin

    model, set_rows = iiwa_problem.pinocchio_model(q.shape[1])
    data = model.createData()

    def points(mdh: np.ndarray) -> np.ndarray:
        set_rows(mdh)
        out = np.empty((len(q), 3))
        for k, qk in enumerate(q):
            pin.forwardKinematics(model, data, qk)
            out[k] = data.oMi[model.njoints - 1].translation
        return out

    return points


def pybotics_points(q: np.ndarray):
    """Tool points of pybotics' MDH robot of the rows ``mdh`` (n, 4); ``Robot.fk`` per pose."""
    from pybotics.kinematic_chain import MDHKinematicChain
    from pybotics.robot import Robot

    robot = Robot(MDHKinematicChain(np.zeros((q.shape[1], 4))))

    def points(mdh: np.ndarray) -> np.ndarray:
        robot.kinematic_chain.vector = mdh.ravel()
        return np.array([robot.fk(qk)[:3, 3] for qk in q])

    return points


def methods(problem, loops: bool) -> dict[str, Callable[[], np.ndarray]]:
    """Every method available here, each a call that fits ``problem`` and returns the model vector (P,)."""
    model, data = problem.model, problem.fit
    P = len(model.parameter_names)
    out: dict[str, Callable[[], np.ndarray]] = {
        "robotcal": lambda: robotcal.identify(model, data, iiwa_problem.ROW_PARAMETERS).parameters[:P],
        "robotcal prior=off": lambda: robotcal.identify(
            model, data, iiwa_problem.ROW_PARAMETERS, prior="off"
        ).parameters[:P],
        "plain numpy GN": lambda: iiwa_problem.with_mdh(
            model, plain_gn.fit(iiwa_problem.mdh_matrix(model, model.parameters), data.q, data.position)[0]
        ),
    }
    if loops and importlib.util.find_spec("pinocchio") is not None:
        pts = pinocchio_points(data.q)
        out["pinocchio + scipy trf"] = lambda: loop_fit(pts, problem, "trf")
        out["pinocchio + scipy lm"] = lambda: loop_fit(pts, problem, "lm")
    if loops and importlib.util.find_spec("pybotics") is not None:
        pyb = pybotics_points(data.q)
        out["pybotics + scipy trf"] = lambda: loop_fit(pyb, problem, "trf")
    return out


def peak_memory(fit: Callable[[], np.ndarray]) -> float:
    """Peak memory (MB) that one call of ``fit`` allocates through Python and numpy (``tracemalloc``)."""
    tracemalloc.start()
    try:
        fit()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def run(n: int, repeat: int, loop_max: int, rms_tol: float, clock: Callable[[], float] = time.perf_counter) -> bool:
    """The table of ``n`` fitted poses (timed by ``clock``); False when a method missed the reference's held-out RMS."""
    problem = iiwa_problem.make(n)
    fits = methods(problem, n <= loop_max)
    rms = {k: iiwa_problem.held_out_rms(problem, f()) for k, f in fits.items()}  # also the warm-up
    peak = {k: peak_memory(f) for k, f in fits.items()}  # an extra untimed run each
    ref = rms["robotcal prior=off"]
    times: dict[str, list[float]] = {k: [] for k in fits}
    for _ in range(repeat):
        for k, f in fits.items():
            t = clock()
            f()
            times[k].append(clock() - t)
    base = (min(times["robotcal"]), float(np.median(times["robotcal"])))
    what = "CPU" if clock is time.process_time else "wall"
    print(
        f"\n{n} poses fitted, 200 held out; {repeat} interleaved runs each, {what} time; load {os.getloadavg()[0]:.2f}"
    )
    print("| method | min [ms] | median [ms] | min / robotcal's | median / robotcal's | peak MB | held-out RMS [mm] |")
    print("|---|---|---|---|---|---|---|")
    ok = True
    for k, ts in times.items():
        lo, med = min(ts), float(np.median(ts))
        same = abs(rms[k] - ref) <= rms_tol * ref
        ok = ok and (same or k == "robotcal")
        flag = "" if same else f" ({(rms[k] - ref) / ref:+.1e}{' : the prior' if k == 'robotcal' else ''})"
        print(
            f"| {k} | {lo * 1e3:.1f} | {med * 1e3:.1f} | {lo / base[0]:.2f} | {med / base[1]:.2f} | {peak[k]:.1f} | "
            f"{rms[k] * 1e3:.7f}{flag} |"
        )
    if n > loop_max:
        print(f"(the per-pose Python loops of Pinocchio and pybotics run up to --loop-max {loop_max} poses)")
    return ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", default="100,1000,10000")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--loop-max", type=int, default=1000)
    ap.add_argument("--rms-tol", type=float, default=1e-5, help="relative held-out RMS agreement (default 1e-5)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="wall time (default) or CPU time")
    args = ap.parse_args()
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    print(f"# identification: {sys.executable}")
    print(machine())
    found = [m for m in ("pinocchio", "pybotics") if importlib.util.find_spec(m) is not None]
    missing = [m for m in ("pinocchio", "pybotics") if m not in found]
    if missing:
        print(
            f"not in this environment: {', '.join(missing)} (make bench-venvs makes bench/.venv-pin and bench/.venv-pybotics)"
        )
    ok = all([run(int(n), args.repeat, args.loop_max, args.rms_tol, clock) for n in args.poses.split(",")])
    print(f"\nload average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if not ok:
        raise SystemExit("a method did not reach the reference's held-out RMS (robotcal prior=off): see the table")


if __name__ == "__main__":
    main()
