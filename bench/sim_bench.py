"""Measurement: robotcal's simulated trajectories and settles against mujoco.rollout's raw throughput.

The arms are the as-built ``paper-arm`` (7 joints; its demo's measurement) and ``kuka-kr210``'s
as-built elastic arm (6 motor-side joints and 6 link-side springs). For one model and the same
controls, interleaved and repeated:

* **trajectory**: ``Simulator.run(SineTrajectory.heldout(n), duration, sample_dt)``, the whole
  call (commands, physics, the tool site read from the state at every sample, the Measurements),
  against ``mujoco.rollout.rollout`` of the same model from the same initial state under the same
  precomputed controls (all the states, nothing read from them; the sensors robotcal reads the tool
  site through are switched off for it, ``mjDSBL_SENSOR``), and against a hand-written loop of
  ``mj_step`` that reads the tool site from the state at every sample (what robotcal did before);
* **settle**: ``Simulator.settle`` of designed poses, against the same physics steps done by
  ``mj_step(m, d, nstep)`` per pose with the steps known in advance (the least a settle can cost),
  and against a loop that tests the arm's speed after every ``mj_step`` (what robotcal did before).

Each method's recorded joint values are checked bit for bit against robotcal's. Printed, with the
machine and its load: trajectories (or settles) per CPU second, the CPU time (every method runs on
the calling thread, so CPU time is its work, whatever else the machine runs) and the wall time, min
and median of the interleaved runs, and the ratio of robotcal's time to each method's, by CPU and
by wall time (target for trajectories: within 1.2x of rollout's).

``python bench/sim_bench.py [--repeat 7] [--duration 10] [--sample-dt 0.1,0.01]``
"""

from __future__ import annotations

import argparse
import copy
import os
import platform
import time
from collections.abc import Callable
from dataclasses import replace

import mujoco
import numpy as np
from mujoco import rollout

from robotcal import load_builtin, load_builtin_as_built
from robotcal.design import candidate_poses
from robotcal.kinematics import Payload, with_payload
from robotcal.simulation import Simulator, SineTrajectory

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


def machine() -> str:
    """One line: the machine, the versions and the load."""
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (
        f"{platform.machine()} {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}, "
        f"numpy {np.__version__}, mujoco {mujoco.__version__}; load average {load}"
    )


def arms() -> dict[str, Simulator]:
    kr = load_builtin_as_built("kuka-kr210")
    tool = np.array(kr.tool)
    tool[:3, 3] = (0.12, 0.06, 0.25)  # tests/test_elastic_sim.py's reflector, 150 kg on the flange
    elastic = replace(with_payload(kr, Payload(150.0, (0.05, -0.02, 0.2))), tool=tool)
    return {"paper-arm": Simulator(load_builtin_as_built("paper-arm")), "kuka-kr210 elastic": Simulator(elastic)}


def bare(sim: Simulator, q0: np.ndarray) -> tuple[mujoco.MjModel, mujoco.MjData, np.ndarray]:
    """The simulator's model without the sensors of robotcal's recording (``mjDSBL_SENSOR``), a data for it,
    and the full physics state of the arm at rest at command ``q0``, as robotcal starts from it."""
    m = copy.copy(sim.mj_model)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    sim._reset(q0)
    s0 = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(sim.mj_model, sim.mj_data, s0, _STATE)
    return m, mujoco.MjData(m), s0


def trajectory_methods(sim: Simulator, duration: float, sample_dt: float) -> dict[str, Callable[[], np.ndarray]]:
    """robotcal, raw rollout and a hand-written loop; each returns the recorded joint values (samples, n)."""
    dt, ind = sim.timestep, sim._ind
    traj = SineTrajectory.heldout(sim.robot.n_joints)
    every = int(round(sample_dt / dt))
    n_steps = int(round(duration / sample_dt)) * every
    ctrl = sim._target(traj(np.arange(n_steps) * dt))  # the controls, for the methods given them in advance
    m, d, s0 = bare(sim, traj(np.zeros(1))[0])
    site = sim._site

    def ours() -> np.ndarray:
        return sim.run(traj, duration, sample_dt).q

    def raw() -> np.ndarray:
        states, _ = rollout.rollout(m, d, s0[None], ctrl[None], initial_warmstart=np.zeros((1, m.nv)))
        return sim._reading(np.vstack([s0[None], states[0, every - 1 :: every]])[:, 1 + ind])

    def loop() -> np.ndarray:
        mujoco.mj_setState(m, d, s0, _STATE)
        d.qacc_warmstart[:] = 0.0
        q, p = np.empty((n_steps // every + 1, len(ind))), np.empty((n_steps // every + 1, 3))
        for k in range(n_steps + 1):
            if k % every == 0:
                mujoco.mj_kinematics(m, d)
                q[k // every], p[k // every] = sim._reading(d.qpos[ind]), d.site_xpos[site]
            if k < n_steps:
                d.ctrl[:] = ctrl[k]
                mujoco.mj_step(m, d)
        return q

    return {"robotcal Simulator.run": ours, "mujoco.rollout (raw)": raw, "mj_step loop, site read per sample": loop}


def settle_methods(sim: Simulator, poses: np.ndarray) -> dict[str, Callable[[], np.ndarray]]:
    """robotcal's settle, the same steps known in advance, and a test after every step; each returns q (K, n)."""
    m, d, s0 = bare(sim, poses[0])
    targets = [sim._target(p) for p in poses]
    steps: list[int] = []  # the steps each pose takes, from the loop that tests after every step

    def loop() -> np.ndarray:
        mujoco.mj_setState(m, d, s0, _STATE)
        d.qacc_warmstart[:] = 0.0
        out, counts = [], []
        for c in targets:
            d.ctrl[:] = c
            t0, n = d.time, 0
            while True:
                mujoco.mj_step(m, d)
                n += 1
                if d.time - t0 >= 0.2 and np.max(np.abs(d.qvel)) < 1e-6:
                    break
            out.append(sim._reading(d.qpos[sim._ind]))
            counts.append(n)
        steps[:] = counts
        return np.array(out)

    def known() -> np.ndarray:
        mujoco.mj_setState(m, d, s0, _STATE)
        d.qacc_warmstart[:] = 0.0
        out = []
        for c, n in zip(targets, steps):
            d.ctrl[:] = c
            mujoco.mj_step(m, d, nstep=n)
            out.append(sim._reading(d.qpos[sim._ind]))
        return np.array(out)

    def ours() -> np.ndarray:
        return sim.settle(poses).q

    loop()
    return {"robotcal Simulator.settle": ours, "mj_step nstep, steps known": known, "mj_step loop, test per step": loop}


def compare(title: str, methods: dict[str, Callable[[], np.ndarray]], repeat: int, per: str) -> None:
    """Check that every method records robotcal's joint values, then time them interleaved: CPU and wall."""
    ref = next(iter(methods.values()))()
    for name, f in methods.items():
        if not np.array_equal(f(), ref):
            raise SystemExit(f"{title}: {name} records other joint values than robotcal")
    cpu: dict[str, list[float]] = {k: [] for k in methods}
    wall: dict[str, list[float]] = {k: [] for k in methods}
    for _ in range(repeat):
        for k, f in methods.items():
            c, t = time.process_time(), time.perf_counter()
            f()
            wall[k].append(time.perf_counter() - t)
            cpu[k].append(time.process_time() - c)
    ours = next(iter(methods))
    print(f"\n{title}; {repeat} interleaved runs; load {os.getloadavg()[0]:.2f}")
    print(
        f"| method | {per} per CPU second (best / median) | CPU ms (min / median) | wall ms (min / median) "
        "| robotcal's time / its: CPU (min / median) | wall (min / median) |"
    )
    print("|---|---|---|---|---|---|")
    for k in methods:
        c, w = cpu[k], wall[k]
        rc = (min(cpu[ours]) / min(c), np.median(cpu[ours]) / np.median(c))
        rw = (min(wall[ours]) / min(w), np.median(wall[ours]) / np.median(w))
        print(
            f"| {k} | {1 / min(c):.1f} / {1 / np.median(c):.1f} | {min(c) * 1e3:.1f} / {np.median(c) * 1e3:.1f} "
            f"| {min(w) * 1e3:.1f} / {np.median(w) * 1e3:.1f} | {rc[0]:.2f} / {rc[1]:.2f} | {rw[0]:.2f} / {rw[1]:.2f} |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--sample-dt", default="0.1,0.01")
    ap.add_argument("--poses", type=int, default=20)
    args = ap.parse_args()
    print("# measurement: robotcal's simulation against mujoco.rollout")
    print(machine())
    for name, sim in arms().items():
        steps = int(round(args.duration / sim.timestep))
        for sample_dt in (float(x) for x in args.sample_dt.split(",")):
            methods = trajectory_methods(sim, args.duration, sample_dt)
            title = f"{name}: a {args.duration:g} s trajectory, {steps} steps of {sim.timestep * 1e3:g} ms, sampled every {sample_dt:g} s"
            compare(title, methods, args.repeat, "trajectories")
        nominal = load_builtin(name.split()[0])
        poses = candidate_poses(nominal, args.poses, seed=0)
        compare(f"{name}: settle at {args.poses} poses", settle_methods(sim, poses), args.repeat, "settles")
    print(f"\nload average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
