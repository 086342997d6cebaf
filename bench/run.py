"""Benchmarks, run by `make bench`. Figures are ratios against a reference run in the same process.

1. Batched forward kinematics against a per-pose loop of the paper's Eq. 4 matrices.
2. The analytic parameter Jacobian against central finite differences (2 P batched FK calls).
3. MuJoCo measurement: simulated time per wall-clock time (real-time factor).
"""

from __future__ import annotations

import time

import numpy as np

from robotcal import forward_kinematics, load_builtin, load_builtin_as_built, parameter_jacobian
from robotcal.kinematics import compile_chain
from robotcal.params import ParameterSpace
from robotcal.simulation import Simulator, SineTrajectory


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def eq4(theta, d, a, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1.0]])


def per_pose_fk(model, q):
    out = np.empty((len(q), 4, 4))
    for k, qk in enumerate(q):
        T = np.array(model.base)
        for j, qi in zip(model.joints, qk):
            T = T @ eq4(j.theta + qi, j.d, j.a, j.alpha)
        out[k] = T @ model.tool
    return out


def main() -> None:
    model = load_builtin("paper-arm")
    rng = np.random.default_rng(0)
    q = rng.uniform(-2, 2, size=(5000, 7))
    np.testing.assert_allclose(forward_kinematics(model, q), per_pose_fk(model, q), atol=1e-13)
    t_batch = best_of(lambda: forward_kinematics(model, q))
    t_loop = best_of(lambda: per_pose_fk(model, q), repeat=2)
    print(f"forward kinematics, 5000 poses: batched is {t_loop / t_batch:.0f}x faster than a per-pose Eq. 4 loop")

    # the calibration's vector: the robot's parameters, then the device frame base_* of the set-up
    space = ParameterSpace.from_model(model)
    chain = compile_chain(model, space)
    phi = space.nominal
    P = len(phi)

    def fd():
        J = np.empty((len(q), 3, P))
        for c in range(P):
            e = np.zeros(P)
            e[c] = 1e-6
            J[:, :, c] = (
                forward_kinematics(chain, q, phi + e)[:, :3, 3] - forward_kinematics(chain, q, phi - e)[:, :3, 3]
            ) / 2e-6
        return J

    t_an = best_of(lambda: parameter_jacobian(chain, q, phi))
    t_fd = best_of(fd, repeat=2)
    print(
        f"parameter Jacobian ({P} columns, 5000 poses): analytic is {t_fd / t_an:.1f}x faster than central differences"
    )

    sim = Simulator(load_builtin_as_built("paper-arm"))
    traj = SineTrajectory.paper(7)
    t_sim = best_of(lambda: sim.run(traj, 10.0, 0.1), repeat=3)
    print(f"MuJoCo measurement, 10 s at 1 ms steps: {10.0 / t_sim:.0f}x real time")


if __name__ == "__main__":
    main()
