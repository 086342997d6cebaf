"""Torque logs: simulated in MuJoCo, written and read back as CSV like a real drive's log, filtered and differentiated."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from robotcal.core import DataError, ModelError
from robotcal.design import excitation_limits, random_excitation
from robotcal.io import ServoSettings, build_spec, load_builtin, read_torque_log, write_torque_log
from robotcal.measure import Drive, TorqueLog, differentiate, filter_log
from robotcal.simulation import LogFormat, simulate_torques

VISCOUS, COULOMB = np.array([0.8, 0.8, 0.5, 0.2, 0.2, 0.1]), np.array([0.4, 0.4, 0.3, 0.1, 0.1, 0.05])


@pytest.fixture(scope="module")
def ur5e():
    return load_builtin("ur5e")


@pytest.fixture(scope="module")
def trajectory(ur5e):
    lim = excitation_limits(ur5e, velocity=1.0, acceleration=3.0)
    return random_excitation(lim, base_frequency=0.25, harmonics=4, seed=2, fill=True)


@pytest.fixture(scope="module")
def viscous_log(ur5e, trajectory):
    return simulate_torques(ur5e, trajectory, duration=4.0, viscous=VISCOUS, log=LogFormat(rest=(0.5, 0.5)))


def _rel_rms(a, b):
    """Per joint: RMS of a - b over RMS of b."""
    return np.sqrt(np.mean((a - b) ** 2, axis=0) / np.mean(b**2, axis=0))


def test_recorded_torques_are_the_inverse_dynamics_of_the_recorded_state(ur5e, viscous_log):
    """tau = M qacc + c + g + armature qacc + damping qd, to 1e-9 (MuJoCo's mj_inverse of the state); qacc is
    the change of qvel per step (explicit Euler), to 1e-9 relative."""
    T = viscous_log.truth
    m = build_spec(ur5e, timestep=1e-3, servo=ServoSettings()).compile()
    m.dof_damping[:] = VISCOUS
    d = mujoco.MjData(m)
    tau = np.empty_like(T.tau)
    for k in range(0, len(T), 50):
        d.qpos[:], d.qvel[:], d.qacc[:] = T.q[k], T.qd[k], T.qdd[k]
        mujoco.mj_inverse(m, d)
        tau[k] = d.qfrc_inverse
    rows = slice(0, len(T), 50)
    assert np.max(np.abs(tau[rows] - T.tau[rows])) < 1e-9 * np.max(np.abs(T.tau))
    dqd = np.diff(T.qd, axis=0) / 1e-3
    assert np.max(np.abs(dqd - T.qdd[:-1])) < 1e-9 * np.max(np.abs(T.qdd))


def test_the_arm_rests_then_tracks_its_command(viscous_log, trajectory):
    T = viscous_log.truth
    rest = (T.time < 0.5) | (T.time > 4.5)
    assert np.max(np.abs(T.qd[rest])) < 1e-3
    q_cmd = trajectory(np.clip(T.time - 0.5, 0, 4.0))
    assert np.max(np.abs(T.q - q_cmd)) < 1e-3  # position servos plus inverse-dynamics feed-forward: within 1 mrad


def test_coulomb_friction_opposes_the_motion(ur5e, trajectory, viscous_log):
    s = simulate_torques(
        ur5e, trajectory, duration=4.0, viscous=VISCOUS, coulomb=COULOMB, log=LogFormat(rest=(0.5, 0.5))
    )
    T, V = s.truth, viscous_log.truth
    assert s.meta["friction"]["coulomb_nm"] == COULOMB.tolist()
    m = build_spec(ur5e, timestep=1e-3, servo=ServoSettings()).compile()
    m.dof_damping[:] = VISCOUS
    d = mujoco.MjData(m)
    friction = np.empty_like(T.tau)
    for k in range(len(T)):  # what the drives spend beyond the rigid body, armature and damping
        d.qpos[:], d.qvel[:], d.qacc[:] = T.q[k], T.qd[k], T.qdd[k]
        mujoco.mj_inverse(m, d)
        friction[k] = T.tau[k] - d.qfrc_inverse
    fast = np.abs(T.qd) > 0.05
    assert np.all(np.abs(friction) <= COULOMB * 1.01)  # a soft constraint: within 1 % of frictionloss
    assert np.max(np.abs(friction - COULOMB * np.sign(T.qd))[fast]) < 1e-3  # N m: sign(qd) coulomb when moving
    assert not np.allclose(T.tau, V.tau)


def test_a_model_without_inertials_cannot_simulate_torques(ur5e, trajectory):
    bare = replace(ur5e, joints=tuple(replace(j, inertial=None) if j.name == "wrist_2" else j for j in ur5e.joints))
    with pytest.raises(ModelError, match="no inertial .* joint 'wrist_2'"):
        simulate_torques(bare, trajectory, duration=1.0)


REAL = dict(
    ratios=[100, 100, -48, 50, 50, 50],
    coupling=np.r_[np.eye(6)[:5], [[0, 0, 0, 0, 0.5, 1.0]]],  # motor 6 drives joint 6 and half of joint 5
    gains=[0.5, 0.5, 0.3, 0.1, 0.1, 0.08],
    signs=[1, -1, 1, 1, -1, 1],
    offsets=[0.1, -0.2, 0.0, 0.05, 0.0, 1.0],
)


@pytest.fixture(scope="module")
def real_log(ur5e, trajectory, tmp_path_factory):
    """5 kHz, motor-side positions (a -48 ratio, a coupled wrist), currents, sign flips, offsets, 0.02 s jitter."""
    drive = Drive.of(ur5e.joint_names, **REAL)
    fmt = LogFormat(sample_rate=5000, jitter=0.02, torque_noise=0.05, drive=drive, rest=(0.5, 0.5))
    s = simulate_torques(ur5e, trajectory, duration=4.0, viscous=VISCOUS, coulomb=COULOMB, log=fmt, seed=3)
    path = s.write(tmp_path_factory.mktemp("log") / "log.csv")
    return s, path, drive


@pytest.mark.slow
def test_a_real_looking_log_reads_back_to_the_joints(ur5e, real_log):
    s, path, drive = real_log
    assert s.time[1] - s.time[0] != pytest.approx(2e-4) or np.any(np.diff(s.time) != 2e-4)  # jittered stamps
    L = read_torque_log(path, ur5e, drive=drive, effort="current", sample_time=2e-4, time_tolerance=0.021)
    T = s.truth
    assert np.max(np.abs(L.q - T.q)) < 1e-9
    assert np.max(np.abs(L.time - T.time)) < 1e-12
    err = L.tau - T.tau  # the noise only (0.05 N m), through the drive and back
    assert np.allclose(err.std(axis=0), 0.05, rtol=0.05)


def test_the_filtered_log_reproduces_the_simulator(ur5e, viscous_log, tmp_path):
    """Written, read, filtered at 8 Hz (4th order, zero phase) and differentiated: q within 1e-4, qd within
    0.5 % and qdd within 1 % relative RMS of the simulator's state; the torques within 0.5 %."""
    path = viscous_log.write(tmp_path / "log.csv")
    F = filter_log(read_torque_log(path, ur5e), cutoff=8.0)
    T = viscous_log.truth
    k = np.searchsorted(T.time, F.time)
    assert np.allclose(T.time[k], F.time)
    assert np.all(_rel_rms(F.q, T.q[k]) < 1e-4)
    assert np.all(_rel_rms(F.qd, T.qd[k]) < 5e-3)
    assert np.all(_rel_rms(F.qdd, T.qdd[k]) < 1e-2)
    assert np.all(_rel_rms(F.tau, T.tau[k]) < 5e-3)
    assert F.meta["filter"]["cutoff_hz"] == 8.0 and F.time[0] >= 3 / 8.0


@pytest.mark.slow
def test_the_real_looking_log_filtered_and_decimated(ur5e, real_log):
    """At 5 kHz with currents and noise, decimated by 25 to 200 Hz, rests trimmed: qd within 1 % relative RMS."""
    s, path, drive = real_log
    L = read_torque_log(path, ur5e, drive=drive, effort="current", sample_time=2e-4, time_tolerance=0.021)
    F = filter_log(L, cutoff=8.0, decimate=25, rest_velocity=0.02)
    T = s.truth
    k = np.searchsorted(T.time, F.time - 1e-9)
    assert np.allclose(np.diff(F.time), 25 * 2e-4)
    assert np.all(_rel_rms(F.qd, T.qd[k]) < 1e-2)
    assert F.time[0] > 0.45 and F.time[-1] < 4.55  # the rests are gone
    assert F.meta["filter"]["rest_trimmed"] > 0


def test_derivatives_of_a_known_sine():
    """q = 0.7 sin(2 pi 0.5 t) at 1 kHz, filtered at 5 Hz, 0.6 s trimmed: qd within 1e-3, qdd within 5e-3 of their
    amplitudes (the error is the filter's start-up and run-out, largest at the trimmed ends)."""
    t = np.arange(0, 10, 1e-3)
    w = 2 * np.pi * 0.5
    q = 0.7 * np.sin(w * t)[:, None]
    log = TorqueLog(t, q, np.zeros_like(q) + 1.0, ("j",))
    F = filter_log(log, cutoff=5.0)
    tf = F.time
    assert np.max(np.abs(F.qd[:, 0] - 0.7 * w * np.cos(w * tf))) < 1e-3 * 0.7 * w
    assert np.max(np.abs(F.qdd[:, 0] + 0.7 * w**2 * np.sin(w * tf))) < 5e-3 * 0.7 * w**2
    qd, qdd = differentiate(q, 1e-3)  # unfiltered: second-order central differences, error (h w)^2 / 6
    assert np.max(np.abs(qd[1:-1, 0] - 0.7 * w * np.cos(w * t[1:-1]))) < 0.7 * w * (1e-3 * w) ** 2 / 5


def test_the_dead_band_drops_the_slow_samples():
    t = np.arange(0, 4, 1e-3)
    q = np.column_stack([np.sin(np.pi * t), 0.5 * np.sin(2 * np.pi * t)])
    log = TorqueLog(t, q, np.ones_like(q), ("a", "b"))
    F = filter_log(log, cutoff=10.0, dead_band=0.05)
    assert np.min(np.abs(F.qd)) >= 0.05
    assert F.meta["filter"]["dead_band_dropped"] > 0


def test_the_cutoff_must_be_below_the_decimated_nyquist_frequency():
    t = np.arange(0, 1, 1e-3)
    log = TorqueLog(t, np.sin(t)[:, None], np.ones((len(t), 1)), ("a",))
    with pytest.raises(DataError, match="below the Nyquist frequency 50 Hz"):
        filter_log(log, cutoff=60.0, decimate=10)


def _synthetic(ur5e, tmp_path, n=200, dt=1e-3, name="log.csv", **kw):
    t = np.arange(n) * dt
    q = 0.3 * np.sin(np.outer(t, np.arange(1, 7)))
    tau = 1.0 + np.cos(np.outer(t, np.arange(1, 7)))
    return write_torque_log(tmp_path / name, t, q, tau, ur5e.joint_names, **kw), t, q, tau


def _rows(path):
    return path.read_text().splitlines()


def test_non_monotonic_time_is_refused_naming_the_row(ur5e, tmp_path):
    path, *_ = _synthetic(ur5e, tmp_path)
    lines = _rows(path)
    lines[10], lines[11] = lines[11], lines[10]  # file lines 11 and 12: the 8th and 9th samples
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"log.csv: row 12: column 'time' is not increasing"):
        read_torque_log(path, ur5e)


def test_a_sample_time_that_disagrees_with_the_time_column(ur5e, tmp_path):
    path, *_ = _synthetic(ur5e, tmp_path)
    with pytest.raises(DataError, match=r"row 5: column 'time' is 0.001 s where sample_time= 0.002 s.*disagrees"):
        read_torque_log(path, ur5e, sample_time=2e-3, time_tolerance=5e-4)
    with pytest.raises(DataError, match="not evenly sampled"):  # jittered stamps without a nominal sample time
        lines = _rows(path)
        lines[20] = "0.01715," + lines[20].split(",", 1)[1]
        path.write_text("\n".join(lines) + "\n")
        read_torque_log(path, ur5e)


def test_position_and_effort_files_of_different_lengths(ur5e, tmp_path):
    path, t, q, tau = _synthetic(ur5e, tmp_path)
    eff = tmp_path / "effort.csv"
    eff.write_text(
        "time,"
        + ",".join(f"tau_{j}" for j in ur5e.joint_names)
        + "\n"
        + "\n".join(",".join(f"{v:.12g}" for v in row) for row in np.column_stack([t, tau])[:150])
        + "\n"
    )
    with pytest.raises(DataError, match=r"log.csv has 200 samples and .*effort.csv 150: .*same length"):
        read_torque_log(path, ur5e, effort_path=eff)
    eff.write_text(
        "time,"
        + ",".join(f"tau_{j}" for j in ur5e.joint_names)
        + "\n"
        + "\n".join(",".join(f"{v:.12g}" for v in row) for row in np.column_stack([2 * t, tau]))
        + "\n"
    )
    with pytest.raises(DataError, match=r"effort.csv: row 3: time 0.002 differs from .*same sampling"):
        read_torque_log(path, ur5e, effort_path=eff)
    eff.write_text(
        "time,"
        + ",".join(f"tau_{j}" for j in ur5e.joint_names)
        + "\n"
        + "\n".join(",".join(f"{v:.12g}" for v in row) for row in np.column_stack([t, tau]))
        + "\n"
    )
    L = read_torque_log(path, ur5e, effort_path=eff)
    assert np.allclose(L.tau, tau, atol=1e-11)


def test_currents_need_drive_gains(ur5e, tmp_path):
    path, *_ = _synthetic(ur5e, tmp_path, currents=True)
    with pytest.raises(DataError, match="currents but no drive gains"):
        read_torque_log(path, ur5e, effort="current")
    L = read_torque_log(path, ur5e, effort="current", drive=Drive.of(ur5e.joint_names, gains=2.0))
    assert np.allclose(L.tau, 2.0 * (1.0 + np.cos(np.outer(L.time, np.arange(1, 7)))), atol=1e-10)


def test_a_trajectory_beyond_the_joint_limits_is_refused(ur5e, tmp_path):
    path, t, q, tau = _synthetic(ur5e, tmp_path)
    q[50, 2] = 7.0  # beyond elbow's 360 deg
    path = write_torque_log(tmp_path / "far.csv", t, q, tau, ur5e.joint_names)
    with pytest.raises(DataError, match=r"far.csv: row 54: column 'q_elbow': 7 rad is outside the joint limits"):
        read_torque_log(path, ur5e)


def test_all_zero_columns_are_refused_or_excluded_by_name(ur5e, tmp_path):
    path, t, q, tau = _synthetic(ur5e, tmp_path)
    tau[:, 5] = 0.0
    path = write_torque_log(tmp_path / "z.csv", t, q, tau, ur5e.joint_names)
    with pytest.raises(DataError, match=r"z.csv: torque column 'tau_wrist_3' \(joint 'wrist_3'\) is zero in every row"):
        read_torque_log(path, ur5e)
    L = read_torque_log(path, ur5e, exclude=["wrist_3"])
    assert L.excluded == ("wrist_3",) and np.isnan(L.tau[:, 5]).all() and np.allclose(L.tau[:, :5], tau[:, :5])
    F = filter_log(L, cutoff=20.0, trim=0.02)
    assert np.isnan(F.tau[:, 5]).all() and np.isfinite(F.tau[:, :5]).all()


def test_a_missing_column_is_named(ur5e, tmp_path):
    path, *_ = _synthetic(ur5e, tmp_path)
    with pytest.raises(DataError, match=r"line 3: no effort column 'current_shoulder_pan'"):
        read_torque_log(path, ur5e, effort="current", drive=Drive.of(ur5e.joint_names, gains=1.0))


def test_units_renamed_columns_and_the_drive(ur5e, tmp_path):
    """Degrees and milliseconds, renamed columns, ratio -48 and a coupled wrist, sign flips and offsets."""
    t = np.arange(100) * 2.0  # ms
    q = 0.2 * np.sin(np.outer(t * 1e-3, np.arange(1, 7)))
    tau = np.cos(np.outer(t * 1e-3, np.arange(1, 7)))
    drive = Drive.of(ur5e.joint_names, **REAL)
    theta, effort = drive.to_log(q, tau)
    names = [f"m{i}" for i in range(6)], [f"e{i}" for i in range(6)]
    lines = ["# units: angle=deg", ",".join(["stamp", *names[0], *names[1]])]
    lines += [",".join(f"{v:.15g}" for v in row) for row in np.column_stack([t, np.degrees(theta), effort])]
    (tmp_path / "r.csv").write_text("\n".join(lines) + "\n")
    cols = {"time": "stamp", "position": names[0], "effort": names[1]}
    L = read_torque_log(tmp_path / "r.csv", ur5e, drive=drive, effort="current", columns=cols, time_unit="ms")
    assert np.allclose(L.q, q, atol=1e-10) and np.allclose(L.tau, tau, atol=1e-10)
    assert np.allclose(L.time, t * 1e-3)


def _untimed_files(tmp_path, theta, effort, rows=None):
    """A real drive's export: positions and currents in two files, the same names, no time column."""
    names = ",".join(f"Joint_{k}" for k in range(1, 7))
    for name, v in (("pos.csv", theta), ("curr.csv", effort[:rows])):
        (tmp_path / name).write_text(names + "\n" + "\n".join(",".join(f"{x:.15g}" for x in r) for r in v) + "\n")
    return tmp_path / "pos.csv", tmp_path / "curr.csv"


def test_two_files_without_a_time_column_are_read_at_the_sample_time(ur5e, tmp_path):
    """The TX40 log's layout: motor positions and currents in two files named Joint_1.., rows at 5 kHz."""
    t = np.arange(300) * 2e-4
    q = 0.2 * np.sin(np.outer(t, np.arange(1, 7)))
    tau = np.cos(np.outer(t, np.arange(1, 7)))
    drive = Drive.of(ur5e.joint_names, **REAL)
    theta, effort = drive.to_log(q, tau)
    pos, cur = _untimed_files(tmp_path, theta, effort)
    names = [f"Joint_{k}" for k in range(1, 7)]
    cols = {"time": None, "position": names, "effort": names}
    kw = dict(drive=drive, effort="current", effort_path=cur, columns=cols)
    L = read_torque_log(pos, ur5e, sample_time=2e-4, **kw)
    assert np.allclose(L.q, q, atol=1e-10) and np.allclose(L.tau, tau, atol=1e-10)
    assert np.allclose(L.time, t, rtol=0, atol=1e-15) and L.meta["sample_time_s"] == 2e-4
    assert "no time column" in L.meta["time"]
    with pytest.raises(DataError, match=r"pos.csv: the log has no time column, .* give sample_time="):
        read_torque_log(pos, ur5e, **kw)
    with pytest.raises(DataError, match=r"time_tolerance= bounds the jitter of a time column, and the log has none"):
        read_torque_log(pos, ur5e, sample_time=2e-4, time_tolerance=1e-4, **kw)
    pos, cur = _untimed_files(tmp_path, theta, effort, rows=299)
    with pytest.raises(DataError, match=r"pos.csv has 300 samples and .*curr.csv 299: .*same length"):
        read_torque_log(pos, ur5e, sample_time=2e-4, **kw)


def test_the_column_options_name_the_columns_of_an_untimed_log(ur5e, tmp_path):
    """--time-column none, --position-columns and --effort-columns give read_torque_log's columns=."""
    import argparse

    from robotcal.apps._logoptions import log_options, read_log
    from robotcal.apps._printing import cli_message

    t = np.arange(2000) * 2e-4  # 5 kHz: the median step is 2.0000000000000573e-4 s
    q = 0.2 * np.sin(np.outer(t, np.arange(1, 7)))
    tau = np.cos(np.outer(t, np.arange(1, 7)))
    pos, cur = _untimed_files(tmp_path, q, tau)
    p = argparse.ArgumentParser()
    log_options(p)
    names = ",".join(f"Joint_{k}" for k in range(1, 7))
    argv = ["--effort-data", str(cur), "--time-column", "none", "--position-columns", names, "--effort-columns"]
    F = read_log(p.parse_args([*argv, names, "--sample-time", "2e-4", "--cutoff", "20"]), ur5e, str(pos))
    inner = (F.time > 0.05) & (F.time < 0.35)
    assert F.meta["sample_time_s"] == 2e-4 == F.meta["filter"]["sample_time_s"]
    assert np.allclose(F.q, q[np.rint(F.time / 2e-4).astype(int)], atol=1e-4)
    assert np.allclose(F.qd[inner], 0.2 * np.arange(1, 7) * np.cos(np.outer(F.time[inner], np.arange(1, 7))), atol=1e-3)
    with pytest.raises(DataError, match="--effort-columns needs 6 column names, one per joint"):
        read_log(p.parse_args([*argv, "Joint_1,Joint_2", "--sample-time", "2e-4"]), ur5e, str(pos))
    with pytest.raises(DataError) as e:
        read_log(p.parse_args([*argv, names]), ur5e, str(pos))
    assert "no time column" in str(e.value) and "give --sample-time" in cli_message(str(e.value))
    pos, cur = _untimed_files(tmp_path, 32 * q + 7.0, tau)  # motor-side encoders (ratio 32), read joint-side
    with pytest.raises(DataError) as e:
        read_log(p.parse_args([*argv, names, "--sample-time", "2e-4"]), ur5e, str(pos))
    shown = cli_message(str(e.value))
    assert "pos.csv: row 2: column 'Joint_1': 7 rad is outside the joint limits" in shown
    assert "--log-angle-unit deg" in shown and "motor-side encoder angles" in shown and "--ratios" in shown


@pytest.mark.slow
def test_simulate_kind_torque_writes_a_real_looking_log(ur5e, tmp_path, capsys):
    """robotcal simulate --kind torque with a -48 ratio, a coupled wrist, currents, 5 kHz, jitter and rests;
    read back with the same drive (from the meta it records), it starts and ends at rest at one pose."""
    import json

    from robotcal.apps.cli import main

    out = tmp_path / "log.csv"
    drive = ["--ratios", "100,100,-48,50,50,50", "--coupling", "6,5=0.5", "--gains", "0.5,0.5,0.3,0.1,0.1,0.08"]
    argv = ["simulate", "--model", "paper-arm", "--as-built", "--kind", "torque", "--duration", "2", "--json"]
    argv += ["--sample-rate", "5000", "--jitter", "0.02", "--rest", "0.3,0.3", "--viscous", "0.5", "--coulomb", "0.2"]
    assert main([*argv, *drive[:2], "--out", str(out)]) == 2  # 6 ratios for the 7 joints of paper-arm
    assert "--ratios: give one finite value or 7" in capsys.readouterr().err
    argv[2] = "ur5e"
    argv.remove("--as-built")
    assert main([*argv, *drive, "--signs", "1,-1,1,1,1,1", "--offsets", "5,0,0,0,0,-10", "--out", str(out)]) == 0
    meta = json.loads(capsys.readouterr().out)
    assert meta["samples"] == 13001 and meta["log"]["drive"]["ratios"][2] == -48
    d = Drive.of(
        ur5e.joint_names,
        **{k: meta["log"]["drive"][k] for k in ("ratios", "coupling", "signs", "offsets")},
        gains=meta["log"]["drive"]["gains_nm_per_a"],
    )
    L = read_torque_log(out, ur5e, drive=d, effort="current", sample_time=2e-4, time_tolerance=0.021)
    assert np.allclose(L.q[0], L.q[-1], atol=1e-4) and np.max(np.abs(L.tau)) > 1.0  # back at rest where it began
    assert main(["simulate", "--model", "ur5e", "--kind", "torque", "--errors", "1,1", "--out", str(out)]) == 2
    assert "do not apply to --kind torque" in capsys.readouterr().err


def test_simulate_kind_torque_refuses_a_model_without_inertials(ur5e, tmp_path, capsys):
    import re

    from robotcal.apps.cli import main
    from robotcal.io import builtin_path

    text = tmp_path / "bare.yaml"
    bare, count = re.subn(r",\s*inertial: \{mass: 3\.761[^\n]*\}\}", "}", builtin_path("ur5e").read_text())
    assert count == 1
    text.write_text(bare)
    out = str(tmp_path / "log.csv")
    assert main(["simulate", "--model", str(text), "--kind", "torque", "--duration", "1", "--out", out]) == 2
    assert "no inertial (mass, centre of mass, inertia) for joint 'shoulder_pan'" in capsys.readouterr().err


@pytest.mark.slow
def test_the_log_options_read_and_filter_a_real_looking_log(ur5e, real_log):
    """The command-line options of a torque log (apps/_logoptions.py) reproduce the library's reading."""
    import argparse

    from robotcal.apps._logoptions import log_options, read_log
    from robotcal.apps._printing import cli_message

    s, path, _ = real_log
    p = argparse.ArgumentParser()
    log_options(p)
    drive = ["--ratios", "100,100,-48,50,50,50", "--coupling", "6,5=0.5", "--gains", "0.5,0.5,0.3,0.1,0.1,0.08"]
    drive += ["--signs", "1,-1,1,1,-1,1", "--offsets", ",".join(f"{np.degrees(v):.15g}" for v in REAL["offsets"])]
    argv = ["--effort", "current", "--sample-time", "2e-4", "--time-tolerance", "0.021", "--cutoff", "8"]
    F = read_log(p.parse_args([*argv, *drive, "--decimate", "25", "--rest-velocity", "0.02"]), ur5e, str(path))
    T = s.truth
    k = np.searchsorted(T.time, F.time - 1e-9)
    assert np.all(_rel_rms(F.qd, T.qd[k]) < 1e-2)
    with pytest.raises(DataError) as e:
        read_log(p.parse_args([*argv[:2], "--sample-time", "1e-3", *drive]), ur5e, str(path))
    assert "where --sample-time 0.001 s puts sample" in cli_message(str(e.value))


def _held_out_error(regressor, log):
    """Least squares on the first 70 % of the samples; relative RMS torque error on the last 30 %."""
    cut = int(0.7 * len(log))
    Y = regressor(log.q, log.qd, log.qdd)
    p, *_ = np.linalg.lstsq(Y[: cut * 6], log.tau[:cut].reshape(-1), rcond=None)
    err = (Y[cut * 6 :] @ p).reshape(-1, 6) - log.tau[cut:]
    return float(np.sqrt(np.mean(err**2) / np.mean(log.tau[cut:] ** 2)))


@pytest.mark.study
def test_a_real_looking_log_identifies_as_well_as_the_clean_torques(ur5e, tmp_path):
    """The issue's log (ratio -48, coupled wrist, currents, 5 kHz, 0.02 s jitter, rests, noise 0.05 N m), read
    from CSV and filtered (8 Hz, decimated to 200 Hz, rests trimmed), against the simulator's exact state at
    200 Hz with the same rests trimmed: the held-out torque error of a least-squares fit of the stand-in
    regressor (tests/dynamics_standin.py) is within 10 % of the clean one's."""
    from dynamics_standin import MujocoRegressor

    lim = excitation_limits(ur5e, velocity=1.0, acceleration=3.0)
    tr = random_excitation(lim, base_frequency=1 / 6, harmonics=5, seed=5, fill=True)
    run = dict(duration=6.0, viscous=0.5, coulomb=0.2)
    clean = simulate_torques(ur5e, tr, **run, log=LogFormat(sample_rate=200, rest=(0.5, 0.5))).truth
    moving = np.flatnonzero(np.abs(clean.qd).max(axis=1) >= 0.02)
    clean = clean.take(np.arange(moving[0], moving[-1] + 1))
    drive = Drive.of(ur5e.joint_names, **REAL)
    fmt = LogFormat(sample_rate=5000, jitter=0.02, torque_noise=0.05, drive=drive, rest=(0.5, 0.5))
    path = simulate_torques(ur5e, tr, **run, log=fmt, seed=1).write(tmp_path / "real.csv")
    raw = read_torque_log(path, ur5e, drive=drive, effort="current", sample_time=2e-4, time_tolerance=0.021)
    real = filter_log(raw, cutoff=8.0, decimate=25, rest_velocity=0.02)
    reg = MujocoRegressor(ur5e)
    e_clean, e_real = _held_out_error(reg, clean), _held_out_error(reg, real)
    assert e_clean < 0.01
    assert e_real <= 1.1 * e_clean, (e_real, e_clean)


def test_a_trajectory_beyond_the_limits_is_not_simulated(ur5e, trajectory):
    far = replace(trajectory, offset=np.r_[0.0, 0.0, 6.2, 0.0, 0.0, 0.0])
    with pytest.raises(DataError, match=r"the trajectory leaves joint 'elbow''s limits \[-6.28319, 6.28319\] at t = "):
        simulate_torques(ur5e, far, duration=4.0)


def test_a_100_hz_log_with_jitter_is_read_at_its_nominal_rate_and_the_same_seed_gives_the_same_bytes(
    ur5e, trajectory, tmp_path
):
    fmt = LogFormat(sample_rate=100, jitter=0.02, torque_noise=0.1, rest=(0.2, 0.2))
    a, b = (
        simulate_torques(ur5e, trajectory, duration=4.0, log=fmt, seed=9).write(tmp_path / f"{k}.csv") for k in "ab"
    )
    assert a.read_bytes() == b.read_bytes()
    s = np.loadtxt(a, delimiter=",", comments="#", skiprows=4)[:, 0]
    assert np.all(np.diff(s) >= 0) and np.any(np.diff(s) == 0)  # stamps late by up to 2 samples, never earlier
    with pytest.raises(DataError, match=r"not increasing .*; if its timestamps jitter, give its nominal sample time"):
        read_torque_log(a, ur5e)
    L = read_torque_log(a, ur5e, sample_time=0.01, time_tolerance=0.02)
    assert len(L) == 441 and np.allclose(np.diff(L.time), 0.01)
    assert L.meta["time"].startswith("nominal")


def test_only_excluded_joints_may_have_nan_torques():
    t = np.arange(5.0)
    tau = np.ones((5, 2))
    tau[3, 1] = np.nan
    with pytest.raises(DataError, match="tau of joint 'b' is NaN in row 3"):
        TorqueLog(t, np.zeros((5, 2)), tau, ("a", "b"))
    assert TorqueLog(t, np.zeros((5, 2)), tau, ("a", "b"), excluded=("b",)).excluded == ("b",)
