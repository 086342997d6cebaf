"""A real industrial arm's torque log through ``robotcal dynamics``: the Staubli TX40 of FIGAROH's examples.

The public log (FIGAROH examples, ``examples/staubli_TX40``: BSD) is a 9 s, 5 kHz recording of the six
motor encoders (``pos_read_data.csv``, rad, motor side) and motor currents (``curr_data.csv``) of a
TX40, with the arm's URDF (``tx40_mdh_modified.urdf``) and its published friction and rotor inertia
(``TX40_config.yaml``). This script is not part of the test suite: it needs those four files in
``--data DIR`` and exits with a message when they are absent::

    python bench/tx40_real_log.py --data /tmp/tx40

It runs ``robotcal dynamics`` on the two files with options alone (no time column: rows at
``--sample-time``; the columns named ``Joint_1`` .. in both), and prints the held-out
relative torque RMS per joint on the last 30 % of the moving log and the identified viscous and Coulomb
friction against the published values. It then shows, by ordinary least squares on the same filtered
samples, what the coupled wrist's motor adds: the TX40's motor 6 turns with joints 5 and 6, so its
rotor inertia and friction act on both joints at qd5 + qd6, which the per-joint friction model lacks.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

FILES = ("pos_read_data.csv", "curr_data.csv", "tx40_mdh_modified.urdf", "TX40_config.yaml")
SAMPLE_TIME = 0.0002
OFFSETS_DEG = "0,90,-90,0,0,0"
"""The log's joint readings at the model's zero (FIGAROH's tools subtract pi/2 from joint 2, add it to joint 3)."""
COLUMNS = ",".join(f"Joint_{k}" for k in range(1, 7))
COUPLING = "6,5=1"
"""Motor 6 turns with joint 5 at its own ratio: theta6 = 32 (q5 + q6)."""


def _published(data: Path) -> dict[str, list[float]]:
    doc = yaml.safe_load((data / "TX40_config.yaml").read_text())
    p = doc["identification"]["robot_params"][0]
    return {k: [float(v) for v in p[k]] if isinstance(p[k], list) else float(p[k]) for k in p}


def _options(args: argparse.Namespace, ratios: list[float]) -> list[str]:
    return [
        *("--time-column", "none", "--position-columns", COLUMNS, "--effort-columns", COLUMNS),
        *("--effort", "current", "--sample-time", f"{SAMPLE_TIME}", "--ratios", ",".join(f"{r:g}" for r in ratios)),
        *("--coupling", COUPLING, "--gains", "1,1,1,1,1,1", "--offsets", OFFSETS_DEG),
        *("--cutoff", f"{args.cutoff:g}", "--decimate", str(args.decimate)),
        *("--rest-velocity", f"{args.rest_velocity:g}", "--dead-band", f"{args.dead_band:g}"),
    ]


def _run(args: argparse.Namespace, data: Path, urdf: Path, out: Path, ratios: list[float]) -> dict:
    opts = _options(args, ratios)
    files = ["--data", "pos_read_data.csv", "--effort-data", "curr_data.csv"]
    print("$ robotcal dynamics --model tx40.urdf --repair-inertia", " ".join(files), "--out dyn", " ".join(opts))
    exe = Path(sys.executable).parent / "robotcal"
    cmd = [str(exe), "dynamics", "--model", str(urdf), "--repair-inertia", "--out", str(out), "--force", "--quiet"]
    cmd += ["--data", str(data / files[1]), "--effort-data", str(data / files[3]), *opts]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode not in (0, 1):
        sys.exit(f"robotcal dynamics failed ({done.returncode}): {done.stderr.strip()}")
    return json.loads((out / "result.json").read_text())


def _table(result: dict, pub: dict) -> None:
    par = {p["name"]: p for p in result["parameters"]}
    e = result["dynamics"]["calibrated"]
    print(f"held out: the last {result['dynamics']['held_out_samples']} samples; filter {result['dynamics']['filter']}")
    print(
        "| joint | held-out RMS [N m] | relative | fv identified / published [N m s/rad] | fc identified / fs published [N m] |"
    )
    print("|---|---|---|---|---|")
    for k, j in enumerate(e["joints"]):
        fv, fc = par[f"fv{k + 1}"], par[f"fc{k + 1}"]
        a, b = pub["fv"][k], pub["fs"][k]
        print(
            f"| {j} | {e['torque_rms'][k]:.2f} | {100 * e['relative_rms'][k]:.1f} % | {fv['identified']:.2f} "
            f"+- {fv['std']:.2f} / {a:g} ({100 * (fv['identified'] / a - 1):+.1f} %) | {fc['identified']:.2f} / {b:g} "
            f"({100 * (fc['identified'] / b - 1):+.0f} %) |"
        )


def _wrist(args: argparse.Namespace, data: Path, urdf: Path, pub: dict) -> None:
    """Ordinary least squares with and without the coupled motor 6's inertia and friction on joints 5 and 6."""
    from robotcal.io import load_robot, read_torque_log
    from robotcal.kinematics import torque_regressor
    from robotcal.measure import Drive, filter_log
    from robotcal.model import dynamic_names, with_dynamics

    m = with_dynamics(load_robot(str(urdf), repair_inertia=True))
    C = np.eye(6)
    C[5, 4] = 1.0
    drive = Drive.of(m.joint_names, ratios=pub["reduction_ratio"], coupling=C, gains=1.0,
                     offsets=np.radians([float(v) for v in OFFSETS_DEG.split(",")]))  # fmt: skip
    cols = {"time": None, "position": COLUMNS.split(","), "effort": COLUMNS.split(",")}
    raw = read_torque_log(data / "pos_read_data.csv", m, drive=drive, effort="current", sample_time=SAMPLE_TIME,
                          effort_path=data / "curr_data.csv", columns=cols)  # fmt: skip
    kw = dict(cutoff=args.cutoff, decimate=args.decimate, rest_velocity=args.rest_velocity, dead_band=args.dead_band)
    d = filter_log(raw, **kw).to_data()
    Y = torque_regressor(m, d.q, d.qd, d.qdd)
    extra = np.zeros((*d.q.shape, 3))
    extra[:, 4, 0], extra[:, 5, 0] = d.qdd[:, 5], d.qdd[:, 4]  # motor 6's rotor inertia: the cross terms
    extra[:, 4, 1], extra[:, 5, 1] = d.qd[:, 5], d.qd[:, 4]  # its viscous friction: the cross terms
    extra[:, 4, 2] = extra[:, 5, 2] = np.sign(d.qd[:, 4] + d.qd[:, 5])  # its Coulomb friction, at qd5 + qd6
    s, names = int(round(0.7 * len(d.q))), dynamic_names(m)
    print("\nOrdinary least squares on the same filtered samples (first 70 % fitted, last 30 % held out):")
    for label, A in (
        ("per-joint friction (robotcal's model)", Y),
        ("+ motor 6 (Ia, fv, fc) on joints 5, 6", np.concatenate([Y, extra], 2)),
    ):
        x = np.linalg.lstsq(A[:s].reshape(-1, A.shape[2]), d.tau[:s].ravel(), rcond=1e-10)[0]
        e = d.tau[s:] - A[s:] @ x
        rel = np.sqrt((e**2).mean(0) / (d.tau[s:] ** 2).mean(0))
        fv = [x[names.index(f"fv{k}")] for k in range(1, 7)]
        fc = [x[names.index(f"fc{k}")] for k in range(1, 7)]
        print(f"  {label}: held-out relative RMS % {np.round(100 * rel, 1).tolist()}")
        print(
            f"    fv {np.round(fv, 2).tolist()} (published {pub['fv']}); fc {np.round(fc, 2).tolist()} (fs {pub['fs']})"
        )
        if A.shape[2] > Y.shape[2]:
            print(f"    motor 6: Ia {x[-3]:.4f} (Iam6 {pub['Iam6']}), fv {x[-2]:.3f} (fvm6 {pub['fvm6']}), "
                  f"fc {x[-1]:.3f} (fsm6 {pub['fsm6']})")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="folder holding " + ", ".join(FILES))
    ap.add_argument("--cutoff", type=float, default=20.0, help="Butterworth cut-off, Hz (default: 20)")
    ap.add_argument("--decimate", type=int, default=25, help="keep every K-th sample (default: 25, 200 Hz)")
    ap.add_argument("--rest-velocity", type=float, default=0.05, help="trim the rest at both ends, rad/s")
    ap.add_argument("--dead-band", type=float, default=0.05, help="velocity dead band of the Coulomb term, rad/s")
    ap.add_argument("--no-wrist", action="store_true", help="skip the least-squares study of the coupled wrist")
    args = ap.parse_args()
    data = Path(args.data)
    missing = [f for f in FILES if not (data / f).is_file()]
    if missing:
        sys.exit(
            f"{data}: {', '.join(missing)} not found. Copy them from FIGAROH's examples "
            "(github.com/thanhndv212/figaroh-examples, examples/staubli_TX40/{data,config,urdf}) into --data."
        )
    pub = _published(data)
    with tempfile.TemporaryDirectory() as tmp:
        urdf = Path(tmp) / "tx40.urdf"
        urdf.write_text((data / "tx40_mdh_modified.urdf").read_text())
        result = _run(args, data, urdf, Path(tmp) / "dyn", pub["reduction_ratio"])
        _table(result, pub)
        if not args.no_wrist:
            _wrist(args, data, urdf, pub)


if __name__ == "__main__":
    main()
