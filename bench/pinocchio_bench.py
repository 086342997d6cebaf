"""robotcal's identification against Pinocchio inside scipy, on the same problem (ratios in one process).

Run: ``pip install -e '.[bench]'`` (Pinocchio 4.1.0, PyPI name ``pin``), then
``python bench/pinocchio_bench.py`` and ``OPENBLAS_NUM_THREADS=1 python bench/pinocchio_bench.py``
(``make bench`` runs it when ``pinocchio`` is importable). ``--poses 50,100,200`` and ``--repeat 3``
(the defaults) set the pose counts and the number of timed runs.

The problem, the same for both sides
------------------------------------
* Robot: the built-in UR5e written to URDF by robotcal (``urdf_string``) into a temporary folder,
  read back by ``robotcal.load_robot`` (six ``urdf`` rows: origin, corrections
  ``Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx)``, rotation about the axis) and by
  ``pinocchio.buildModelFromUrdf`` (six revolute joints, the tool a frame on the last joint).
* As-built arm: every joint origin moved by ``x_i, y_i, z_i`` ~ N(0, 1 mm) and
  ``rx_i, ry_i, rz_i`` ~ N(0, 1 mrad), seed 1 (36 errors); the tool and the joint offsets are exact.
* Poses: 50, 100 and 200 joint vectors uniform within the joint limits (+-2 pi), seed 2; measured: the tool
  point's position (m), noise-free, and again with N(0, 0.05 mm) noise per axis (seed 3).
* The truth positions come from robotcal's as-built model. Pinocchio, with each
  ``model.jointPlacements[i]`` set to the nominal placement times the same correction
  (``pinocchio.rpy.rpyToMatrix(rx, ry, rz)``, ``[x, y, z]``), must reproduce them to 1e-12 m before
  anything is timed.
* Parameters: robotcal is asked for ``x*,y*,z*,rx*,ry*,rz*`` (the 36 origin corrections) and finds
  the identifiable base set (23 of them; the other 13 are held at nominal). Both sides then fit
  exactly that base set from the nominal start (all corrections 0), unweighted least squares of
  measured minus modelled tool positions (3 N residuals).
* robotcal: ``robotcal.identify(model, Measurements(q, positions), names)``, Gauss-Newton
  (its default), batched kinematics and analytic Jacobian. Timed twice: with the base set given
  (the like-for-like figure) and with the 36 asked for (it then also finds the base set).
* Pinocchio + scipy: ``scipy.optimize.least_squares`` (``trf`` and ``lm``, default tolerances)
  on a residual that sets the joint placements from the parameter vector, then runs
  ``pinocchio.forwardKinematics`` + ``pinocchio.updateFramePlacement`` (the tool frame only) per
  pose in a Python loop. Jacobian: scipy's default 2-point finite differences (k + 1 residual
  calls per Jacobian, k = 23), and an analytic one built from the same loop's joint placements
  (``data.oMi``): a translation correction moves the tool along an axis of the joint's nominal
  frame, a rotation turns it about the axis of its factor through the corrected frame's origin.
* Checks: the two sides' parameters agree to 1e-8 (rad, m) on noise-free data, and their RMS
  residuals to 1e-9 m on both data sets; the analytic Jacobian matches central differences.
  Timing is the best of 3 runs of each full fit, printed as a ratio to robotcal's; for context,
  the time of one residual + Jacobian evaluation of each, and of one SVD of the Jacobian's size.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

import robotcal
from robotcal.io import urdf_string
from robotcal.kinematics import compile_chain
from robotcal.params import ParameterSpace

FIELDS = ("x", "y", "z", "rx", "ry", "rz")
ORIGIN_SET = "x*,y*,z*,rx*,ry*,rz*"


NOTES = (
    "What favours Pinocchio + scipy:",
    "- robotcal's identify() also computes standard errors, the identifiability report (at the start and the end) "
    "and outlier scores, and its Jacobian has a column for every parameter of the model, not only the 23;",
    "- scipy's default tolerances stop trf after fewer evaluations (noise-free RMS about 1e-10 m, robotcal's 1e-16);",
    "- the Pinocchio loop updates the tool frame only (updateFramePlacement), faster than updateFramePlacements.",
    "What favours robotcal:",
    "- Pinocchio is called once per pose from Python (it has no batched kinematics in Python), and the analytic "
    "Jacobian here is numpy over that loop's data.oMi, not compiled code.",
    "Without OPENBLAS_NUM_THREADS=1, OpenBLAS's threaded SVD of tall matrices can take 100x longer on a busy "
    "machine (see the SVD line): robotcal and trf take SVDs, MINPACK's lm does not.",
)


def best_of(fn, repeat: int):
    """(best wall time in s, last result) of ``repeat`` calls of ``fn``."""
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def split_name(name: str) -> tuple[str, int]:
    """('rx', 3) of 'rx3'."""
    field = name.rstrip("0123456789")
    return field, int(name[len(field) :])


class PinocchioProblem:
    """The tool positions of a Pinocchio model whose joint placements carry the corrections ``names``."""

    def __init__(self, urdf: Path, joint_names, names, q, measured):
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        if self.model.nq != len(joint_names):
            raise SystemExit(f"Pinocchio: nq = {self.model.nq}, expected {len(joint_names)} revolute joints")
        self.ids = [self.model.getJointId(n) for n in joint_names]
        self.parents = [self.model.parents[j] for j in self.ids]
        self.nominal = [pin.SE3(self.model.jointPlacements[j]) for j in self.ids]
        self.tool = self.model.getFrameId("tool")
        self.names = list(names)
        self.slots = [(int(split_name(n)[1]) - 1, FIELDS.index(split_name(n)[0])) for n in self.names]
        self.q = np.ascontiguousarray(q, dtype=float)
        self.measured = np.asarray(measured, dtype=float)
        self.calls = 0

    def corrections(self, x) -> np.ndarray:
        """(6 joints, 6 fields) corrections of the vector ``x`` (the fitted names; others 0)."""
        c = np.zeros((len(self.ids), 6))
        for (i, f), v in zip(self.slots, x):
            c[i, f] = v
        return c

    def set(self, c) -> list[np.ndarray]:
        """Put the corrections (6, 6) into the joint placements; the rotation factors Rz, Rz Ry of each."""
        factors = []
        for j, M0, (x, y, z, rx, ry, rz) in zip(self.ids, self.nominal, c):
            self.model.jointPlacements[j] = M0 * pin.SE3(pin.rpy.rpyToMatrix(rx, ry, rz), np.array([x, y, z]))
            factors.append((pin.rpy.rpyToMatrix(0.0, 0.0, rz), pin.rpy.rpyToMatrix(0.0, ry, rz)))
        return factors

    def positions(self, c) -> np.ndarray:
        """Tool positions (N, 3), m, of the corrections ``c`` (6, 6): one Pinocchio call per pose."""
        self.set(c)
        model, data, fid = self.model, self.data, self.tool
        out = np.empty((len(self.q), 3))
        for k, qk in enumerate(self.q):
            pin.forwardKinematics(model, data, qk)
            out[k] = pin.updateFramePlacement(model, data, fid).translation
        return out

    def residual(self, x) -> np.ndarray:
        """Measured minus modelled tool positions, shape (3 N,), m."""
        self.calls += 1
        return (self.measured - self.positions(self.corrections(x))).ravel()

    def jacobian(self, x) -> np.ndarray:
        """Analytic Jacobian (3 N, k) of :meth:`residual`, from the joint placements of the same loop."""
        self.calls += 1
        factors = self.set(self.corrections(x))
        model, data, fid = self.model, self.data, self.tool
        n, J = len(self.q), len(self.ids)
        R = np.empty((n, J, 3, 3))  # rotation of each joint's nominal frame (before its correction), world
        o = np.empty((n, J, 3))  # origin of each joint's corrected frame, world
        p = np.empty((n, 3))
        for k, qk in enumerate(self.q):
            pin.forwardKinematics(model, data, qk)
            p[k] = pin.updateFramePlacement(model, data, fid).translation
            for i, (j, parent, M0) in enumerate(zip(self.ids, self.parents, self.nominal)):
                R[k, i] = data.oMi[parent].rotation @ M0.rotation
                o[k, i] = data.oMi[j].translation
        e = np.eye(3)
        cols = []
        for i, f in self.slots:
            if f < 3:  # translation along the nominal frame's axis
                d = R[:, i] @ e[f]
            else:  # rotation rx, ry, rz: about R e_x after Rz Ry, R e_y after Rz, R e_z
                Rz, Rzy = factors[i]
                axis = {3: Rzy @ e[0], 4: Rz @ e[1], 5: e[2]}[f]
                d = np.cross(R[:, i] @ axis, p - o[:, i])
            cols.append(-d)
        return np.stack(cols, axis=-1).reshape(3 * n, len(cols))


def build_problem(n_poses: int, workdir: Path):
    """The URDF, robotcal's model of it, the 36 as-built errors, the poses and the truth positions."""
    urdf = workdir / "ur5e.urdf"
    urdf.write_text(urdf_string(robotcal.load_builtin("ur5e")))
    model = robotcal.load_robot(urdf)
    rng = np.random.default_rng(1)
    errors = {f"{f}{i}": rng.normal(0.0, 1e-3) for i in range(1, model.n_joints + 1) for f in FIELDS}
    truth = model.with_parameters(errors)
    lim = model.joint_limits
    q = np.random.default_rng(2).uniform(lim[:, 0], lim[:, 1], size=(n_poses, model.n_joints))
    positions = robotcal.forward_kinematics(truth, q)[:, :3, 3]
    return urdf, model, errors, q, positions


def check_same_kinematics(pp: PinocchioProblem, errors, positions) -> float:
    """Largest distance (m) between Pinocchio with the as-built corrections and robotcal's truth positions."""
    c = np.array([[errors[f"{f}{i + 1}"] for f in FIELDS] for i in range(len(pp.ids))])
    gap = float(np.abs(pp.positions(c) - positions).max())
    if gap > 1e-12:
        raise SystemExit(f"Pinocchio and robotcal disagree on the as-built arm by {gap:.3g} m")
    return gap


def check_jacobian(pp: PinocchioProblem, x) -> float:
    """Largest difference between the analytic Jacobian and central differences, relative to its largest entry."""
    J = pp.jacobian(x)
    h, Jfd = 1e-7, np.empty_like(J)
    for c in range(len(x)):
        e = np.zeros(len(x))
        e[c] = h
        Jfd[:, c] = (pp.residual(x + e) - pp.residual(x - e)) / (2 * h)
    err = float(np.abs(J - Jfd).max() / np.abs(J).max())
    if err > 1e-6:
        raise SystemExit(f"analytic Pinocchio Jacobian differs from central differences by {err:.3g} (relative)")
    return err


def rms(r) -> float:
    return float(np.sqrt(np.mean(np.square(r))))


def per_evaluation(model, pp: PinocchioProblem, q, names, repeat: int) -> dict[str, float]:
    """Time (s) of one residual + Jacobian evaluation of each approach, at the nominal parameters."""
    space = ParameterSpace.from_model(model)
    chain, phi = compile_chain(model, space), space.nominal
    k, x0 = len(names), np.zeros(len(names))
    t_rc, _ = best_of(lambda: robotcal.parameter_jacobian(chain, q, phi), 5 * repeat)
    t_res, _ = best_of(lambda: pp.residual(x0), 5 * repeat)
    t_an, _ = best_of(lambda: (pp.residual(x0), pp.jacobian(x0)), 2 * repeat)
    m, d, fid = pp.model, pp.data, pp.tool

    def loop(update_all: bool):
        out = np.empty((len(q), 3))
        for k, qk in enumerate(q):
            pin.forwardKinematics(m, d, qk)
            if update_all:
                pin.updateFramePlacements(m, d)
                out[k] = d.oMf[fid].translation
            else:
                out[k] = pin.updateFramePlacement(m, d, fid).translation
        return out

    t_one, _ = best_of(lambda: loop(False), 5 * repeat)
    t_all, _ = best_of(lambda: loop(True), 5 * repeat)
    A = np.random.default_rng(0).normal(size=(3 * len(q), k))
    t_svd, _ = best_of(lambda: np.linalg.svd(A, full_matrices=False), 5 * repeat)
    return {
        f"robotcal: batched FK + analytic Jacobian ({len(phi)} columns)": t_rc,
        f"Pinocchio: residual + 2-point Jacobian ({k + 1} loops)": (k + 1) * t_res,
        "Pinocchio: residual + analytic Jacobian": t_an,
        "Pinocchio, per pose: forwardKinematics + updateFramePlacement (tool frame)": t_one / len(q),
        "Pinocchio, per pose: forwardKinematics + updateFramePlacements (every frame)": t_all / len(q),
        f"numpy.linalg.svd of a ({3 * len(q)}, {k}) matrix (both robotcal and trf take SVDs)": t_svd,
    }


def fit_scipy(pp: PinocchioProblem, method: str, analytic: bool):
    """``least_squares`` from the nominal start; (x, RMS m, nfev, njev, residual loops run, status)."""
    pp.calls = 0
    jac = pp.jacobian if analytic else "2-point"
    sol = least_squares(pp.residual, np.zeros(len(pp.names)), jac=jac, method=method)
    res_calls = pp.calls - (sol.njev or 0) if analytic else pp.calls
    return sol.x, rms(sol.fun), sol.nfev, sol.njev, res_calls, sol.status


def run(noise: float, args, urdf, model, errors, q, truth_pos) -> list[float]:
    """Fit one data set with every approach; print agreement, calls and the timing ratios."""
    meas = truth_pos + (np.random.default_rng(3).normal(0.0, noise, truth_pos.shape) if noise else 0.0)
    data = robotcal.Measurements(q, meas)
    print(f"\n== {len(q)} poses, tool positions {'noise-free' if not noise else f'+ N(0, {noise * 1e3:g} mm)'} ==")
    asked = robotcal.identify(model, data, ORIGIN_SET)
    names = list(asked.names)
    rc_full = dict(zip(asked.names, asked.identified))
    t_rc, res = best_of(lambda: robotcal.identify(model, data, names), args.repeat)
    t_rc_asked, _ = best_of(lambda: robotcal.identify(model, data, ORIGIN_SET), args.repeat)
    x_rc = np.array(res.identified)
    if list(res.names) != names:
        raise SystemExit(f"robotcal changed the base set when given it: {res.names}")
    gap_asked = max(abs(rc_full[n] - v) for n, v in zip(names, x_rc))
    print(
        f"robotcal: base set of {len(names)} of 36 ({len(asked.unidentifiable)} held); given that set, "
        f"{res.iterations} Gauss-Newton iterations ({res.status}), RMS {rms(res.residuals):.3e} m; "
        f"asked for the 36, same values to {gap_asked:.1e}"
    )
    pp = PinocchioProblem(urdf, model.joint_names, names, q, meas)
    if not noise:
        print(
            f"check: Pinocchio with the as-built corrections reproduces robotcal's truth to "
            f"{check_same_kinematics(pp, errors, truth_pos):.1e} m; analytic Jacobian matches central "
            f"differences to {check_jacobian(pp, x_rc):.1e} (relative)"
        )
    rows, ratios = [], {}
    for method in ("trf", "lm"):
        for analytic in (False, True):
            t, out = best_of(lambda m=method, a=analytic: fit_scipy(pp, m, a), args.repeat)
            x, r, nfev, njev, calls, status = out
            dx = float(np.abs(x - x_rc).max())
            short = f"{method} {'analytic' if analytic else '2-point'}"
            if not noise and dx > 1e-8:
                raise SystemExit(f"{short}: parameters differ from robotcal's by {dx:.3g}")
            if abs(r - rms(res.residuals)) > 1e-9:
                raise SystemExit(f"{short}: RMS {r:.6g} m, robotcal's {rms(res.residuals):.6g} m")
            evals = f"nfev {nfev}, njev {njev if njev is not None else '-'}, {calls} residual loops, status {status}"
            rows.append((f"Pinocchio + scipy {short}", t, dx, r, evals))
            ratios[short] = t / t_rc
    rows.insert(0, ("robotcal, base set given", t_rc, 0.0, rms(res.residuals), f"{res.iterations} iterations"))
    rows.insert(1, ("robotcal, the 36 asked for", t_rc_asked, gap_asked, rms(asked.residuals), "base set found"))
    print(f"{'':34s} {'best time':>10s} {'/ robotcal':>10s} {'max |dx|':>9s} {'RMS (m)':>10s}  evaluations")
    for label, t, dx, r, evals in rows:
        print(f"{label:34s} {t * 1e3:8.1f}ms {t / t_rc:10.2f} {dx:9.1e} {r:10.3e}  {evals}")
    if not noise:
        times = per_evaluation(model, pp, q, names, args.repeat)
        print("one residual + Jacobian evaluation, nominal parameters:")
        for label, t in times.items():
            print(f"  {label}: {t * 1e3:.2f} ms" if t > 1e-4 else f"  {label}: {t * 1e6:.2f} us")
    return ratios


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", default="50,100,200", help="comma-separated pose counts (default 50,100,200)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    print(
        f"robotcal {robotcal.__version__} against Pinocchio {pin.__version__} + scipy; OPENBLAS_NUM_THREADS={threads}"
    )
    summary = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(v) for v in args.poses.split(",")):
            problem = build_problem(n, Path(tmp))
            for noise in (0.0, 5e-5):
                summary[n, noise] = run(noise, args, *problem)
    labels = next(iter(summary.values()))
    print("\nPinocchio + scipy time / robotcal time (base set given; > 1: robotcal is faster):")
    print(f"{'poses, data':22s}" + "".join(f"{lab:>22s}" for lab in labels))
    for (n, noise), ratios in summary.items():
        print(
            f"{f'{n}, ' + ('noise-free' if not noise else '0.05 mm'):22s}"
            + "".join(f"{r:22.2f}" for r in ratios.values())
        )
    print("\n".join(NOTES))


if __name__ == "__main__":
    main()
