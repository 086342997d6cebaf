"""Drive terms read back from the written URDF and MJCF: never dropped on the next load.

A URDF's ``<dynamics damping friction>`` and an MJCF's joint ``damping``, ``frictionloss`` and ``armature`` are
the friction family's nominal ``fv``, ``fc``, ``Ia``; an MJCF's fixed tendon over several joints of the chain is
a coupled motor of the motor family (``Iam``, ``fvm``, ``fcm`` and its coupling row). Written, then read, they
are what was written to 1e-12. A file without them loads exactly as before (no family, the same vector and
YAML document), and a kinematic calibration's ``all`` does not take the friction family.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from robotcal.core import RobotcalWarning
from robotcal.io import load_builtin, load_robot, mjcf_string, model_to_dict, urdf_string
from robotcal.model import joint_friction, with_dynamics, with_motors
from robotcal.params import parameter_groups

TOL = 1e-12


def _arm():
    """The UR5e with every joint's fv, fc, Ia (and an offset fo, which no file holds) and motor 6 turning 5 and 6."""
    rng = np.random.default_rng(3)
    vals = {}
    for i in range(1, 7):
        vals |= {f"fv{i}": rng.uniform(0.2, 1.0), f"fc{i}": rng.uniform(0.1, 0.5), f"Ia{i}": rng.uniform(0.01, 0.1)}
        vals[f"fo{i}"] = 0.0
    vals["fo2"] = 0.3  # MJCF and URDF leave it out (with the writer's warning)
    C = np.eye(6)
    C[5, 4] = -0.75
    motor = {"Iam6": 0.0312345678901, "fvm6": 0.61, "fcm6": 0.42}
    return with_motors(with_dynamics(load_builtin("ur5e")), C, motor).with_parameters(vals)


def _write(tmp_path, name: str, text: str):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def arm():
    return _arm()


def test_mjcf_keeps_damping_frictionloss_armature_and_the_motor_tendon(tmp_path, arm):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobotcalWarning)  # the writer's: fo2 left out
        p = _write(tmp_path, "physical.xml", mjcf_string(arm))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotcalWarning)  # nothing is left out on reading
        back = load_robot(p)
    want, got = joint_friction(arm), joint_friction(back)
    assert got is not None
    np.testing.assert_allclose(got[:, [0, 1, 3]], want[:, [0, 1, 3]], rtol=TOL, atol=0)
    assert np.all(got[:, 2] == 0)  # the offsets: not in the file
    motor = back.family("motor")
    assert dict(motor.values) == pytest.approx(dict(arm.family("motor").values), rel=TOL, abs=0)
    np.testing.assert_array_equal(np.array(motor.coupling)[5], np.array(arm.family("motor").coupling)[5])
    assert "friction" not in parameter_groups(back)["all"] and "fv1" not in parameter_groups(back)["all"]
    assert "motor" not in {f.kind for f in back.families if f.in_all}


def test_urdf_keeps_damping_and_friction(tmp_path, arm):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobotcalWarning)  # the writer's: Ia, fo, the motor left out
        p = _write(tmp_path, "calibrated.urdf", urdf_string(arm))
    back = load_robot(p)
    want, got = joint_friction(arm), joint_friction(back)
    assert got is not None
    np.testing.assert_allclose(got[:, :2], want[:, :2], rtol=TOL, atol=0)
    assert np.all(got[:, 2:] == 0) and "motor" not in {f.kind for f in back.families}


def test_the_dynamics_start_is_the_files_friction(tmp_path, arm):
    """``robotcal dynamics`` starts from ``with_dynamics(model)``: the file's friction family is kept."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobotcalWarning)
        p = _write(tmp_path, "calibrated.xml", mjcf_string(arm))
    start = with_dynamics(load_robot(p))
    np.testing.assert_allclose(joint_friction(start)[:, 0], joint_friction(arm)[:, 0], rtol=TOL, atol=0)
    assert "fvm6" in start.parameter_names


def test_files_without_drive_terms_load_as_before(tmp_path, monkeypatch):
    """Against the readers without the drive-term hook: the same YAML document and parameter vector."""
    import robotcal.io._mjcf as mjcf
    import robotcal.io._urdf as urdf

    p = _write(tmp_path, "k.urdf", urdf_string(load_builtin("ur5e")))
    plain = _write(tmp_path, "plain.xml", _MJCF.format(joint_attrs="", tendon=""))
    assert "<dynamics" not in p.read_text()
    now = [load_robot(p), load_robot(plain, tip_site="tool")]
    for mod in (urdf, mjcf):
        monkeypatch.setattr(mod, "with_read_drive", lambda model, values: model)
    monkeypatch.setattr(mjcf, "with_read_motors", lambda model, tendons, src: model)
    before = [load_robot(p), load_robot(plain, tip_site="tool")]
    for a, b in zip(now, before):
        assert a.families == () and model_to_dict(a) == model_to_dict(b)
        assert a.parameter_names == b.parameter_names
        np.testing.assert_array_equal(a.parameters, b.parameters)


_MJCF = """<mujoco model="two">
  <worldbody>
    <body name="a" pos="0 0 0.1">
      <joint name="j1" type="hinge" axis="0 0 1" {joint_attrs}/>
      <inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="b" pos="0 0 0.3">
        <joint name="j2" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.01 0.01"/>
        <site name="tool" pos="0 0 0.2"/>
        <body name="finger" pos="0 0.05 0.2">
          <joint name="f1" type="slide" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        </body>
      </body>
    </body>
  </worldbody>
  {tendon}
</mujoco>
"""


def test_a_servo_joints_damping_is_read_as_the_file_says(tmp_path):
    tendon = '<tendon><fixed name="wrist" damping="0.25"><joint joint="j1" coef="1"/><joint joint="j2" coef="2"/></fixed></tendon>'
    attrs = 'damping="1.5" frictionloss="0.2" armature="0.03"'
    p = _write(tmp_path, "a.xml", _MJCF.format(joint_attrs=attrs, tendon=tendon))
    m = load_robot(p, tip_site="tool")
    np.testing.assert_array_equal(joint_friction(m), [[1.5, 0.2, 0.0, 0.03], [0.0, 0.0, 0.0, 0.0]])
    fam = m.family("motor")  # not named motor{m}: the row of its last joint
    assert dict(fam.values) == {"Iam2": 0.0, "fvm2": 0.25, "fcm2": 0.0}
    np.testing.assert_array_equal(fam.coupling, [[1.0, 0.0], [1.0, 2.0]])


def test_a_tendon_that_is_no_coupled_motor_is_named_with_what_is_left_out(tmp_path):
    tendon = '<tendon><fixed name="grip" armature="0.02"><joint joint="j2" coef="1"/><joint joint="f1" coef="1"/></fixed></tendon>'
    p = _write(tmp_path, "b.xml", _MJCF.format(joint_attrs="", tendon=tendon))
    with pytest.warns(RobotcalWarning, match=r"tendon 'grip' \(armature 0.02\): it also turns joint\(s\) 'f1'"):
        m = load_robot(p, tip_site="tool")
    assert m.families == ()


def test_a_fixed_joints_dynamics_is_named_with_what_is_left_out(tmp_path):
    text = urdf_string(load_builtin("ur5e")).replace(
        '<child link="tool" />', '<child link="tool" />\n    <dynamics damping="0.7" friction="0.1" />'
    )
    p = _write(tmp_path, "f.urdf", text)
    assert "0.7" in p.read_text()
    with pytest.warns(RobotcalWarning, match=r"fixed joint\(s\) 'tool_joint' \(damping 0.7, friction 0.1\) left out"):
        m = load_robot(p)
    assert m.families == ()


@pytest.mark.slow
def test_a_coupling_other_than_the_files_tendon_is_refused(tmp_path, arm, capsys):
    from robotcal.apps.cli import main

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobotcalWarning)
        p = _write(tmp_path, "w.xml", mjcf_string(arm))
    code = main(["dynamics", "--model", str(p), "--simulate", "--coupling", "6,5=0.5", "--evaluations", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "--coupling couples motor(s) [6]" in err and "-0.75" in err, err


@pytest.mark.pipeline
def test_robotcal_dynamics_starts_from_the_files_friction(tmp_path, arm, capsys):
    """``robotcal dynamics --model written.xml --data LOG``: ``dynamics.start`` and the console give the file's terms."""
    import json

    from robotcal.apps.cli import main

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobotcalWarning)
        p = _write(tmp_path, "w.xml", mjcf_string(arm))
    log = tmp_path / "log.csv"
    sim = ["simulate", "--model", str(p), "--kind", "torque", "--duration", "3", "--torque-noise", "0.2"]
    assert main([*sim, "--viscous", "0.5", "--coulomb", "0.3", "--out", str(log), "--quiet"]) == 0
    meta = json.loads(next(ln for ln in log.read_text().splitlines() if ln.startswith("# meta: "))[8:])
    assert meta["friction"]["armature_kg_m2"] == pytest.approx(joint_friction(arm)[:, 3].tolist(), rel=TOL, abs=0)
    assert meta["friction"]["coupled_motors"][0]["armature"] == pytest.approx(0.0312345678901, rel=TOL)
    code = main(["dynamics", "--model", str(p), "--data", str(log), "--out", str(tmp_path / "r"), "--decimate", "5"])
    out = capsys.readouterr().out
    assert code == 0 and "Start: the model's link inertials; friction and motor terms at the model's" in out
    dyn = json.loads((tmp_path / "r" / "result.json").read_text())["dynamics"]
    want = {k: v for k, v in (dict(arm.family("friction").values) | dict(arm.family("motor").values)).items() if v}
    want.pop("fo2")  # the MJCF has no offset
    assert dyn["start"]["values"] == pytest.approx(want, rel=TOL, abs=0)
    assert dyn["motor_terms"]["parameters"] == ["Iam6", "fvm6", "fcm6"] and "source" in dyn["motor_terms"]


@pytest.mark.slow  # MuJoCo settles a few poses
def test_a_file_with_dry_friction_still_settles_its_static_poses(tmp_path, arm):
    """A static pose is measured: the kinematic simulator leaves MuJoCo's dry friction out (its soft constraint
    creeps for seconds where it should stick: Menagerie's Sawyer, frictionloss 0.3, did not settle in 5 s) and
    keeps the file's damping and armature; the simulator's meta says so."""
    from robotcal.simulation import Simulator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobotcalWarning)
        back = load_robot(_write(tmp_path, "dry.xml", mjcf_string(arm.with_parameters({"fc2": 3.0, "fc3": 3.0}))))
    assert joint_friction(back)[1, 1] == 3.0  # the file's dry friction is read
    sim = Simulator(back)
    assert np.all(sim.mj_model.dof_frictionloss == 0) and sim.mj_model.dof_armature[1] == pytest.approx(
        joint_friction(back)[1, 3]
    )
    q = np.array([[0.1, -1.0, 1.2, -0.5, 0.4, 0.2], [-0.3, -1.4, 0.9, 0.2, -0.6, 1.0]])
    m = sim.settle(q)  # raised SettleError with the file's frictionloss in the simulator
    assert m.q.shape == q.shape and np.all(np.isfinite(m.position))  # the state it settled at (servo sag: 0.02 rad)
    assert "left out" in m.meta["servo"]["dry_friction"]
