"""What the estimated prior costs: identify() under each prior rule on the same problem, in one process.

KUKA iiwa 14, ``all``, 200 random poses, 0.02 mm noise, one BLAS thread (the rule identify uses at
this size). Prints the minimum CPU time of each rule over repeats, interleaved, and the ratio to
``prior="off"``.

    python bench/prior_speed.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robotcal import identify, load_builtin
from robotcal.design import candidate_poses
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements
from robotcal.simulation import as_built_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    model = load_builtin("kuka-iiwa14")
    truth = model.with_parameters(as_built_values(model, np.random.default_rng(0), 1e-3, 1e-3))
    q = candidate_poses(model, 200, seed=0)
    p = forward_kinematics(truth, q)[:, :3, 3] + np.random.default_rng(1).normal(0, 2e-5, (200, 3))
    data = Measurements(q=q, position=p)
    rules = ("estimated", "fixed", "off")
    times: dict[str, list[float]] = {r: [] for r in rules}
    for _ in range(args.repeats):
        for rule in rules:  # interleaved, so that the machine's load falls on every rule alike
            t = time.process_time()
            identify(model, data, "all", prior=rule)
            times[rule].append(time.process_time() - t)
    off = min(times["off"])
    print(f"iiwa14, all, 200 poses: min CPU time over {args.repeats} repeats")
    for rule in rules:
        print(f"{rule:>10} {min(times[rule]) * 1e3:8.1f} ms  {min(times[rule]) / off:5.2f} x off")


if __name__ == "__main__":
    main()
