"""Kinematics per pose: robotcal's batched forward kinematics and parameter Jacobians against Pinocchio per pose.

The arm is bench/iiwa_problem.py's (KUKA iiwa 7, modified DH, robotcal's chain of 41 parameters; Pinocchio:
a revolute-z joint per row). For N poses uniform within the joint limits, the CPU time per pose of

* robotcal ``forward_kinematics(chain, q)`` (N, 4, 4);
* robotcal ``position_jacobian(chain, q)``: **FK + position Jacobian** in one call, the tool points and
  d point / d parameter (N, 3, 41), every frame of the chain computed on the way;
* robotcal ``parameter_jacobian(chain, q)``: tool frames and the 6-row Jacobian (N, 6, 41);
* Pinocchio ``forwardKinematics`` per pose in a Python loop, and ``computeJointJacobians`` +
  ``getJointJacobian`` (FK and the tool joint's 6 x 7 joint Jacobian in the world frame, the nearest thing
  it computes) per pose; when ``pinocchio`` is importable (``make bench-venvs``: bench/.venv-pin). At
  N = 10^6 Pinocchio's loop is timed on the first 10^5 poses (its cost per pose does not depend on N).

Interleaved and repeated; min and median of the CPU time per pose (``time.process_time``: at the loads of a
shared machine wall time is too noisy), and the ratio Pinocchio / robotcal (above 1: robotcal cheaper; the
target is 3 for FK + Jacobian at N >= 1000). The small-N fixed cost, the CPU time of one call on one pose
(targets 50 us for forward kinematics, 150 us for a parameter Jacobian), is printed first. The two sides'
tool points agree to 1e-12 m. Run it with and without ``OPENBLAS_NUM_THREADS=1`` (printed in the first line).

``python bench/kinematics_bench.py [--poses 1,100,1000,10000,1000000] [--repeat 7]``
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import time
from collections.abc import Callable

import numpy as np

import iiwa_problem
import robotcal
from identify_bench import machine
from robotcal.kinematics import compile_chain, position_jacobian


def cpu_per_call(fn: Callable[[], object], calls: int, repeat: int) -> float:
    """Smallest CPU time (s) of one call of ``fn``, over ``repeat`` batches of ``calls``."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t) / calls)
    return best


def pinocchio_calls(q: np.ndarray, mdh: np.ndarray) -> dict[str, Callable[[], object]]:
    import pinocchio as pin

    model, set_rows = iiwa_problem.pinocchio_model(q.shape[1])
    set_rows(mdh)
    data = model.createData()
    last = model.njoints - 1

    def fk():
        out = np.empty((len(q), 3))
        for k, qk in enumerate(q):
            pin.forwardKinematics(model, data, qk)
            out[k] = data.oMi[last].translation
        return out

    def jac():
        out = np.empty((len(q), 6, model.nv))
        for k, qk in enumerate(q):
            pin.computeJointJacobians(model, data, qk)
            out[k] = pin.getJointJacobian(model, data, last, pin.ReferenceFrame.WORLD)
        return out

    return {"pinocchio FK per pose": fk, "pinocchio FK + joint Jacobian per pose": jac}


PAIRS = (
    ("robotcal forward_kinematics", "pinocchio FK per pose"),
    ("robotcal FK + position Jacobian (3 x 41)", "pinocchio FK + joint Jacobian per pose"),
)
"""(ours, theirs) whose ratio is printed."""


def robotcal_calls(chain: object, q: np.ndarray) -> dict[str, Callable[[], object]]:
    return {
        "robotcal forward_kinematics": lambda: robotcal.forward_kinematics(chain, q),
        PAIRS[1][0]: lambda: position_jacobian(chain, q),
        "robotcal parameter_jacobian (6 x 41)": lambda: robotcal.parameter_jacobian(chain, q),
    }


def timed(calls: dict[str, Callable[[], object]], sizes: dict[str, int], repeat: int) -> dict[str, list[float]]:
    """CPU seconds per pose of every call, ``repeat`` interleaved runs (each call repeated to about 2000 poses)."""
    times: dict[str, list[float]] = {k: [] for k in calls}
    for _ in range(repeat):
        for k, f in calls.items():
            inner = max(1, 2000 // sizes[k])
            t = time.process_time()
            for _ in range(inner):
                f()
            times[k].append((time.process_time() - t) / inner / sizes[k])
    return times


def report(n: int, times: dict[str, list[float]], repeat: int) -> None:
    print(f"\nN = {n} poses; {repeat} interleaved runs; CPU time; load {os.getloadavg()[0]:.2f}")
    print("| call | min per pose [us] | median per pose [us] |")
    print("|---|---|---|")
    for k, ts in times.items():
        print(f"| {k} | {min(ts) * 1e6:.3f} | {np.median(ts) * 1e6:.3f} |")
    for ours, theirs in PAIRS:
        if theirs in times:
            r_min = min(times[theirs]) / min(times[ours])
            r_med = np.median(times[theirs]) / np.median(times[ours])
            print(f"{theirs} / {ours}: {r_min:.2f} (min), {r_med:.2f} (median)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", default="1,100,1000,10000,1000000")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    model = iiwa_problem.load_model()
    chain = compile_chain(model)
    lim = model.sampling_limits
    print("# kinematics per pose")
    print(machine())
    q1 = np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], (1, model.n_joints))
    fk1 = cpu_per_call(lambda: robotcal.forward_kinematics(chain, q1), 200, args.repeat)
    jac1 = cpu_per_call(lambda: robotcal.parameter_jacobian(chain, q1), 200, args.repeat)
    print(
        f"one pose, CPU per call: forward_kinematics {fk1 * 1e6:.1f} us (target 50), "
        f"parameter_jacobian {jac1 * 1e6:.1f} us (target 150)"
    )
    pin_here = importlib.util.find_spec("pinocchio") is not None
    if not pin_here:
        print("pinocchio not in this environment (make bench-venvs makes bench/.venv-pin)")
    mdh = iiwa_problem.mdh_matrix(model, model.parameters)
    for n in (int(x) for x in args.poses.split(",")):
        q = np.random.default_rng(1).uniform(lim[:, 0], lim[:, 1], (n, model.n_joints))
        calls = robotcal_calls(chain, q)
        sizes = dict.fromkeys(calls, n)
        repeat = args.repeat if n < 10**6 else min(args.repeat, 3)
        if pin_here:
            qp = q[: min(n, 10**5)]
            theirs = pinocchio_calls(qp, mdh)
            gap = np.max(np.abs(theirs["pinocchio FK per pose"]() - robotcal.forward_kinematics(chain, qp)[:, :3, 3]))
            if gap > 1e-12:
                raise SystemExit(f"Pinocchio's tool points differ from robotcal's by {gap:.2e} m")
            calls.update(theirs)
            sizes.update(dict.fromkeys(theirs, len(qp)))
        report(n, timed(calls, sizes, repeat), repeat)


if __name__ == "__main__":
    main()
