"""Per-pose covariates (a temperature, a time) and the drift family: link lengths linear in them.

The covariates travel with the poses (subset, concatenation, hold-out, CSV and native files) to the
kinematics, where only the families that ask for them see them; the drift family makes a length
``nominal + rate * (covariate - reference)``, differentiated exactly and identified with the geometry.
"""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import Measurements, forward_kinematics, identify, load_builtin, load_model, save_model
from robotcal.core import DataError, ModelError
from robotcal.identification import PointModel
from robotcal.io import read_csv, read_native, write_csv, write_native
from robotcal.kinematics import joint_jacobian, marker_points, parameter_jacobian
from robotcal.model import Drift

ARM = load_builtin("paper-arm")
RATE = 5e-6  # m/K: 50 um per 10 K


def _poses(n, seed):
    return np.random.default_rng(seed).uniform(-2.0, 2.0, (n, ARM.n_joints))


def _temperatures(n, seed):
    return 293.15 + np.random.default_rng(seed).uniform(-5.0, 15.0, n)  # K


def _grown(model, name, q, T, rate):
    """The tool points of ``model`` with length ``name`` grown by ``rate * (T - 20 degC)``, pose by pose."""
    i = model.parameter_index(name)
    out = []
    for qk, Tk in zip(q, T):
        phi = model.parameters.copy()
        phi[i] += rate * (Tk - 293.15)
        out.append(forward_kinematics(model, qk, phi)[:3, 3])
    return np.array(out)


def test_families_without_covariates_give_the_same_bytes_with_or_without_them():
    q, T = _poses(30, 1), _temperatures(30, 2)
    cov = {"temperature": T, "time": np.arange(30.0)}
    for a, b in (
        (forward_kinematics(ARM, q), forward_kinematics(ARM, q, covariates=cov)),
        (parameter_jacobian(ARM, q)[1], parameter_jacobian(ARM, q, covariates=cov)[1]),
        (joint_jacobian(ARM, q)[1], joint_jacobian(ARM, q, covariates=cov)[1]),
    ):
        assert a.tobytes() == b.tobytes()
    # a model with the family, at its reference temperature everywhere, is the nominal model (to rounding:
    # a chain with per-pose shifts takes the motion-by-motion walk, a plain one the segments)
    model = ARM.with_family(Drift(lengths=("d3",), values={"d3_rate": RATE}))
    at_ref = forward_kinematics(model, q, covariates={"temperature": np.full(30, 293.15)})
    np.testing.assert_allclose(at_ref, forward_kinematics(ARM, q), rtol=0, atol=1e-15)


def test_the_drift_family_grows_its_lengths_with_the_temperature():
    q, T = _poses(12, 3), _temperatures(12, 4)
    model = ARM.with_family(Drift(lengths=("d3", "a2"), values={"d3_rate": RATE, "a2_rate": -2e-6}))
    assert model.parameter_names[-2:] == ("d3_rate", "a2_rate")
    assert model.parameter_units[-2:] == ("m/K", "m/K")
    got = forward_kinematics(model, q, covariates={"temperature": T})[:, :3, 3]
    i, j = ARM.parameter_index("d3"), ARM.parameter_index("a2")
    want = []
    for qk, Tk in zip(q, T):
        phi = ARM.parameters.copy()
        phi[i] += RATE * (Tk - 293.15)
        phi[j] += -2e-6 * (Tk - 293.15)
        want.append(forward_kinematics(ARM, qk, phi)[:3, 3])
    np.testing.assert_allclose(got, np.array(want), rtol=0, atol=1e-15)
    assert np.abs(got - forward_kinematics(ARM, q)[:, :3, 3]).max() > 2e-5  # it moved the tool


def test_the_rates_columns_against_finite_differences():
    model = ARM.with_family(Drift(lengths=("d3", "a4"), values={"d3_rate": RATE, "a4_rate": 3e-6}))
    q, T = _poses(25, 5), _temperatures(25, 6)
    cov = {"temperature": T}
    phi = model.parameters + np.random.default_rng(7).normal(0, 1e-4, len(model.parameters))
    Tf, J = parameter_jacobian(model, q, phi, covariates=cov)
    for name, h in (("d3_rate", 1e-7), ("a4_rate", 1e-7), ("d3", 1e-6), ("a4", 1e-6)):
        c = model.parameter_index(name)
        d = np.zeros(len(phi))
        d[c] = h
        Tp = forward_kinematics(model, q, phi + d, covariates=cov)
        Tm = forward_kinematics(model, q, phi - d, covariates=cov)
        dp = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:, :3, c], dp, rtol=0, atol=1e-6 * np.abs(dp).max())
        np.testing.assert_allclose(J[:, 3:, c], 0.0, atol=1e-12)  # a length turns nothing
        assert np.abs(dp).max() > 0.1
    # the rate's column is the length's times (T - T_ref)
    np.testing.assert_allclose(
        J[:, :, model.parameter_index("d3_rate")], J[:, :, model.parameter_index("d3")] * (T - 293.15)[:, None]
    )


def test_identify_recovers_the_rate_noise_free_with_a_checked_jacobian():
    truth = ARM.with_family(Drift(lengths=("d3",), values={"d3_rate": RATE}))
    q, T = _poses(60, 8), _temperatures(60, 9)
    data = Measurements(
        q, forward_kinematics(truth, q, covariates={"temperature": T})[:, :3, 3], covariates={"temperature": T}
    )
    res = identify(ARM.with_family(Drift(lengths=("d3",))), data, ["d*", "drift"], check_jacobian=True)
    assert res.converged and res.jacobian_check["relative_error"] < 1e-5
    got = res.identified[res.names.index("d3_rate")]
    assert abs(got - RATE) < 0.02 * RATE, got
    assert abs(got - RATE) < 1e-9 * RATE + 1e-15


def test_a_family_asking_for_a_covariate_the_data_lack():
    model = ARM.with_family(Drift(lengths=("d3",)))
    q = _poses(20, 10)
    data = Measurements(q, forward_kinematics(ARM, q)[:, :3, 3], time=np.arange(20.0))
    with pytest.raises(
        DataError,
        match=r"family 'drift' of model 'paper-arm' needs the per-pose covariate "
        r"'temperature', which the data lack \(their covariates: time\)",
    ):
        identify(model, data, "drift")
    with pytest.raises(DataError, match=r"non-finite value in row 3"):
        T = _temperatures(20, 1)
        T[3] = np.nan
        forward_kinematics(model, q, covariates={"temperature": T})


def test_data_without_covariates_are_refused_by_a_model_that_needs_one():
    from robotcal.measure import DistanceData

    model = ARM.with_family(Drift(lengths=("d3",)))
    q = _poses(12, 16)
    p = forward_kinematics(ARM, q)[:, :3, 3]
    pairs = np.array([[2 * k, 2 * k + 1] for k in range(6)])
    bars = DistanceData(q, pairs, np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1))
    with pytest.raises(DataError, match=r"needs the per-pose covariate 'temperature', which the data lack"):
        identify(model, bars, "drift")


def test_bad_drift_settings_name_the_parameter():
    with pytest.raises(ModelError, match=r"drift: 'theta2' is not a length \(its unit is rad\)"):
        ARM.with_family(Drift(lengths=("theta2",)))
    with pytest.raises(ModelError, match=r"drift: 'd9' is not a parameter of the model"):
        ARM.with_family(Drift(lengths=("d9",)))
    with pytest.raises(ModelError, match=r"covariate 'pressure' is not one of temperature, time"):
        Drift(lengths=("d3",), covariate="pressure")


def test_the_robot_file_carries_the_family_and_its_settings(tmp_path):
    model = ARM.with_family(Drift(lengths=("d3", "a2"), covariate="time", values={"d3_rate": 2e-9, "a2_rate": 1e-9}))
    assert model.parameter_units[-2:] == ("m/s", "m/s")
    save_model(model, tmp_path / "arm.yaml")
    back = load_model(tmp_path / "arm.yaml")
    f = back.family("drift")
    assert (f.lengths, f.covariate, f.reference, f.values) == (("d3", "a2"), "time", 0.0, model.family("drift").values)
    q, t = _poses(10, 11), np.linspace(0, 7200, 10)
    a = forward_kinematics(back, q, covariates={"time": t})
    assert a.tobytes() == forward_kinematics(model, q, covariates={"time": t}).tobytes()
    text = (tmp_path / "arm.yaml").read_text(encoding="utf-8").replace("reference: 0.0", "reference: 1 h")
    (tmp_path / "h.yaml").write_text(text, encoding="utf-8")
    assert load_model(tmp_path / "h.yaml").family("drift").reference == 3600.0
    (tmp_path / "bad.yaml").write_text(text.replace("1 h", "1 parsec"), encoding="utf-8")
    with pytest.raises(ModelError, match=r"bad\.yaml: families\[1\]: covariate 'time': unknown unit 'parsec'"):
        load_model(tmp_path / "bad.yaml")


def test_measurements_keep_their_covariates_aligned(tmp_path):
    q, T = _poses(10, 12), _temperatures(10, 13)
    data = Measurements(q, forward_kinematics(ARM, q)[:, :3, 3], covariates={"temperature": T, "time": np.arange(10.0)})
    assert data.time is not None and set(data.covariates) == {"temperature"}  # time is the time field
    sub = data.subset([7, 2, 5])
    np.testing.assert_array_equal(sub.covariates["temperature"], T[[7, 2, 5]])
    both = Measurements.concatenate([data.subset([0, 1]), data.subset([9])])
    np.testing.assert_array_equal(both.covariate_values["temperature"], T[[0, 1, 9]])
    np.testing.assert_array_equal(both.time, [0.0, 1.0, 9.0])
    with pytest.raises(DataError, match=r"part 1 has covariates \[\], part 0 has \['temperature'\]"):
        Measurements.concatenate([data, Measurements(q, data.position, time=np.arange(10.0))])
    held = PointModel(data).holdout_rows(np.random.default_rng(0), 0.3)
    np.testing.assert_array_equal(PointModel(data).subset(held).data.covariates["temperature"], T[held])
    with pytest.raises(DataError, match=r"covariate 'temperature' has shape \(9,\), expected \(10,\)"):
        Measurements(q, data.position, covariates={"temperature": T[:9]})
    # native file, and CSV in degrees Celsius: the same kelvins back
    write_native(tmp_path / "m.npz", data, ARM)
    back, _ = read_native(tmp_path / "m.npz", ARM)
    assert back.covariate_values.keys() == data.covariate_values.keys()
    np.testing.assert_array_equal(back.covariates["temperature"], T)
    write_csv(tmp_path / "m.csv", data, ARM)
    lines = (tmp_path / "m.csv").read_text().splitlines()
    assert lines[0] == "# units: length=m angle=rad temperature=K time=s" and lines[1].endswith(",time,temperature")
    back, report = read_csv(tmp_path / "m.csv", ARM)
    np.testing.assert_array_equal(back.covariates["temperature"], T)
    assert report.columns["covariates"] == ["time", "temperature"]
    _celsius_file(tmp_path / "c.csv", data)
    back, report = read_csv(tmp_path / "c.csv", ARM)
    np.testing.assert_allclose(back.covariates["temperature"], T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.time, np.arange(10.0) * 60.0)
    assert report.units["temperature"] == "degC" and report.units["time"] == "min"


def _celsius_file(path, data, gap=None):
    """``data`` as CSV with the temperature in degC and the time in min (a gap at row index ``gap``)."""
    header = [*ARM.joint_names, "x", "y", "z", "temperature", "time"]
    rows = []
    for k, (qk, pk) in enumerate(zip(data.q, data.position)):
        temp = "" if k == gap else f"{data.covariates['temperature'][k] - 273.15:.12f}"
        rows.append(",".join([*(f"{v:.17g}" for v in qk), *(f"{v:.17g}" for v in pk), temp, f"{data.time[k]:g}"]))
    text = "# units: length=m angle=rad temperature=degC time=min\n" + ",".join(header) + "\n" + "\n".join(rows)
    path.write_text(text + "\n", encoding="utf-8")


def test_a_temperature_column_with_gaps_names_the_file_row_and_column(tmp_path):
    q, T = _poses(8, 14), _temperatures(8, 15)
    data = Measurements(q, forward_kinematics(ARM, q)[:, :3, 3], covariates={"temperature": T}, time=np.arange(8.0))
    _celsius_file(tmp_path / "gap.csv", data, gap=4)
    with pytest.raises(
        DataError,
        match=r"gap\.csv: row 7: column 'temperature' is empty: every pose needs its "
        r"temperature \(a gap in the covariate\)",
    ):
        read_csv(tmp_path / "gap.csv", ARM)
    text = (tmp_path / "gap.csv").read_text().replace(",,", ",nan,")
    (tmp_path / "nan.csv").write_text(text)
    with pytest.raises(DataError, match=r"nan\.csv: row 7: column 'temperature': 'nan' is not finite"):
        read_csv(tmp_path / "nan.csv", ARM)
    (tmp_path / "k.csv").write_text(text.replace("nan", "21.5").replace(" temperature=degC", ""))
    with pytest.raises(
        DataError,
        match=r"k\.csv: column 'temperature' holds .*, read in K \(the default\): "
        r"declare the unit with a line '# units: temperature=degC'",
    ):
        read_csv(tmp_path / "k.csv", ARM)
    # the markers' reader keeps the covariates with their poses
    assert marker_points(ARM, q).shape == (8, 3)


# --------------------------------------------------------------------------- the simulated thermal growth


def _grown_study(n=60, seed=3):
    from robotcal.simulation import DriftPlan, PointPlan, study

    plan = DriftPlan(rates={"d3": RATE})  # 50 um per 10 K, over a warm-up from 20 to 30 degC
    return study(ARM, points=PointPlan(random=n), errors=(1e-3, 1e-3), seed=seed, date="2026-01-01", drift=plan)


@pytest.mark.slow
def test_the_simulated_arm_grows_and_its_rate_is_recovered_noise_free():
    s = _grown_study()
    data = s.data
    T = data.covariates["temperature"]
    assert T[0] == 293.15 and T[-1] == pytest.approx(303.15) and np.all(np.diff(T) > 0)
    assert "d3_rate" not in str(data.meta)  # the rate is truth: in the truth file, not the measurements
    assert s.truth.family("drift").value("d3_rate") == RATE
    # the points are the truth's at each pose's temperature, at the simulator's joint state
    np.testing.assert_allclose(data.position, _grown(s.truth, "d3", data.q, T, RATE), rtol=0, atol=1e-9)
    model = ARM.with_family(Drift(lengths=("d3",)))
    res = identify(model, data, ["all", "drift"], check_jacobian=True)
    got = res.identified[res.names.index("d3_rate")]
    assert res.converged and abs(got - RATE) < 0.02 * RATE, got
    assert res.rms_residual < 1e-9
    plain = identify(ARM, data, "all")  # the geometry alone cannot absorb the growth
    assert plain.rms_residual > 1e-6
    # calibrate: the held-out poses and the fit residuals are evaluated at their own temperatures
    from robotcal import calibrate

    c = calibrate(model, data, ["all", "drift"], holdout=0.25, seed=0)
    assert abs(c.calibrated.family("drift").value("d3_rate") - RATE) < 0.02 * RATE
    assert c.holdout.comparison.after.rms < 1e-6 < c.holdout.comparison.before.rms  # mm
    assert c.fit_residuals["after_mm"]["rms"] < 1e-6
    grown_only = calibrate(ARM, data, "all", holdout=0.25, seed=0)
    assert grown_only.holdout.comparison.after.rms > 5e-3  # mm: the geometry alone leaves the growth


@pytest.mark.slow
def test_with_noise_the_rate_is_reported_with_a_std_that_covers_the_truth():
    from robotcal import calibrate

    base = _grown_study(n=80, seed=4).data
    model = ARM.with_family(Drift(lengths=("d3",)))
    z = []
    for k in range(12):
        res = identify(model, base.with_noise(2e-5, seed=100 + k), ["all", "drift"])
        i = res.names.index("d3_rate")
        z.append((res.identified[i] - RATE) / np.sqrt(res.covariance[i, i]))
    z = np.array(z)
    assert np.sum(np.abs(z) < 1.96) >= 9, z  # 95 % intervals: at most 3 misses in 12 (p < 0.003 if honest)
    assert abs(np.mean(z)) < 1.5 and 0.4 < np.std(z) < 1.8, z
    c = calibrate(model, base.with_noise(2e-5, seed=1), ["all", "drift"], holdout=0.25, seed=0)
    got = c.calibrated.family("drift").value("d3_rate")
    i = c.result.names.index("d3_rate")
    std = np.sqrt(c.result.covariance[i, i])
    assert got == c.result.identified[i] and abs(got - RATE) < 4 * std and std < 0.25 * RATE, (got, std)
    assert c.holdout.comparison.after.rms < 0.1 * c.holdout.comparison.before.rms


@pytest.mark.study
def test_the_rates_standard_errors_cover_the_truth_in_the_guides_set_up():
    """60 seeded fits of the UR5e's a2_rate (5 um/K over a 20-30 degC warm-up) in the guide's set-up: 40 random
    poses simulated in MuJoCo, 1 mm / 1 mrad as-built errors, a device 3 m away, a 0.1 m marker, 0.05 mm noise,
    calibrate (a quarter held out, the estimated prior) with --params all,drift. Their 95 % intervals cover the
    truth within binomial noise (bench/drift_coverage.py: 91-97 % over 100-fit runs of several arms)."""
    from robotcal.simulation import DriftPlan, Noise, PointPlan, study
    from robotcal.workflow import calibrate

    ur5e = load_builtin("ur5e")
    model = ur5e.with_family(Drift(lengths=("a2",)))
    z = []
    for seed in range(60):
        s = study(ur5e, points=PointPlan(random=40, device_frame=(3.0, 0.0, 1.0, 0.0, 0.0, np.pi)), seed=seed,
                  errors=(1e-3, 1e-3), noise=Noise(position=5e-5), marker=(0.0, 0.0, 0.1), date="2026-01-01",
                  drift=DriftPlan(rates={"a2": 5e-6}))  # fmt: skip
        r = calibrate(model, s.data, ["all", "drift"], seed=seed).result
        i = r.names.index("a2_rate")
        z.append((r.identified[i] - 5e-6) / r.std[i])
    z = np.array(z)
    assert np.sum(np.abs(z) > 1.96) <= 9, z  # at most 9 misses in 60 (more: p < 0.001 if the intervals are honest)
    assert abs(np.mean(z)) < 0.4 and 0.75 < np.std(z, ddof=1) < 1.35, z


# --------------------------------------------------------------------------- the command line


def _cli(capsys, *argv):
    from robotcal.apps.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_simulate_identify_and_report_a_drift_from_a_temperature_column(tmp_path, capsys):
    import json

    m, truth, res = tmp_path / "m.csv", tmp_path / "truth.yaml", tmp_path / "res"
    sim = ("simulate", "--model", "paper-arm", "--random", "60", "--errors", "1,1", "--noise-mm", "0.01")
    code, _, err = _cli(capsys, *sim, "--drift", "d3=5um/K", "--seed", "3", "--out", m, "--truth", truth, "--quiet")
    assert code == 0, err
    lines = m.read_text().splitlines()
    assert lines[0] == "# units: length=m angle=rad temperature=K" and lines[1].endswith(",z,temperature")
    assert "d3_rate" not in m.read_text() and "d3_rate: 4.9999" in truth.read_text()
    fit = ("identify", "--model", "paper-arm", "--data", m, "--params", "all,drift", "--out")
    code, out, err = _cli(capsys, *fit, res, "--drift", "d3", "--json")
    assert code == 0, err
    result = json.loads((res / "result.json").read_text())
    (p,) = [p for p in result["parameters"] if p["name"] == "d3_rate"]
    assert p["unit"] == "m/K" and 0 < p["std"] < 1e-6 and abs(p["identified"] - RATE) < 4 * p["std"], p
    assert "length per temperature" in result["prior"]["summary"]
    assert result["model_families"] == [
        {"family": "drift", "covariate": "temperature", "reference": 293.15, "lengths": ["d3"], "values": {}}
    ]
    assert "d3_rate" in (res / "calibrated.yaml").read_text()
    code, _, err = _cli(capsys, "report", res, "--quiet")
    page = (res / "report.html").read_text(encoding="utf-8")
    assert code == 0 and "d3_rate" in page and "um/K" in page, err
    assert "Family drift: covariate temperature, reference 293.15, lengths [&#x27;d3&#x27;]" in page
    # a gap in the temperature column, and data without one: exit 2, one line naming what is wrong
    rows = m.read_text().splitlines()
    rows[7] = rows[7][: rows[7].rindex(",") + 1]
    (tmp_path / "gap.csv").write_text("\n".join(rows) + "\n")
    code, _, err = _cli(capsys, *fit, tmp_path / "r2", "--drift", "d3", "--data", tmp_path / "gap.csv")
    assert code == 2 and "gap.csv: row 8: column 'temperature' is empty" in err and "Traceback" not in err, err
    plain = "\n".join(r[: r.rindex(",")] for r in rows[1:]).replace(",z,temperature", ",z")
    (tmp_path / "plain.csv").write_text(plain.replace(",z\n", ",z\n", 1) + "\n")
    code, _, err = _cli(capsys, *fit, tmp_path / "r3", "--drift", "d3", "--data", tmp_path / "plain.csv")
    assert code == 2 and "family 'drift' of model 'paper-arm' needs the per-pose covariate 'temperature'" in err, err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--drift", "d3=5"), "--drift item 'd3=5' is not LENGTH=RATE"),
        (("--drift", "d3=5um/K,a2=1um/h"), "the rates must all be per kelvin or all per unit of time"),
        (("--drift-range", "20,30"), "--drift-range is the range of --drift's covariate"),
        (("--drift", "theta2=5um/K"), "drift: 'theta2' is not a length"),
        (
            ("--drift", "d3=5um/K", "--kind", "point,plane"),
            "--drift grows the arm for the tool points only, not for the plane that --kind lists",
        ),
    ],
)
def test_bad_drift_options_exit_2(tmp_path, capsys, args, message):
    code, _, err = _cli(capsys, "simulate", "--model", "paper-arm", "--random", "5", "--out", tmp_path / "m.csv", *args)
    assert code == 2 and message in err and "Traceback" not in err, err
