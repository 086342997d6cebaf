"""Why the paper's case is hard: what its 14 sine poses determine, direction by direction, and which seeds fail.

The linearised problem of ``d*`` on the paper's 14 sine poses of paper-arm (the picks of
``bench/prior_study.py``): for each singular direction of the Jacobian (in mm of the seven offsets),
the standard deviation with which 0.05 mm of noise determines it, the as-built arm's error along it,
and how much one mm of it moves the tool on the held-out trajectory. Then, per noise seed, the
least-squares estimate along the weakest direction, and for each prior rule the seeds whose
calibrated model is not better than the nominal one on the held-out trajectory, split by whether
the data point along that direction the way the truth lies (the estimate has the truth's sign) or not.

    python bench/prior_paper_directions.py [--seeds 50]
"""

from __future__ import annotations

import argparse

import numpy as np

from prior_study import paper_case, rms
from robotcal import identify
from robotcal.design import select_from_trajectory
from robotcal.io import load_as_built, resolve_model_path
from robotcal.kinematics import forward_kinematics

NOISE = 5e-5


def jacobian(model, q, idx, h=1e-7):
    """Tool-position Jacobian (3N, k) of the parameters ``idx``, by central differences, m/m."""
    cols = []
    for i in idx:
        p, m = model.parameters.copy(), model.parameters.copy()
        p[i] += h
        m[i] -= h
        dp = (
            forward_kinematics(model.with_parameters(p), q)[:, :3, 3]
            - forward_kinematics(model.with_parameters(m), q)[:, :3, 3]
        )
        cols.append(dp.ravel() / (2 * h))
    return np.array(cols).T


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--rules", default="estimated,fixed,off")
    args = ap.parse_args()
    nominal, recorded, held = paper_case()
    truth = load_as_built(resolve_model_path("paper-arm")).parameters - nominal.parameters
    idx = [i for i, n in enumerate(nominal.parameter_names) if n.startswith("d")]
    picks = select_from_trajectory(nominal, recorded, 14)
    J, H = jacobian(nominal, recorded.q[picks], idx), jacobian(nominal, held.q, idx)
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    t = Vt @ truth[idx]
    moves = np.sqrt(np.mean(np.sum((H @ Vt.T).reshape(len(held.q), 3, -1) ** 2, axis=1), axis=0))
    print(f"d* on the 14 sine poses; truth {np.round(truth[idx] * 1e3, 2).tolist()} mm")
    print(f"{'direction':>9} {'data std mm':>12} {'truth mm':>9} {'held-out mm/mm':>15}")
    for j in range(len(s)):
        print(f"{j + 1:>9} {NOISE / s[j] * 1e3:12.3f} {t[j] * 1e3:9.3f} {moves[j]:15.3f}")
    w = Vt[-1]
    print(f"weakest direction (d1..d7): {np.round(w, 2).tolist()}")
    nom = rms(nominal, held.q, held.position)
    held_w = nominal.parameters.copy()
    held_w[idx] += truth[idx] - w * t[-1]  # every other direction exact, the weakest one at nominal
    print(
        f"nominal {nom * 1e3:.3f} mm; all but the weakest direction exact: {rms(nominal.with_parameters(held_w), held.q, held.position) * 1e3:.3f} mm"
    )
    sign_ok, err = [], {r: [] for r in args.rules.split(",")}
    for seed in range(args.seeds):
        measured = recorded.with_noise(NOISE, seed=1000 + seed).subset(picks)
        resid = (measured.position - forward_kinematics(nominal, measured.q)[:, :3, 3]).ravel()
        z = np.linalg.lstsq(J, resid, rcond=None)[0]
        sign_ok.append(np.sign(w @ z) == np.sign(t[-1]))
        for rule in err:
            res = identify(nominal, measured, "d*", use_orientation=False, prior=rule)
            err[rule].append(rms(res.calibrated_model(nominal), held.q, held.position))
    ok = np.array(sign_ok)
    print(
        f"seeds whose least-squares estimate has the truth's sign along the weakest direction: {ok.sum()} of {args.seeds}"
    )
    print(
        f"{'prior':>10} {'not better':>11} {'of them, wrong sign':>20} {'median mm, right sign':>22} {'wrong sign':>11}"
    )
    for rule, e in err.items():
        a = np.array(e)
        worse = a >= nom
        print(
            f"{rule:>10} {worse.sum():>11} {np.sum(worse & ~ok):>20} {np.median(a[ok]) * 1e3:22.3f} "
            f"{np.median(a[~ok]) * 1e3 if (~ok).any() else float('nan'):11.3f}"
        )


if __name__ == "__main__":
    main()
