"""Several markers on the tool: kinematics, files and calibration."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import perturbed, random_model
from robotcal import Measurements, forward_kinematics, load_builtin, load_model, save_model
from robotcal.core import DataError
from robotcal.design import candidate_poses
from robotcal.io import read_csv, read_native, write_native
from robotcal.kinematics import compile_chain, marker_jacobian, marker_points
from robotcal.params import ParameterSpace
from robotcal.workflow import calibrate

OFFSETS = ((0.08, 0.0, 0.02), (-0.03, 0.07, 0.05))


def test_marker_jacobian_matches_central_differences():
    rng = np.random.default_rng(1)
    model = replace(random_model(rng, 5, "mdh"), markers=OFFSETS)
    # the markers' offsets are set-up parameters: in the calibration space, not in the robot's vector
    space = ParameterSpace.from_model(model)
    assert model.n_markers == 3 and "marker3_z" in space.names and "marker3_z" not in model.parameter_names
    assert [b.name for b in space.blocks] == ["robot", "frame", "markers"]
    chain = compile_chain(model, space)
    q = rng.uniform(-2, 2, (30, 5))
    k = rng.integers(0, 3, 30)
    phi = space.nominal + rng.normal(0, 0.02, len(space))
    pts, J = marker_jacobian(chain, q, k, phi)
    np.testing.assert_allclose(pts, marker_points(chain, q, k, phi), atol=1e-15)
    h = 1e-6
    for c in range(len(phi)):
        e = np.zeros_like(phi)
        e[c] = h
        fd = (marker_points(chain, q, k, phi + e) - marker_points(chain, q, k, phi - e)) / (2 * h)
        err = np.linalg.norm(J[:, :, c] - fd, axis=1) / np.maximum(np.linalg.norm(fd, axis=1), 1e-3)
        assert err.max() < 1e-6, space.names[c]
    # marker 1 is the tool frame's origin
    np.testing.assert_allclose(
        marker_points(model, q, np.zeros(30, int)), forward_kinematics(model, q)[:, :3, 3], atol=1e-15
    )
    # the robot's own chain holds the markers at their nominal points
    P = len(model.parameter_names)
    np.testing.assert_allclose(
        marker_points(model, q, k, phi[:P]),
        marker_points(chain, q, k, np.r_[phi[:P], np.zeros(len(space) - P)]),
        atol=1e-15,
    )
    # the offsets (and the device frame) fold into the model by name and survive YAML
    moved = model.with_parameters(dict(zip(space.names, phi)))
    np.testing.assert_allclose(marker_points(moved, q, k), pts, atol=1e-14)


def _three_marker_csv(path, truth, q, missing):
    pts = [marker_points(truth, q, np.full(len(q), m)) for m in range(3)]
    header = list(truth.joint_names) + [f"{a}{m}" for m in (1, 2, 3) for a in "xyz"]
    rows = []
    for i, qk in enumerate(q):
        cells = [f"{v:.17g}" for v in qk]
        for m in range(3):
            cells += ["", "", ""] if (i, m) in missing else [f"{v:.17g}" for v in pts[m][i]]
        rows.append(",".join(cells))
    path.write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")


def test_several_markers_calibrate_to_the_truth(tmp_path):
    model = load_builtin("kuka-iiwa14")
    truth = replace(perturbed(model, np.random.default_rng(2)), markers=OFFSETS)
    tool = np.array(truth.tool)
    tool[:3, 3] += [0.0, 0.03, 0.06]  # the first marker is not on the flange centre either
    truth = replace(truth, tool=tool)
    q = candidate_poses(model, 50, seed=3)
    missing = {(4, 1), (9, 2), (9, 0), (20, 1)}
    _three_marker_csv(tmp_path / "m.csv", truth, q, missing)
    data, report = read_csv(tmp_path / "m.csv", model)
    assert len(data) == 3 * 50 - 4 and data.n_markers == 3 and report.used == 50
    assert sorted((m["row"], m["marker"]) for m in report.missing_markers) == [(6, 2), (11, 1), (11, 3), (22, 2)]
    c = calibrate(model, data, "all", holdout=0.2, seed=0)  # the model knows no markers: registration places them
    assert c.result.converged and c.model.n_markers == 3
    assert c.holdout.comparison.after.max < 1e-6 and c.holdout.poses == 10
    held = candidate_poses(model, 100, seed=4)
    for m in range(3):
        ks = np.full(100, m)
        assert np.abs(marker_points(c.calibrated, held, ks) - marker_points(truth, held, ks)).max() < 1e-9
    save_model(c.calibrated, tmp_path / "cal.yaml")
    back = load_model(tmp_path / "cal.yaml")
    assert back.n_markers == 3
    np.testing.assert_allclose(
        marker_points(back, held, np.full(100, 2)), marker_points(truth, held, np.full(100, 2)), atol=1e-9
    )
    write_native(tmp_path / "m.npz", data, model)
    again, _ = read_native(tmp_path / "m.npz", model)
    np.testing.assert_array_equal(again.marker, data.marker)


def test_marker_rows_stay_together_in_the_split(tmp_path):
    model = load_builtin("kuka-iiwa14")
    truth = replace(model, markers=OFFSETS)
    q = candidate_poses(model, 40, seed=5)
    _three_marker_csv(tmp_path / "m.csv", truth, q, set())
    data, _ = read_csv(tmp_path / "m.csv", model)
    c = calibrate(model, data, "dh,base,tool,markers", holdout=0.25, seed=1)
    held = {tuple(data.q[i]) for i in c.poses.held_out}
    used = {tuple(data.q[i]) for i in c.poses.used}
    assert not held & used and len(held) == 10


def test_half_a_marker_is_an_error(tmp_path):
    model = load_builtin("kuka-iiwa14")
    truth = replace(model, markers=OFFSETS)
    q = candidate_poses(model, 6, seed=6)
    _three_marker_csv(tmp_path / "m.csv", truth, q, set())
    lines = (tmp_path / "m.csv").read_text().splitlines()
    cells = lines[3].split(",")
    cells[-2] = ""
    lines[3] = ",".join(cells)
    (tmp_path / "m.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(
        DataError, match=r"m\.csv: row 4: column 'y3' is empty but the marker's other coordinates are not"
    ):
        read_csv(tmp_path / "m.csv", model)
    with pytest.raises(DataError, match="orientation data with several markers"):
        from robotcal import identify

        d = Measurements(
            q[:3].repeat(2, 0), np.zeros((6, 3)), orientation=np.tile(np.eye(3), (6, 1, 1)), marker=np.array([0, 1] * 3)
        )
        identify(truth, d, "d*", use_orientation=True)
