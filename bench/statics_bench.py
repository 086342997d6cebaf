"""Gravity torques: robotcal's batched ``gravity_torques`` against a loop of MuJoCo calls, in one process.

For N random poses of a built-in KUKA iiwa 14 (7 joints) and of the KR210-like heavy arm of
``tests/models`` (6 joints) with a 150 kg payload, it times

* ``robotcal.kinematics.gravity_torques(model, q, payload=...)``: one call over all N poses;
* ``gravity_torque_jacobian``: the torques and their (N, n, n) derivative, one call;
* MuJoCo on the simulator's model (``robotcal.io.build_spec``, a payload body added): per pose
  ``qpos``, then ``mj_kinematics``, ``mj_comPos`` and ``mj_rne(flg_acc=0)`` at zero velocity, the
  least that gives ``qfrc_bias``.

Best of 3 per entry, the three interleaved; the ratio is MuJoCo's time over ours (above 1: ours is
faster). The largest difference between the two torques, relative to the largest torque, is
printed too. ``PYTHONPATH=src python bench/statics_bench.py`` (``--quick`` for N up to 1000).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np

from robotcal.io import build_spec, load_builtin, load_model
from robotcal.kinematics import Payload, gravity_torque_jacobian, gravity_torques, joint_values
from robotcal.model import RobotModel

HERE = Path(__file__).resolve().parents[1]


def _mujoco(model: RobotModel, payload: Payload) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = build_spec(model)
    tool = np.asarray(model.tool)
    body = spec.body(f"link{len(model.joints)}").add_body(name="payload", pos=tool[:3, :3] @ payload.com + tool[:3, 3])
    body.explicitinertial, body.mass = True, payload.mass
    body.ipos, body.fullinertia = [0.0, 0.0, 0.0], [1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0]
    mj = spec.compile()
    return mj, mujoco.MjData(mj)


def _mujoco_loop(mj: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> np.ndarray:
    out, res = np.empty_like(qpos), np.zeros(mj.nv)
    data.qvel[:] = 0.0
    for k, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(mj, data)
        mujoco.mj_comPos(mj, data)
        mujoco.mj_rne(mj, data, 0, res)
        out[k] = res
    return out


def _time(fn, *args, **kwargs) -> float:
    t = time.perf_counter()
    fn(*args, **kwargs)
    return time.perf_counter() - t


def _case(label: str, model: RobotModel, payload: Payload, sizes: list[int]) -> None:
    mj, data = _mujoco(model, payload)
    lim = model.sampling_limits
    print(f"\n{label}: {model.n_joints} joints, payload {payload.mass:g} kg")
    print(f"{'N':>7} {'ours ms':>9} {'with dtau ms':>13} {'MuJoCo ms':>10} {'ratio':>7} {'max rel diff':>13}")
    for n in sizes:
        q = np.random.default_rng(n).uniform(lim[:, 0], lim[:, 1], size=(n, model.n_joints))
        qpos = joint_values(model, q)  # no mimic and no gains here: the columns are the rows
        times: dict[str, list[float]] = {"ours": [], "jac": [], "mj": []}
        for _ in range(3):  # interleaved, best of 3
            times["ours"].append(_time(gravity_torques, model, q, payload=payload))
            times["jac"].append(_time(gravity_torque_jacobian, model, q, payload=payload))
            times["mj"].append(_time(_mujoco_loop, mj, data, qpos))
        ours, ref = gravity_torques(model, q, payload=payload), _mujoco_loop(mj, data, qpos)
        diff = np.abs(ours - ref).max() / np.abs(ref).max()
        t = {k: 1e3 * min(v) for k, v in times.items()}
        print(f"{n:>7} {t['ours']:>9.3f} {t['jac']:>13.3f} {t['mj']:>10.3f} {t['mj'] / t['ours']:>7.1f} {diff:>13.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 1000 only")
    args = ap.parse_args()
    sizes = [1, 10, 100, 1000] + ([] if args.quick else [10_000])
    _case("kuka-iiwa14", load_builtin("kuka-iiwa14"), Payload(5.0, (0.0, 0.0, 0.1)), sizes)
    _case(
        "kr210-like", load_model(HERE / "tests" / "models" / "kr210-like.yaml"), Payload(150.0, (0.05, 0, 0.25)), sizes
    )


if __name__ == "__main__":
    main()
