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
friction against the published values. The TX40's motor 6 turns with joints 5 and 6 (``--coupling 6,5=1``),
so ``robotcal dynamics`` adds its rotor inertia and friction at qd5 + qd6 (``Iam6, fvm6, fcm6``, the motor
family); the script runs the command again with ``--no-motor-terms`` (friction per joint only) to show
what they change, and with ``--holdout 0.05`` (the friction of nearly the whole log). Each run prints the
held-out relative RMS per motor too (the logged currents, ``K^-T tau``: joint 5's torque is motor 5's plus
motor 6's, which cancel on the held-out part) and the command's note on the wrist's regime (joint 5 turns
with motor 6 in 86 % of the fitted samples and in none of the held-out ones). Last, the published parameter
set (the URDF's inertials and ``TX40_config.yaml``'s friction, rotor inertia and offsets, nothing fitted;
then the inertials fitted on the same first 70 % with the friction held at the published values) is
evaluated with our regressor on the same held-out samples.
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


def _run(args: argparse.Namespace, data: Path, urdf: Path, out: Path, ratios: list[float], extra: list[str]) -> dict:
    opts = _options(args, ratios) + extra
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
    """Held-out errors and friction per joint against the published values. With the motor family, a joint's
    viscous term and rotor inertia at its own speed are its own plus the coupled motor's share (C_mj^2 times it):
    the published fv and Ia (FIGAROH's model adds only the motor's cross terms) are those totals."""
    par = {p["name"]: p for p in result["parameters"]}
    dyn = result["dynamics"]
    e, mt = dyn["calibrated"], dyn.get("motor_terms") or {}
    print(f"held out: the last {dyn['held_out_samples']} samples; filter {dyn['filter']}")
    print(f"motor terms: {mt.get('parameters') if mt.get('added') else 'none'}")
    print(
        "| joint | held-out RMS [N m] | relative | fv (own + motor's) / published [N m s/rad] | fc / fs published [N m] |"
    )
    print("|---|---|---|---|---|")
    C = np.array(mt.get("coupling") or np.eye(len(e["joints"])))
    for k, j in enumerate(e["joints"]):
        fv, fc = par[f"fv{k + 1}"], par[f"fc{k + 1}"]
        share = sum(C[m - 1, k] ** 2 * par[f"fvm{m}"]["identified"] for m in mt.get("motors", []) if mt.get("added"))
        a, b, total = pub["fv"][k], pub["fs"][k], fv["identified"] + share
        own = f"{fv['identified']:.2f} + {share:.2f} = " if share else ""
        print(
            f"| {j} | {e['torque_rms'][k]:.2f} | {100 * e['relative_rms'][k]:.1f} % | {own}{total:.2f} "
            f"+- {fv['std']:.2f} / {a:g} ({100 * (total / a - 1):+.1f} %) | {fc['identified']:.2f} / {b:g} "
            f"({100 * (fc['identified'] / b - 1):+.0f} %) |"
        )
    rms, rel = np.array(e["torque_rms"]), np.array(e["relative_rms"])
    ref = rms / np.where(rel > 0, rel, np.inf)  # each joint's measured torque RMS
    print(f"all joints together: held-out relative RMS {100 * np.sqrt(np.sum(rms**2) / np.sum(ref**2)):.1f} %")
    pm = mt.get("held_out_per_motor")
    if pm:
        print("held-out relative RMS per motor (the logged currents): "
              + ", ".join(f"{m} {100 * r:.1f} %" for m, r in zip(pm["motors"], pm["relative_rms"])))  # fmt: skip
    for note in mt.get("extrapolated", []):
        print(f"note: {note}")
    for m in mt.get("motors", []) if mt.get("added") else []:
        got = {f: par[f"{f}{m}"] for f in ("Iam", "fvm", "fcm")}
        pubs = {"Iam": pub.get(f"Iam{m}"), "fvm": pub.get(f"fvm{m}"), "fcm": pub.get(f"fsm{m}")}
        print(f"motor {m}: " + ", ".join(f"{f}{m} {got[f]['identified']:.4g} +- {got[f]['std']:.2g} (published {pubs[f]})"
                                          for f in got))  # fmt: skip


def _published_values(pub: dict) -> tuple[dict[str, float], dict[str, float]]:
    """The published friction, rotor inertia and offsets as our families hold them: FIGAROH's ``fv5, fv6, Ia5, Ia6``
    are totals at the joint's own speed, ours the joint's own share besides motor 6 (``C_65^2 = 1`` times it)."""
    own = {}
    for k in range(6):
        share = (pub["fvm6"], pub["Iam6"]) if k >= 4 else (0.0, 0.0)
        own |= {f"fv{k + 1}": pub["fv"][k] - share[0], f"fc{k + 1}": pub["fs"][k]}
        own |= {f"fo{k + 1}": pub["offset"][k], f"Ia{k + 1}": pub["Ia"][k] - share[1]}
    return own, {"Iam6": pub["Iam6"], "fvm6": pub["fvm6"], "fcm6": pub["fsm6"]}


def _published_errors(args: argparse.Namespace, data: Path, urdf: Path, pub: dict) -> None:
    """The published parameter set on the same held-out samples, with our regressor: the URDF's inertials and
    ``TX40_config.yaml``'s friction, rotor inertia and offsets as they are, then with the inertials fitted on the
    same first 70 % (the friction held at the published values)."""
    import warnings

    from robotcal.io import load_robot, read_torque_log
    from robotcal.kinematics import joint_torques
    from robotcal.measure import Drive, filter_log
    from robotcal.model import with_dynamics, with_motors
    from robotcal.workflow import calibrate, torque_errors

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # link_6's zero inertia, repaired: the command says so
        robot = load_robot(urdf, repair_inertia=True)
    C = np.eye(6)
    C[5, 4] = 1.0
    offsets = np.radians([float(v) for v in OFFSETS_DEG.split(",")])
    drive = Drive.of(robot.joint_names, ratios=pub["reduction_ratio"], coupling=C, gains=1.0, offsets=offsets)
    cols = {"time": None, "position": COLUMNS.split(","), "effort": COLUMNS.split(",")}
    log = read_torque_log(data / FILES[0], robot, drive=drive, effort="current", effort_path=data / FILES[1],
                          sample_time=SAMPLE_TIME, columns=cols)  # fmt: skip
    log = filter_log(log, cutoff=args.cutoff, decimate=args.decimate, rest_velocity=args.rest_velocity,
                     dead_band=args.dead_band).to_data()  # fmt: skip
    own, motor = _published_values(pub)
    nominal = with_motors(with_dynamics(robot, values=own), C, motor)
    c = calibrate(nominal, log, "inertia", holdout=0.3, seed=0)
    held = log.subset(c.poses.held_out)
    for label, m in (
        ("URDF inertials, published friction", nominal),
        ("inertials fitted, published friction", c.calibrated),
    ):
        e = torque_errors(m, held)
        meas, pred = (drive.motor_torques(t) for t in (held.tau, joint_torques(m, held.q, held.qd, held.qdd)))
        per_motor = np.sqrt(np.mean((meas - pred) ** 2, axis=0) / np.mean(meas**2, axis=0))
        rows = ", ".join(f"{100 * r:.1f} %" for r in e["relative_rms"])
        print(f"published set ({label}): held-out relative RMS {rows} ({len(held)} samples); "
              "per motor " + ", ".join(f"{100 * r:.1f} %" for r in per_motor))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="folder holding " + ", ".join(FILES))
    ap.add_argument("--cutoff", type=float, default=20.0, help="Butterworth cut-off, Hz (default: 20)")
    ap.add_argument("--decimate", type=int, default=25, help="keep every K-th sample (default: 25, 200 Hz)")
    ap.add_argument("--rest-velocity", type=float, default=0.05, help="trim the rest at both ends, rad/s")
    ap.add_argument("--dead-band", type=float, default=0.05, help="velocity dead band of the Coulomb term, rad/s")
    ap.add_argument(
        "--no-wrist", action="store_true", help="skip the second run, friction per joint only (--no-motor-terms)"
    )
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
        runs = [[], ["--no-motor-terms"], ["--holdout", "0.05"]] if not args.no_wrist else [[]]
        for extra in runs:
            _table(_run(args, data, urdf, Path(tmp) / "dyn", pub["reduction_ratio"], extra), pub)
            print()
        _published_errors(args, data, urdf, pub)


if __name__ == "__main__":
    main()
