"""The measurement set-up's device frame and markers: blocks of the ParameterSpace, not of the RobotModel."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import robotcal
from conftest import perturbed_values, random_model
from robotcal import Measurements, identify, load_builtin
from robotcal.core import ParameterError
from robotcal.io import load_as_built, load_model
from robotcal.kinematics import compile_chain, forward_kinematics, marker_points
from robotcal.params import FRAME_BLOCK, MARKERS_BLOCK, ROBOT_BLOCK, ParameterSpace, select_names

MARKERS = ((0.08, 0.0, 0.02), (-0.03, 0.07, 0.05))
FRAME = ("base_x", "base_y", "base_z", "base_rx", "base_ry", "base_rz")


@pytest.fixture()
def tracked():
    """A 6-joint arm with two further markers on its tool."""
    return replace(random_model(np.random.default_rng(4), 6, "mdh"), markers=MARKERS)


def test_the_robot_vector_holds_no_set_up_and_the_space_holds_it(tracked):
    for model in (tracked, load_builtin("ur5e")):
        assert not [n for n in model.parameter_names if n.startswith(("base_", "marker"))]
        assert model.setup_names[:6] == FRAME and len(model.setup_names) == 6 + 3 * (model.n_markers - 1)
        space = ParameterSpace.from_model(model)
        P = len(model.parameter_names)
        assert space.names == model.parameter_names + model.setup_names
        assert space.slice(FRAME_BLOCK) == slice(P, P + 6) and np.all(space.nominal[P:] == 0.0)
        assert space.units[P : P + 6] == ("m",) * 3 + ("rad",) * 3
        assert [b.name for b in space.blocks] == [ROBOT_BLOCK, FRAME_BLOCK] + ([MARKERS_BLOCK] * (model.n_markers > 1))
        assert not space.always_fitted  # the frame and the markers are fitted when asked
    # the groups still name them
    assert select_names(tracked, "base") == list(FRAME)
    assert select_names(tracked, "markers") == [f"marker{k}_{a}" for k in (2, 3) for a in "xyz"]
    with pytest.raises(ParameterError, match=r"'base_x' is a parameter of the measurement set-up .*block 'frame'"):
        tracked.parameter_index("base_x")
    with pytest.raises(ParameterError, match=r"'marker3_y' is a parameter of the measurement set-up .*'markers'"):
        tracked.parameter_index("marker3_y")


def test_with_parameters_takes_the_robots_the_spaces_or_names(tracked):
    space = ParameterSpace.from_model(tracked)
    rng = np.random.default_rng(1)
    phi = space.nominal + rng.normal(0, 1e-2, len(space))
    by_vector, by_name = tracked.with_parameters(phi), tracked.with_parameters(dict(zip(space.names, phi)))
    q = rng.uniform(-1, 1, (20, 6))
    k = rng.integers(0, 3, 20)
    expected = marker_points(compile_chain(tracked, space), q, k, phi)
    for moved in (by_vector, by_name):
        np.testing.assert_allclose(marker_points(moved, q, k), expected, atol=1e-14)
        np.testing.assert_array_equal(moved.parameters[-6:], 0.0)  # every correction folded
    P = len(tracked.parameter_names)
    with pytest.raises(ParameterError, match=rf"expected \({P},\) \(the robot's\) or \({len(space)},\)"):
        tracked.with_parameters(phi[:-1])
    with pytest.raises(ParameterError, match="non-finite parameter values: base_ry"):
        tracked.with_parameters({"base_ry": np.nan})


def test_setup_values_read_back_what_with_parameters_folds(tracked):
    values = perturbed_values(tracked, np.random.default_rng(2), 0.05, 0.05)  # the robot's and the set-up's
    truth = tracked.with_parameters(values)
    back = truth.setup_values(tracked)
    assert list(back) == list(tracked.setup_names)
    np.testing.assert_allclose([back[n] for n in back], [values[n] for n in back], atol=1e-14)
    with pytest.raises(robotcal.core.ModelError, match="markers"):
        truth.setup_values(replace(tracked, markers=()))


@pytest.mark.slow
def test_identify_fits_the_device_frame_and_the_markers_of_the_space(tracked):
    """A tracker 1.2 m away sees three markers: its frame and the offsets are found exactly, as asked."""
    setup = {"base_x": 1.2, "base_y": -0.4, "base_z": 0.1, "base_rx": 0.02, "base_ry": -0.03, "base_rz": 0.3}
    truth = tracked.with_parameters(setup | {"tool_x": 0.002, "marker2_x": 0.004, "marker3_z": -0.003})
    q = np.random.default_rng(5).uniform(-2, 2, (60, 6))
    k = np.tile([0, 1, 2], 20)
    data = Measurements(q, marker_points(truth, q, k), marker=k)
    res = identify(tracked, data, "base,tool,markers")
    assert res.converged and not res.unidentifiable and res.parameters.shape == (len(tracked.parameter_names),)
    assert set(res.setup) == set(tracked.setup_names) and res.nuisance == {}  # no plane, no bar
    true = truth.setup_values(tracked)
    assert max(abs(res.setup[n] - true[n]) for n in tracked.setup_names) < 1e-9
    assert abs(res.parameters[tracked.parameter_index("tool_x")] - 0.002) < 1e-9
    fitted = res.calibrated_model(tracked)  # the frame folded into its base, the offsets into its markers
    np.testing.assert_allclose(fitted.base, truth.base, atol=1e-9)
    np.testing.assert_allclose(fitted.markers, truth.markers, atol=1e-9)
    # the robot's own vector alone predicts in the nominal frame, a metre off
    own = forward_kinematics(tracked, q, res.parameters)[k == 0, :3, 3]
    assert np.linalg.norm(own - data.position[k == 0], axis=1).mean() > 1.0
    # with the arm's errors too, "all" fits every point exactly (what the frame and rows share is held)
    truth = tracked.with_parameters(perturbed_values(tracked, np.random.default_rng(3)) | setup)
    data = Measurements(q, marker_points(truth, q, k), marker=k)
    res = identify(tracked, data, "all", method="lm")
    assert res.converged and {"marker2_x", "marker3_z"} <= set(res.names)
    assert [n for n in res.names if n.startswith("base_")]  # the rest of the frame is held where a row stands for it
    np.testing.assert_allclose(marker_points(res.calibrated_model(tracked), q, k), data.position, atol=1e-9)


def test_an_as_built_file_may_move_the_device_frame(tmp_path):
    p = tmp_path / "arm.yaml"
    p.write_text(
        "name: two\nunits: {length: mm, angle: deg}\njoints:\n"
        "  - {name: j1, theta: 0, d: 300, a: 0, alpha: 0, limits: [-170, 170]}\n"
        "  - {name: j2, theta: 0, d: 0, a: 250, alpha: 90, limits: [-170, 170]}\n"
        "tool: {xyz: [40, 0, 0]}\nas_built: {base_x: 10, base_rz: 90, d1: 300.5}\n"
    )
    model, truth = load_model(p), load_as_built(p)
    np.testing.assert_allclose(truth.base[:3, 3], [0.01, 0, 0], atol=1e-15)
    np.testing.assert_allclose(truth.base[:2, :2], [[0, -1], [1, 0]], atol=1e-15)
    assert truth.setup_values(model)["base_rz"] == pytest.approx(np.pi / 2, abs=1e-15)
    assert truth.parameters[truth.parameter_index("d1")] == pytest.approx(0.3005, abs=1e-15)


def test_registration_keeps_the_markers_no_row_measured(tracked):
    """Data of the tool point alone: the model's other markers stay where they are on the tool."""
    from robotcal.identification import register

    device = tracked.with_parameters({"base_x": 0.8, "base_rz": 0.4})
    q = np.random.default_rng(8).uniform(-2, 2, (30, 6))
    tool = np.array(tracked.tool)
    tool[:3, 3] += tool[:3, :3] @ [0.01, -0.02, 0.03]  # the measured point is off the nominal one (tool frame)
    seen = replace(device, tool=tool)
    reg = register(tracked, Measurements(q, forward_kinematics(seen, q)[:, :3, 3]))
    np.testing.assert_allclose(reg.tool_point, [0.01, -0.02, 0.03], atol=1e-9)
    # the markers keep their place on the tool, expressed from the registered (moved) tool origin
    np.testing.assert_allclose(reg.markers, np.array(MARKERS) - reg.tool_point, atol=1e-12)
    moved = reg.apply(tracked)
    ks = np.full(30, 2)
    np.testing.assert_allclose(
        marker_points(moved, q, ks), marker_points(replace(device, tool=tracked.tool), q, ks), atol=1e-9
    )


@pytest.mark.slow
def test_calibrate_reports_the_device_frame_it_found(tracked, tmp_path):
    from robotcal.core import xyz_rpy_to_matrix
    from robotcal.report import render_report
    from robotcal.workflow import read_bundle, write_bundle

    setup = {"base_x": 1.5, "base_y": 0.2, "base_rx": 0.01, "base_rz": 2.0}
    truth = tracked.with_parameters(setup)
    D = truth.base @ np.linalg.inv(tracked.base)  # the nominal world frame to the device's
    q = np.random.default_rng(9).uniform(-2, 2, (40, 6))
    data = Measurements(q, forward_kinematics(truth, q)[:, :3, 3])
    c = robotcal.calibrate(tracked, data, "base,tool", holdout=0.25, seed=0)
    frame = c.to_dict()["device_frame"]
    assert frame["fitted"] == list(FRAME) and frame["held"] == []
    np.testing.assert_allclose(xyz_rpy_to_matrix(frame["xyz_m"], np.radians(frame["rpy_deg"])), D, atol=1e-9)
    assert c.result.to_dict()["setup"] == c.result.setup
    # with the joint rows too, the frame's directions a row stands for are held, and said so
    d2 = tracked.parameters[tracked.parameter_index("d2")] + 1e-3
    truth = tracked.with_parameters(setup | {"d2": d2})
    data = Measurements(q, forward_kinematics(truth, q)[:, :3, 3])
    c = robotcal.calibrate(tracked, data, "all", holdout=0.25, seed=0)
    frame = c.to_dict()["device_frame"]
    assert frame["held"] and set(frame["fitted"]) | set(frame["held"]) == set(FRAME)
    np.testing.assert_allclose(forward_kinematics(c.calibrated, q), forward_kinematics(truth, q), atol=1e-9)
    write_bundle(c, tmp_path / "res")
    page = render_report(read_bundle(tmp_path / "res"))
    assert "After the fit: base at" in page and f"held at the registration's: {', '.join(frame['held'])}" in page


def test_initial_takes_the_robots_the_calibrations_or_the_whole_vector_and_says_what_is_wrong(tracked):
    from robotcal.core import DataError

    q = np.random.default_rng(10).uniform(-2, 2, (30, 6))
    k = np.tile([0, 1, 2], 10)
    data = Measurements(q, marker_points(tracked, q, k), marker=k)
    space = ParameterSpace.from_model(tracked)
    P, C = len(tracked.parameter_names), len(space)
    plain = identify(tracked, data, "all")
    for start in (tracked.parameters, space.nominal):
        np.testing.assert_array_equal(identify(tracked, data, "all", initial=start).identified, plain.identified)
    with pytest.raises(DataError, match=rf"initial= has shape \(7,\); it must be \({P},\) \(the robot's\) or \({C},\)"):
        identify(tracked, data, "all", initial=np.zeros(7))
    bad = space.nominal
    bad[[1, P + 2]] = np.nan
    with pytest.raises(DataError, match="initial= holds non-finite values for d1, base_z"):
        identify(tracked, data, "all", initial=bad)
    with pytest.raises(DataError, match="initial= must be a vector of numbers, got str 'abc'"):
        identify(tracked, data, "all", initial="abc")


def test_as_built_values_draw_the_robot_and_the_set_up_in_one_order(tracked):
    from robotcal.core import DataError
    from robotcal.simulation import as_built_values, draw_order

    order = draw_order(tracked)
    assert order.index("base_x") < order.index("tool_x") < order.index("marker2_x")  # the order of old
    assert not set(order) & set(tracked.gain_names)
    full = as_built_values(tracked, np.random.default_rng(4), 1e-3, 2e-3)
    some = as_built_values(tracked, np.random.default_rng(4), 1e-3, 2e-3, names=["d2", "base_rz"])
    assert list(full) == order and {n for n in order if some[n] != full[n]} == set(order) - {"d2", "base_rz"}
    with pytest.raises(DataError, match="length= and angle= must be finite and non-negative"):
        as_built_values(tracked, np.random.default_rng(0), -1e-3)
    with pytest.raises(DataError, match="names= holds gain1, zz"):
        as_built_values(tracked, np.random.default_rng(0), names=["zz", "gain1"])
