"""The console (issue 14, point 9): one iteration count, whole figures, command-line spelling in
warnings, encoder-gain errors in simulate, progress lines off a terminal, and the plane recipe's
scale-fixing length."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from robotcal import calibrate, forward_kinematics, identify, load_builtin
from robotcal.apps._progress import PERIOD_S, REPEAT_S, PlainLines
from robotcal.apps.cli import figure, main
from robotcal.core import DataError, IdentifiabilityError
from robotcal.design import candidate_poses
from robotcal.identification import scale_length
from robotcal.identification._fixed_point import total_message
from robotcal.io import load_robot, mjcf_string, urdf_string, write_csv, write_native
from robotcal.measure import Measurements, PlaneContacts
from robotcal.simulation import as_built_values, contact_starts, plane_setup

UR5E = load_builtin("ur5e")


def _points(noise: float = 5e-5, seed: int = 0) -> Measurements:
    """30 poses of an as-built UR5e (1 mm, 1 mrad), with noise (m): calibrate fits them in two rounds."""
    truth = UR5E.with_parameters(as_built_values(UR5E, np.random.default_rng(3), 1e-3, 1e-3))
    q = candidate_poses(UR5E, 30, seed=3)
    p = forward_kinematics(truth, q)[:, :3, 3]
    return Measurements(q, p + np.random.default_rng(seed).normal(0, noise, p.shape))


# ----------------------------------------------------------------------------- one iteration count


def test_total_message_counts_every_round():
    msg = "step below xtol = 1e-08 (in parameter scales) after 4 iterations"
    assert total_message(msg, 4, 1) == msg
    assert total_message(msg, 10, 2).endswith("after 10 iterations (4 in the last of 2 rounds)")
    assert (
        total_message("iteration 3: the residual grew", 9, 3)
        == "iteration 3: the residual grew; 9 iterations in 3 rounds"
    )


@pytest.mark.slow
def test_console_message_and_result_say_one_iteration_count(tmp_path, capsys, monkeypatch):
    """The console's 'converged in N iterations', result.json's iterations and its message agree."""
    write_native(tmp_path / "m.npz", _points(), UR5E)
    argv = ["identify", "--model", "ur5e", "--data", str(tmp_path / "m.npz"), "--params", "all"]
    assert main(argv + ["--out", str(tmp_path / "a"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    n = s["iterations"]
    assert n == len(s["history"]) == s["history"][-1]["iteration"]  # every round's iterations, numbered on
    rounds = re.search(r"after (\d+) iterations \((\d+) in the last of (\d+) rounds\)", s["message"])
    if rounds:  # several rounds: the count is the whole fit's, not the last round's
        assert int(rounds[1]) == n and int(rounds[2]) < n and int(rounds[3]) >= 2
    else:
        assert f"after {n} iterations" in s["message"]
    monkeypatch.setenv("COLUMNS", "200")
    assert main(argv + ["--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert f"converged in {n} iterations;" in out


# ----------------------------------------------------------------------------- whole figures at 80 columns


@pytest.mark.slow
def test_tables_keep_every_figure_whole_at_80_columns(tmp_path, capsys, monkeypatch):
    """Noise-free: the after-figures are 1e-13 mm, the widest a figure gets; none is cut at 80 columns."""
    write_native(tmp_path / "m.npz", _points(noise=0.0), UR5E)
    argv = ["identify", "--model", "ur5e", "--data", str(tmp_path / "m.npz"), "--params", "all"]
    assert main(argv + ["--out", str(tmp_path / "a"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    monkeypatch.setenv("COLUMNS", "80")
    assert main(argv + ["--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "…" not in out
    table = [ln for ln in out.splitlines() if ln[:1] in "┏┃┡│└"]
    assert table and max(len(ln) for ln in table) <= 80
    cells = {c.strip() for ln in table for c in ln.split("│")}
    after = s["holdout"]["after_mm"]
    assert after["rms"] < 1e-9  # so its figures are in exponent form: the case that was cut (2.286e-…)
    for side in ("before_mm", "after_mm"):
        for k in ("mean", "rms", "std", "max", "p95"):
            assert figure(s["holdout"][side][k]) in cells, (side, k, figure(s["holdout"][side][k]))
    assert figure(4.8337e-13) == "4.83e-13" and figure(2.74312) == "2.743"


# ----------------------------------------------------------------------------- command-line spelling


@pytest.mark.slow
def test_library_warnings_are_printed_with_the_options(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    write_native(tmp_path / "m.npz", _points(), UR5E)
    argv = ["identify", "--model", "ur5e", "--data", str(tmp_path / "m.npz"), "--params", "all", "--holdout", "0"]
    assert main(argv + ["--out", str(tmp_path / "a"), "--json"]) == 0
    said = json.loads(capsys.readouterr().out)["warnings"]
    assert any("(holdout=0)" in w for w in said)  # the library's words in result.json ...
    assert main(argv + ["--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "no poses were held out (--holdout 0)" in out and "holdout=" not in out  # ... the options' on the console
    # a loader's warning (an MJCF tip body with a site that is not 'tool')
    xml = tmp_path / "arm.xml"
    xml.write_text(mjcf_string(UR5E).replace('<site name="tool"', '<site name="probe"'))
    assert (
        main(["poses", "--model", str(xml), "--count", "12", "--candidates", "100", "--out", str(tmp_path / "p.csv")])
        == 0
    )
    err = " ".join(capsys.readouterr().err.split())
    assert "its only site 'probe' is the tool frame; --tip-link or --tip-site chooses another" in err
    assert "tip_site=" not in err


# ----------------------------------------------------------------------------- encoder-gain errors


@pytest.mark.slow
def test_gain_std_draws_the_gains_after_the_geometry():
    draws = [as_built_values(UR5E, np.random.default_rng(s), 1e-3, 2e-3) for s in range(200)]
    gained = [as_built_values(UR5E, np.random.default_rng(s), 1e-3, 2e-3, gain_std=1e-4) for s in range(200)]
    assert all(not set(d) & set(UR5E.gain_names) for d in draws)  # without gain_std: no gain, as always
    for d, g in zip(draws, gained):
        assert {k: g[k] for k in d} == d  # the geometry of every seed is the draw it always was
    gains = np.array([[g[n] for n in UR5E.gain_names] for g in gained])
    assert abs(gains.std() / 1e-4 - 1) < 0.1 and abs(gains.mean()) < 2e-5  # N(0, 100 ppm)
    for bad in (-1e-4, float("nan"), 0.5):
        with pytest.raises(DataError, match="gain_std= must be a finite number"):
            as_built_values(UR5E, np.random.default_rng(0), gain_std=bad)


@pytest.mark.slow
def test_simulate_gain_errors_are_drawn_and_identified(tmp_path, capsys):
    """simulate --gain-errors 500: the truth's gains are N(0, 500 ppm); identify all,gains recovers them."""
    sim = ["simulate", "--model", "ur5e", "--random", "40", "--errors", "1,1", "--seed", "3", "--quiet"]
    assert main(sim + ["--out", str(tmp_path / "a.npz"), "--truth", str(tmp_path / "a.yaml")]) == 0
    assert (
        main(sim + ["--gain-errors", "500", "--out", str(tmp_path / "g.npz"), "--truth", str(tmp_path / "g.yaml")]) == 0
    )
    plain, gained = (yaml.safe_load((tmp_path / f"{n}.yaml").read_text()) for n in "ag")
    gains = np.array([j.pop("gain", 0.0) for j in gained["joints"]])
    assert plain == gained  # the same arm but for its gains: --errors' draws are unchanged
    assert np.all(gains != 0) and 5e-5 < np.abs(gains).max() < 3e-3
    out = tmp_path / "res"
    argv = ["identify", "--model", "ur5e", "--data", str(tmp_path / "g.npz"), "--params", "all,gains"]
    assert main(argv + ["--holdout", "0", "--out", str(out), "--json"]) == 0
    found = {p["name"]: p["identified"] for p in json.loads(capsys.readouterr().out)["parameters"]}
    assert np.abs(np.array([found[f"gain{i + 1}"] for i in range(6)]) - gains).max() < 1e-9
    for bad, said in (("-5", "got -5"), ("nan", "got nan"), ("2e4", "got 20000")):
        code = main(sim + ["--gain-errors", bad, "--out", str(tmp_path / "x.npz")])
        err = capsys.readouterr().err
        assert code == 2 and f"robotcal: error: --gain-errors must be between 0 and 10000 (ppm), {said}" in err


# ----------------------------------------------------------------------------- progress lines


def test_plain_lines_come_after_two_seconds_and_at_most_one_per_period():
    clock = [0.0]
    lines = PlainLines("calibrating ur5e", sys.stderr, clock=lambda: clock[0])
    said = []

    def at(t: float) -> None:
        clock[0] = t
        text = lines.line(t)
        if text is not None:
            said.append((t, text))

    lines.update("cross-validating 12 parameters: fold 1/5", 2, 9)
    at(1.0)
    assert said == []  # a command done within 2 s prints nothing
    for t in np.arange(1.25, 30.0, 0.25):
        if t == 5.0:
            lines.update("cross-validating 12 parameters: fold 2/5", 2, 9)
        if t == 5.5:
            lines.update("cross-validating 15 parameters: fold 1/5", 3, 9)
        at(float(t))
    times = [t for t, _ in said]
    assert times[0] == PERIOD_S and np.all(np.diff(times) >= PERIOD_S)
    assert said[0][1] == "calibrating ur5e: cross-validating 12 parameters: fold 1/5 (step 3/9, 2 s)"
    assert said[1] == (5.0, "calibrating ur5e: cross-validating 12 parameters: fold 2/5 (step 3/9, 5 s)")
    assert said[2][0] == 7.0 and "15 parameters" in said[2][1]  # the change at 5.5 s waits for the period
    assert said[3][0] == 7.0 + REPEAT_S  # unchanged: said again after REPEAT_S


@pytest.mark.pipeline  # a whole `--params auto` run in a subprocess: not in make test-fast
def test_identify_prints_progress_lines_on_stderr_when_stdout_is_a_pipe(tmp_path):
    """A pipe, as in CI: plain lines on stderr, the JSON on stdout untouched (the period shortened)."""
    write_native(tmp_path / "m.npz", _points(), UR5E)
    code = (
        "import sys, robotcal.apps._progress as p; p.PERIOD_S, p._TICK_S = 0.02, 0.005; "
        "from robotcal.apps.cli import main; "
        "sys.exit(main(sys.argv[1:]))"
    )
    argv = ["identify", "--model", "ur5e", "--data", str(tmp_path / "m.npz"), "--params", "auto", "--json"]
    run = subprocess.run(
        [sys.executable, "-c", code, *argv, "--out", str(tmp_path / "r")], capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads(run.stdout)["status"] == "converged"  # stdout is the JSON document alone
    lines = run.stderr.splitlines()
    assert lines and all(re.fullmatch(r"calibrating ur5e: .+ \((step \d+/\d+, )?\d+ s\)", ln) for ln in lines), lines
    # auto's linearised cross-validation takes a tenth of a second: the period and the tick are shortened to see it
    assert any(re.search(r"cross-validating \d+ parameters(: .+)? \(step \d+/\d+, \d+ s\)", ln) for ln in lines)
    run = subprocess.run(
        [sys.executable, "-c", code, *argv[:-3], "--params", "all", "--quiet", "--out", str(tmp_path / "q")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0 and run.stdout == "" and run.stderr == ""  # --quiet: nothing


# ----------------------------------------------------------------------------- the plane recipe's length


@pytest.fixture(scope="module")
def contacts() -> PlaneContacts:
    """Noise-free contacts of an as-built UR5e with three planes (30 each), as tests/test_trial_sets.py."""
    errors = {"a2": 1e-3, "d4": 1e-3, "a3": -1e-3, "theta2": 1e-3}
    truth = UR5E.with_parameters({k: UR5E.parameters[UR5E.parameter_index(k)] + v for k, v in errors.items()})
    cand = candidate_poses(UR5E, 300, seed=4)
    q, which = contact_starts(truth, cand, plane_setup(truth, cand, 3, seed=4), 30)
    return PlaneContacts(q, which, ("1", "2", "3"))


@pytest.mark.slow
@pytest.mark.parametrize(
    "spec,held",
    [
        ("all", "a2"),  # the upper arm, 425 mm: the length the scale depends on most
        ("dh,tool", "a2"),
        ("dh,tool,-d1", "a2"),  # d1 is a translation of the arm: leaving it out fixes nothing
        ("dh,tool,-d3", "a2"),  # nor one of the parallel offsets d2, d3, d4, whose sum is seen
        ("dh,tool,-d6,-a2", None),  # a length across the arm left out: nothing more is held
        ("dh,tool,-a3", None),
        ("theta*", None),  # no length asked for
    ],
)
def test_scale_length_of_the_selections(contacts, spec, held):
    assert scale_length(UR5E, contacts, spec) == held


@pytest.mark.slow
def test_calibrate_holds_the_scale_length_itself(contacts):
    with pytest.raises(IdentifiabilityError, match="the fitted arm shrank"):
        identify(
            UR5E, contacts, "all", prior="off"
        )  # identify without a prior refuses the shrunken arm: the safety net
    c = calibrate(UR5E, contacts, "all", holdout=0.25, seed=0)
    assert c.scale_length == "a2" and "a2" not in c.result.names and c.result.converged
    assert c.result.blocks[0].rms < 1e-9 and c.holdout.comparison.after.max < 1e-6  # m; mm: noise-free
    assert c.warnings[0].startswith("plane contacts alone fix no scale, and parameters= left out no length")
    assert "a2 is held at its nominal value" in c.warnings[0]
    assert c.to_dict()["scale_length"] == "a2"
    mine = calibrate(UR5E, contacts, "dh,tool,-d6,-a2", holdout=0.25, seed=0)
    assert mine.scale_length is None and not any("left out no length" in w for w in mine.warnings)


@pytest.mark.slow
def test_plane_recipe_on_a_urdf_without_a_length_left_out(contacts, tmp_path, capsys, monkeypatch):
    """The README's recipe on a URDF with --params all: the elbow's origin x3 (the upper arm) is held."""
    (tmp_path / "ur5e.urdf").write_text(urdf_string(UR5E))
    model = load_robot(tmp_path / "ur5e.urdf")
    assert scale_length(model, contacts, "all") == "x3"
    write_csv(tmp_path / "planes.csv", contacts, model)
    argv = ["identify", "--model", str(tmp_path / "ur5e.urdf"), "--data", str(tmp_path / "planes.csv")]
    assert main(argv + ["--params", "all", "--out", str(tmp_path / "a"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["status"] == "converged" and s["scale_length"] == "x3" and "x3" not in {p["name"] for p in s["parameters"]}
    assert s["holdout"]["after_mm"]["max"] < 1e-6 and s["fit_residuals"]["after_mm"]["max"] < 1e-6  # mm
    monkeypatch.setenv("COLUMNS", "300")
    assert main(argv + ["--params", "all", "--out", str(tmp_path / "b")]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "left out no length that fixes it: x3 is held at its nominal value" in out
    assert "leave it out of --params (as '-x3' would this one)" in out and "parameters=" not in out
