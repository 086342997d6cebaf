"""The paper's case under each prior rule: 14 sine poses of paper-arm, d*, 0.05 mm noise, many seeds.

For each noise seed: the calibrated model's error on the held-out trajectory (against the
simulator's noise-free positions), the nominal model's, and the error predicted from the reported
covariance (``predicted_model_rms``). Prints medians, the count of seeds better than nominal and
the median of actual over predicted, per rule (``prior='estimated'`` is the default).

    python bench/prior_study.py [--seeds 50]
"""

from __future__ import annotations

import argparse

import numpy as np

from robotcal import identify
from robotcal.apps.demo import DURATION_S, SAMPLE_DT_S, heldout_trajectory
from robotcal.design import select_from_trajectory
from robotcal.io import load_as_built, load_model, resolve_model_path
from robotcal.kinematics import forward_kinematics
from robotcal.simulation import Simulator, SineTrajectory
from robotcal.validation import predicted_model_rms


def paper_case():
    path = resolve_model_path("paper-arm")
    nominal = load_model(path)
    sim = Simulator(load_as_built(path))
    n = nominal.n_joints
    recorded = sim.run(SineTrajectory.paper(n), DURATION_S, SAMPLE_DT_S)
    held = sim.run(heldout_trajectory(n), DURATION_S, SAMPLE_DT_S)
    return nominal, recorded, held


def rms(model, q, p):
    pm = forward_kinematics(model, q)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((pm - p) ** 2, axis=1))))


def study(seeds: int, rules: list[str], noise: float = 5e-5) -> dict[str, dict[str, float]]:
    nominal, recorded, held = paper_case()
    before = rms(nominal, held.q, held.position)
    out = {}
    for rule in rules:
        actual, predicted = [], []
        for seed in range(seeds):
            measured = recorded.with_noise(noise, seed=1000 + seed)
            picks = select_from_trajectory(nominal, measured, 14)
            res = identify(nominal, measured.subset(picks), "d*", use_orientation=False, prior=rule)
            cal = res.calibrated_model(nominal)
            actual.append(rms(cal, held.q, held.position))
            predicted.append(predicted_model_rms(nominal, res, held.q))
        a, p = np.array(actual), np.array(predicted)
        out[rule] = {
            "nominal_mm": before * 1e3,
            "median_mm": float(np.median(a)) * 1e3,
            "better": int(np.sum(a < before)),
            "seeds": seeds,
            "ratio_median": float(np.median(a / p)),
            "predicted_median_mm": float(np.median(p)) * 1e3,
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--rules", default="estimated,fixed,off")
    args = ap.parse_args()
    res = study(args.seeds, args.rules.split(","))
    print(f"paper arm, 14 sine poses, d*, 0.05 mm, {args.seeds} seeds; held-out trajectory model error")
    print(f"{'prior':>10} {'nominal mm':>11} {'median mm':>10} {'better':>7} {'actual/predicted':>17} {'pred mm':>8}")
    for rule, r in res.items():
        print(
            f"{rule:>10} {r['nominal_mm']:11.3f} {r['median_mm']:10.3f} {r['better']:>3}/{r['seeds']:<3} "
            f"{r['ratio_median']:17.2f} {r['predicted_median_mm']:8.3f}"
        )


if __name__ == "__main__":
    main()
