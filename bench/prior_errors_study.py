"""Each prior rule against as-built errors of one size: ur5e, random poses, position noise, many seeds.

For each seed an as-built ur5e is drawn (``as_built_values``: every length N(0, L), every angle
N(0, A), the device frame included), its tool positions at random poses are measured with noise,
and ``identify(nominal, data, "all")`` fits under each rule. The model error is the RMS tool-position
error of the calibrated model against the as-built one over 200 random poses. Prints, per rule,
the median model error, the median and the mean-square ratio to ``prior="off"``, the seeds that
did not converge, and the median of actual over predicted error.

    python bench/prior_errors_study.py --errors 3,3 --poses 15 --noise-mm 0.5 --seeds 30
"""

from __future__ import annotations

import argparse

import numpy as np

from robotcal import identify, load_model
from robotcal.design import candidate_poses
from robotcal.io import resolve_model_path
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements
from robotcal.simulation import as_built_values
from robotcal.validation import predicted_model_rms


def one(nominal, seed: int, errors: tuple[float, float], poses: int, noise: float, rules, params: str):
    rng = np.random.default_rng(seed)
    truth = nominal.with_parameters(as_built_values(nominal, rng, errors[0] * 1e-3, errors[1] * 1e-3))
    q = candidate_poses(nominal, poses, seed=seed)
    qv = candidate_poses(nominal, 200, seed=10_000 + seed)
    p = forward_kinematics(truth, q)[:, :3, 3] + rng.normal(0, noise, (poses, 3))
    pv = forward_kinematics(truth, qv)[:, :3, 3]
    out = {}
    for rule in rules:
        res = identify(nominal, Measurements(q=q, position=p), params, prior=rule)
        cal = res.calibrated_model(nominal)
        err = float(np.sqrt(np.mean(np.sum((forward_kinematics(cal, qv)[:, :3, 3] - pv) ** 2, axis=1))))
        out[rule] = (err, res.converged, predicted_model_rms(nominal, res, qv))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="ur5e")
    ap.add_argument("--errors", default="3,3", help="length mm, angle mrad")
    ap.add_argument("--poses", type=int, default=15)
    ap.add_argument("--noise-mm", type=float, default=0.5)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--params", default="all")
    ap.add_argument("--rules", default="estimated,fixed,off")
    a = ap.parse_args()
    nominal = load_model(resolve_model_path(a.model))
    errors = tuple(float(x) for x in a.errors.split(","))
    rules = a.rules.split(",")
    runs = [one(nominal, s, errors, a.poses, a.noise_mm * 1e-3, rules, a.params) for s in range(a.seeds)]
    off = np.array([r["off"][0] for r in runs]) if "off" in rules else None
    print(f"{a.model}, errors {a.errors} mm/mrad, {a.poses} poses, {a.noise_mm} mm, {a.seeds} seeds, params {a.params}")
    print(f"{'prior':>10} {'median mm':>10} {'ratio med':>10} {'ms ratio':>9} {'not conv':>9} {'act/pred':>9}")
    for rule in rules:
        e = np.array([r[rule][0] for r in runs])
        conv = sum(not r[rule][1] for r in runs)
        pred = np.array([r[rule][2] for r in runs])
        med = f"{np.median(e / off):10.3f}" if off is not None else f"{'-':>10}"
        ms = f"{np.mean(e**2) / np.mean(off**2):9.3f}" if off is not None else f"{'-':>9}"
        print(f"{rule:>10} {np.median(e) * 1e3:10.3f} {med} {ms} {conv:9d} {np.median(e / pred):9.2f}")


if __name__ == "__main__":
    main()
