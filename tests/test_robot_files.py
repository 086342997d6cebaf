"""Robot description files: chain choice on every command, names, unlimited joints, inertias, bad trees."""

from __future__ import annotations

import time
import warnings
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import random_urdf_model
from robotcal import forward_kinematics, load_builtin
from robotcal.apps.cli import main
from robotcal.core import ModelError, RobotcalError, RobotcalWarning
from robotcal.design import candidate_poses
from robotcal.io import load_model, load_robot, mjcf_xml, read_mjcf, read_urdf, save_model, urdf_string
from robotcal.model import Joint, RobotModel
from robotcal.simulation import Simulator

GRIPPER = """
  <link name="hand"/><link name="finger_a"/><link name="finger_b"/>
  <joint name="hand_mount" type="fixed"><parent link="tool"/><child link="hand"/><origin xyz="0 0 0.05"/></joint>
  <joint name="finger_a_joint" type="prismatic"><parent link="hand"/><child link="finger_a"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
  <joint name="finger_b_joint" type="prismatic"><parent link="hand"/><child link="finger_b"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/><mimic joint="finger_a_joint"/></joint>
</robot>"""


@pytest.fixture()
def ur_gripper(tmp_path):
    """A UR5e as URDF with a two-finger gripper (one finger a mimic) after its tool link."""
    p = tmp_path / "ur_gripper.urdf"
    p.write_text(urdf_string(load_builtin("ur5e")).replace("</robot>", GRIPPER))
    return p


# ------------------------------------------------------------------ chain choice on every command


def _chain_note(path):
    """The model of ``path`` without chain options, and check that one note says which chain was chosen."""
    from robotcal.core import RobotcalNote

    with pytest.warns(RobotcalNote, match=r"chain base_link -> hand \(6 moving joints\): side branch") as rec:
        model = load_robot(path)
    assert len([w for w in rec if issubclass(w.category, RobotcalNote)]) == 1
    return model


def test_every_command_that_takes_a_model_has_the_same_robot_options(capsys):
    for cmd in ("poses", "simulate", "identify", "validate", "demo"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = capsys.readouterr().out
        for flag in ("--model", "--base-link", "--tip-link", "--tip-site", "--repair-inertia"):
            assert flag in text, (cmd, flag)


@pytest.mark.slow
def test_poses_simulate_identify_validate_with_a_tip_link(ur_gripper, tmp_path, capsys):
    chain = ["--model", str(ur_gripper), "--tip-link", "tool"]
    assert (
        main(["poses", *chain, "--count", "12", "--candidates", "300", "--out", str(tmp_path / "p.csv"), "--quiet"])
        == 0
    )
    assert (tmp_path / "p.csv").read_text().splitlines()[2].split(",") == list(load_builtin("ur5e").joint_names)
    assert (
        main(
            [
                "simulate",
                *chain,
                "--poses",
                str(tmp_path / "p.csv"),
                "--errors",
                "1,1",
                "--out",
                str(tmp_path / "m.npz"),
                "--quiet",
            ]
        )
        == 0
    )
    assert main(
        [
            "identify",
            *chain,
            "--data",
            str(tmp_path / "m.npz"),
            "--params",
            "joint_offsets,base,tool",
            "--holdout",
            "0",
            "--out",
            str(tmp_path / "res"),
            "--quiet",
        ]
    ) in (0, 1)
    assert (
        main(["validate", "--result", str(tmp_path / "res"), *chain, "--data", str(tmp_path / "m.npz"), "--quiet"]) == 0
    )
    capsys.readouterr()
    # without the tip link: the chain the tree implies, the fingers (a side branch beside a sibling) left
    # out, and a note that says so with the command line's option
    model = _chain_note(ur_gripper)
    assert [j.name for j in model.joints] == list(load_builtin("ur5e").joint_names)
    assert model.description.endswith("chain base_link -> hand")
    assert main(["poses", "--model", str(ur_gripper), "--count", "5", "--out", str(tmp_path / "q.csv")]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "note:" in err and "'finger_a', 'finger_b' left out" in err and "--tip-link chooses another" in err
    # validate refuses a chain other than the calibrated one
    assert (
        main(
            [
                "validate",
                "--result",
                str(tmp_path / "res"),
                "--model",
                str(ur_gripper),
                "--tip-link",
                "finger_a",
                "--data",
                str(tmp_path / "m.npz"),
            ]
        )
        == 2
    )
    assert "is not the calibrated one" in capsys.readouterr().err


def test_chain_options_are_checked_by_the_one_loader(ur_gripper, tmp_path):
    m = load_robot(ur_gripper, tip_link="tool")
    assert m.joint_names == load_builtin("ur5e").joint_names  # finger joints and their mimic left out
    with pytest.raises(ModelError, match="apply to URDF and MJCF files only"):
        load_robot("ur5e", tip_link="tool")
    with pytest.raises(ModelError, match="tip_site= applies to MJCF"):
        load_robot(ur_gripper, tip_site="tool")
    (tmp_path / "m.xml").write_text(mjcf_xml(m))
    with pytest.raises(ModelError, match="base_link= applies to URDF"):
        load_robot(tmp_path / "m.xml", base_link="base")


# ------------------------------------------------------------------ unlimited joints


def test_continuous_and_rangeless_joints_are_unlimited_and_usable(tmp_path):
    rng = np.random.default_rng(7)
    model = random_urdf_model(rng, 4)
    model = replace(
        model,
        joints=tuple(replace(j, limits=(-np.inf, np.inf)) if i in (0, 3) else j for i, j in enumerate(model.joints)),
    )
    text = urdf_string(model)
    assert text.count('type="continuous"') == 2
    (tmp_path / "c.urdf").write_text(text)
    (tmp_path / "c.xml").write_text(mjcf_xml(model))
    for back in (read_urdf(tmp_path / "c.urdf", tip_link="tool"), read_mjcf(tmp_path / "c.xml", tip_site="tool")):
        assert back.joint_limits[[0, 3]].tolist() == [[-np.inf, np.inf]] * 2
        assert back.joint_limits[1].tolist() == list(model.joints[1].limits)
    pool = candidate_poses(model, 300, seed=1, min_sigma_ratio=0.0)  # unlimited joints drawn within +-pi
    assert np.abs(pool[:, [0, 3]]).max() <= np.pi and np.abs(pool[:, 0]).max() > 2.5
    q = np.array([[np.radians(200), 0.1, -0.2, np.radians(-200)]])  # a valid 200 degree reading
    data = Simulator(model).settle(q)
    assert np.abs(data.q - q).max() < 0.05
    assert np.abs(data.position - forward_kinematics(model, data.q)[:, :3, 3]).max() < 1e-12


# ------------------------------------------------------------------ inertias

BAD_INERTIA = """<robot name="r"><link name="base"/>
  <link name="arm_1_link"><inertial><mass value="{m}"/><inertia ixx="{a}" iyy="{b}" izz="{c}" ixy="{d}" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm_1_link"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm_1_link"/><child link="tip"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1"/></joint>
</robot>"""


@pytest.mark.parametrize(
    "values, problem",
    [
        (dict(m=2, a=0.01, b=0.01, c=0.05, d=0), "violate the triangle inequality"),
        (dict(m=2, a=0.01, b=0.01, c=0.01, d=0.02), "not positive definite"),
        (dict(m=-1, a=0.01, b=0.01, c=0.01, d=0), "mass -1 kg is negative"),
    ],
)
def test_invalid_inertia_names_the_link_or_is_repaired(tmp_path, values, problem):
    p = tmp_path / "r.urdf"
    p.write_text(BAD_INERTIA.format(**values))
    with pytest.raises(
        ModelError, match=rf"link 'arm_1_link': physically invalid inertial: .*{problem}.*repair_inertia=True"
    ):
        read_urdf(p)
    with pytest.warns(RobotcalWarning, match=rf"link 'arm_1_link': .*{problem}"):
        model = read_urdf(p, repair_inertia=True)
    inertial = model.joints[0].inertial
    if values["m"] > 0:
        I = np.array(inertial.inertia)
        e = np.linalg.eigvalsh(np.array([[I[0], I[3], I[4]], [I[3], I[1], I[5]], [I[4], I[5], I[2]]]))
        assert e.min() > 0 and e[0] + e[1] >= e[2] * (1 + 1e-4)  # consistent, with a margin
    else:
        assert inertial is None  # a negative mass: taken as massless
    Simulator(model).settle(np.array([[0.2, -0.3]]))  # MuJoCo accepts it
    assert (
        main(["poses", "--model", str(p), "--count", "3", "--candidates", "50", "--out", str(tmp_path / "q.csv")]) == 2
    )


def test_invalid_mjcf_inertia_names_the_body(tmp_path, capsys):
    p = tmp_path / "b.xml"
    p.write_text(
        '<mujoco><worldbody><body name="upper_arm" pos="0 0 0.1"><joint name="j1" axis="0 0 1" range="-1 1"/>'
        '<inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.5"/><site name="s" pos="0.2 0 0"/>'
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(
        ModelError, match=r"body 'upper_arm': physically invalid inertial \(inertia must satisfy A \+ B >= C"
    ):
        read_mjcf(p, tip_site="s")
    with pytest.warns(RobotcalWarning, match="body 'upper_arm'"):
        m = read_mjcf(p, tip_site="s", repair_inertia=True)
    assert sum(m.joints[0].inertial.inertia[:2]) >= m.joints[0].inertial.inertia[2]
    capsys.readouterr()
    # a kinematic command warns, in the command line's words, and goes on (here: too few poses, exit 2)
    assert main(["poses", "--model", str(p), "--tip-site", "s", "--count", "2", "--out", str(tmp_path / "q.csv")]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "warning:" in err and "body 'upper_arm': physically invalid inertial" in err
    assert (
        "left out, as the kinematics do not use it (a simulation makes it consistent, as --repair-inertia does)" in err
    )
    assert "repair_inertia" not in err and "poses give 6 equations" in err
    main(
        [
            "poses",
            "--model",
            str(p),
            "--tip-site",
            "s",
            "--repair-inertia",
            "--count",
            "2",
            "--candidates",
            "20",
            "--out",
            str(tmp_path / "q.csv"),
        ]
    )
    assert "warning: " in capsys.readouterr().err.replace("\n", " ") and "upper_arm" in err


def test_chain_errors_from_the_cli_name_the_options(capsys, tmp_path):
    assert main(["demo", "--tip-link", "x", "--out", str(tmp_path / "d")]) == 2
    assert "--base-link, --tip-link and --tip-site apply to URDF and MJCF files only" in capsys.readouterr().err


def test_simulator_errors_name_the_link_not_mujocos_body():
    from robotcal.simulation._mujoco import _our_names

    model = replace(random_urdf_model(np.random.default_rng(1), 3))
    model = replace(model, joints=(replace(model.joints[0], link="arm_1_link"),) + model.joints[1:])
    msg = _our_names(
        model, "Error: mass and inertia of moving bodies must be larger than mjMINVAL\nElement name 'link1', id 2"
    )
    assert "link 'arm_1_link' (moved by joint 'u1')" in msg and "'link1'" not in msg
    assert "the link of joint 'u2'" in _our_names(model, "Element name 'link2'")


# ------------------------------------------------------------------ malformed trees


def _urdf(tmp_path, body: str):
    p = tmp_path / "t.urdf"
    p.write_text(f'<robot name="t"><link name="a"/><link name="b"/><link name="c"/>{body}</robot>')
    return p


REV = '<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/>{x}</joint>'


@pytest.mark.parametrize(
    "joints, message",
    [
        ([("j1", "a", "b"), ("j2", "c", "b")], "link 'b' has two parents: joints 'j1' and 'j2'"),
        ([("j1", "a", "b"), ("j2", "b", "c"), ("j3", "c", "b")], "has two parents"),
        ([("j1", "b", "c"), ("j2", "c", "b")], "links .* form a cycle"),
        ([("j1", "a", "a")], "link 'a' is its own parent"),
        ([("j1", "a", "b"), ("j1", "b", "c")], "joint 'j1' is defined twice"),
        ([("j1", "a", "b"), ("j2", "b", "zz")], "child link 'zz' is not a <link> of the file"),
    ],
)
def test_malformed_trees_fail_fast_with_the_name(tmp_path, joints, message):
    p = _urdf(tmp_path, "".join(REV.format(n=n, p=a, c=b, x="") for n, a, b in joints))
    t0 = time.perf_counter()
    with pytest.raises(ModelError, match=message):
        read_urdf(p, base_link="a", tip_link="c")
    assert time.perf_counter() - t0 < 0.5


@pytest.mark.parametrize(
    "origin, message",
    [
        ('xyz="1e300 0 0"', r"joint 'j2' origin xyz: '1e300 0 0' is beyond the accepted magnitude"),
        ('xyz="nan 0 0"', r"joint 'j2' origin xyz: expected 3 finite numbers"),
        ('rpy="0 inf 0"', r"joint 'j2' origin rpy: expected 3 finite numbers"),
        ('xyz="1_0 0 0"', r"joint 'j2' origin xyz: expected 3 numbers"),
    ],
)
def test_out_of_range_origins_name_the_joint(tmp_path, origin, message):
    p = _urdf(
        tmp_path, REV.format(n="j1", p="a", c="b", x="") + REV.format(n="j2", p="b", c="c", x=f"<origin {origin}/>")
    )
    with pytest.raises(ModelError, match=message):
        read_urdf(p)
    assert main(["poses", "--model", str(p), "--count", "2", "--out", str(tmp_path / "q.csv")]) == 2


def test_duplicate_link_names_are_refused(tmp_path):
    p = _urdf(tmp_path, '<link name="b"/>' + REV.format(n="j1", p="a", c="b", x=""))
    with pytest.raises(ModelError, match="link 'b' is defined twice"):
        read_urdf(p)


# ------------------------------------------------------------------ names

AWKWARD = ["Gelenk-ä.1", "j/2:b", "j[3]+(x)", "@j$4%", "関節5", "j;6=*?"]


def test_awkward_names_survive_every_export(tmp_path):
    rng = np.random.default_rng(11)
    model = random_urdf_model(rng, 6, (2,))
    model = replace(
        model, name="Robot ä (v1.2) ;=", joints=tuple(replace(j, name=n) for j, n in zip(model.joints, AWKWARD))
    )
    geometric = [i for i, n in enumerate(model.parameter_names) if n not in model.gain_names]  # URDF has no gains
    phi = model.parameters
    phi[geometric] += rng.normal(0, 1e-3, len(geometric))
    model = model.with_parameters(phi)
    (tmp_path / "a.urdf").write_text(urdf_string(model), encoding="utf-8")
    (tmp_path / "a.xml").write_text(mjcf_xml(model), encoding="utf-8")
    save_model(model, tmp_path / "a.yaml")
    urdf_joints = [j.get("name") for j in ET.parse(tmp_path / "a.urdf").getroot().iter("joint")]
    assert urdf_joints[:6] == AWKWARD and ET.parse(tmp_path / "a.urdf").getroot().attrib == {"name": model.name}
    mjcf = ET.parse(tmp_path / "a.xml").getroot()
    assert [j.get("name") for j in mjcf.iter("joint")] == AWKWARD and mjcf.attrib == {"model": model.name}
    q = rng.uniform(-1, 1, (200, 6)) * np.array([1, 1, 0.4, 1, 1, 1])
    for back in (
        read_urdf(tmp_path / "a.urdf", tip_link="tool"),
        read_mjcf(tmp_path / "a.xml", tip_site="tool"),
        load_model(tmp_path / "a.yaml"),
    ):
        assert back.joint_names == tuple(AWKWARD) and back.name == model.name
        assert np.abs(forward_kinematics(back, q) - forward_kinematics(model, q)).max() < 1e-9


@pytest.mark.parametrize("name", ['a"b', "a'b", "a<b", "a>b", "a&b", "a b", "a,b", "a\tb", "a\x00b", "#a", ""])
def test_refused_names_give_the_error(tmp_path, name):
    with pytest.raises(ModelError, match="name"):
        Joint(name=name, theta=0.0, d=0.0, a=0.1, alpha=0.0)
    if name and "\x00" not in name:
        p = tmp_path / "n.urdf"
        root = ET.Element("robot", name="r")
        for link in ("a", "b"):
            ET.SubElement(root, "link", name=link)
        j = ET.SubElement(root, "joint", name=name, type="revolute")
        ET.SubElement(j, "parent", link="a")
        ET.SubElement(j, "child", link="b")
        p.write_bytes(ET.tostring(root))
        with pytest.raises(ModelError, match=r"joint .*: the name (contains|starts with)"):
            read_urdf(p)


@pytest.mark.parametrize("name", ['r" evil="x', "r<x>", "r&x", "r\x01", "r\tx", "r\nx", ""])
def test_refused_robot_names(name):
    joints = (Joint(name="j", theta=0.0, d=0.0, a=0.1, alpha=0.0),)
    with pytest.raises(ModelError, match="model .*: the name"):
        RobotModel(name=name, joints=joints)
    assert RobotModel(name="my robot v2", joints=joints).name == "my robot v2"  # a space is allowed in a robot name


# ------------------------------------------------------------------ property-based: random trees


def _pick(rng: np.random.Generator, good: list[str], bad: list[str], p_bad: float = 0.08) -> str:
    pool = bad if bad and rng.random() < p_bad else good
    return pool[rng.integers(len(pool))]


@st.composite
def urdf_trees(draw):
    """Random URDFs, mostly trees; a few duplicates, refused names, extra parents, cycles and bad values.

    Hypothesis draws a seed; the tree is built from it with fixed odds, so that most files load
    and every failure path is still reached.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = int(rng.integers(2, 8))
    links = [f"l{i}" for i in range(n)]
    if rng.random() < 0.08:
        links.append(_pick(rng, links, ["x<y", "a b"], 0.5))
    root = ET.Element("robot", name="r")
    for link in links:
        ET.SubElement(root, "link", name=link)
    pairs = [(int(rng.integers(i)), i) for i in range(1, n)]
    pairs += [
        (int(rng.integers(n)), int(rng.integers(n))) for _ in range(int(rng.random() < 0.15) + int(rng.random() < 0.05))
    ]
    nums = ["0", "0.1", "-0.3", "0.25"]
    for k, (a, b) in enumerate(pairs):
        j = ET.SubElement(
            root,
            "joint",
            name=_pick(rng, [f"j{k}"], ["j0", "j 1"], 0.05),
            type=_pick(rng, ["revolute", "continuous", "prismatic", "fixed"], ["floating", "bogus"], 0.04),
        )
        ET.SubElement(j, "parent", link=links[a])
        ET.SubElement(j, "child", link=links[b])
        if rng.random() < 0.7:
            ET.SubElement(
                j,
                "origin",
                xyz=" ".join(_pick(rng, nums, ["1e300", "nan", "2 3", "x", "1_0"], 0.02) for _ in range(3)),
                rpy=" ".join(_pick(rng, nums, ["inf"], 0.01) for _ in range(3)),
            )
        if rng.random() < 0.6:
            ET.SubElement(
                j,
                "limit",
                lower=_pick(rng, ["-1", "-2.5"], ["0", "-1e20", "nan"]),
                upper=_pick(rng, ["1", "2"], ["1e20", "-3"]),
            )
        if rng.random() < 0.15:
            ET.SubElement(
                j, "mimic", joint=f"j{rng.integers(len(pairs) + 1)}", multiplier=_pick(rng, ["-1", "0.5"], ["nan"])
            )
        if rng.random() < 0.7:
            ET.SubElement(j, "axis", xyz=_pick(rng, ["0 0 1", "0 1 0", "1 1 0"], ["0 0 0", "nan 0 0"]))
        if rng.random() < 0.3:
            inertial = ET.SubElement(root.find(f"link[@name='{links[b]}']"), "inertial")
            ET.SubElement(inertial, "mass", value=_pick(rng, ["1", "0"], ["-1"]))
            ET.SubElement(
                inertial,
                "inertia",
                ixx="0.01",
                iyy="0.01",
                izz=_pick(rng, ["0.01"], ["0.05"], 0.2),
                ixy="0",
                ixz="0",
                iyz="0",
            )
    base = None if rng.random() < 0.7 else _pick(rng, links, [])
    tip = None if rng.random() < 0.4 else _pick(rng, links, ["nope"], 0.05)
    return ET.tostring(root), base, tip, bool(rng.random() < 0.5)


@pytest.mark.slow
@settings(max_examples=80, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tree=urdf_trees())
def test_urdf_reader_on_random_trees_returns_a_model_or_a_robotcal_error(tmp_path, tree):
    text, base, tip, repair = tree
    p = tmp_path / "h.urdf"
    p.write_bytes(text)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RobotcalWarning)
            model = read_urdf(p, base_link=base, tip_link=tip, repair_inertia=repair)
    except RobotcalError as e:
        assert "\n" not in str(e).strip()
    else:
        assert isinstance(model, RobotModel) and model.n_joints >= 1
        assert np.all(np.isfinite(forward_kinematics(model, np.zeros(model.n_joints))))


@st.composite
def mjcf_trees(draw):
    """Random nested bodies, mostly one hinge or slide each; a few duplicate names, ball joints,
    invalid inertias, far positions and joint couplings (a seed drawn by hypothesis, fixed odds)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    root = ET.Element("mujoco", model="m")
    ET.SubElement(root, "compiler", angle="radian")
    world = ET.SubElement(
        ET.SubElement(root, "worldbody"), "body", name="top", pos=_pick(rng, ["0 0 0"], ["0 0 1e300"], 0.03)
    )
    stack, joints, sites = [world], [], []
    for k in range(int(rng.integers(0, 8))):
        parent = stack[-1] if rng.random() < 0.8 else stack[int(rng.integers(len(stack)))]
        b = ET.SubElement(
            parent, "body", name=_pick(rng, [f"b{k}"], ["b0"], 0.04), pos=_pick(rng, ["0.1 0 0", "0 0.2 0.1"], [])
        )
        ET.SubElement(
            b, "inertial", pos="0 0 0", mass="1", diaginertia=_pick(rng, ["0.01 0.01 0.01"], ["0.01 0.01 0.05"], 0.05)
        )
        for _ in range(int(rng.choice([0, 1, 1, 1, 1, 1, 2]))):
            attrs = {
                "name": f"j{len(joints)}",
                "type": _pick(rng, ["hinge", "slide"], ["ball"], 0.05),
                "axis": _pick(rng, ["0 0 1", "1 0 0", "0 1 1"], []),
            }
            joints.append(attrs["name"])
            if attrs["type"] != "ball" and rng.random() < 0.5:
                attrs["range"] = _pick(rng, ["-1 1", "0 2"], [])
            ET.SubElement(b, "joint", **attrs)
        if rng.random() < 0.5:
            sites.append(f"s{k}")
            ET.SubElement(b, "site", name=sites[-1])
        stack.append(b)
    if len(joints) >= 2 and rng.random() < 0.3:
        j1, j2 = rng.choice(joints, 2, replace=False)
        ET.SubElement(
            ET.SubElement(root, "equality"),
            "joint",
            joint1=str(j1),
            joint2=str(j2),
            polycoef=_pick(rng, ["0 1 0 0 0", "0.1 -2 0 0 0"], ["0 1 1 0 0"], 0.2),
        )
    site = _pick(rng, sites, ["nosite"], 0.05) if sites and rng.random() < 0.7 else None
    return ET.tostring(root), site, bool(rng.random() < 0.5)


@pytest.mark.slow
@settings(max_examples=60, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tree=mjcf_trees())
def test_mjcf_reader_on_random_trees_returns_a_model_or_a_robotcal_error(tmp_path, tree):
    text, site, repair = tree
    p = tmp_path / "h.xml"
    p.write_bytes(text)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RobotcalWarning)
            model = read_mjcf(p, tip_site=site, repair_inertia=repair)
    except RobotcalError as e:
        assert "\n" not in str(e).strip()
    else:
        assert isinstance(model, RobotModel)
        assert np.all(np.isfinite(forward_kinematics(model, np.zeros(model.n_joints))))


def test_cli_chain_errors_keep_link_names_that_look_like_parameters(tmp_path, capsys):
    """Only ``base_link=`` (the keyword) becomes ``--base-link``: a link or file named base_link stays."""
    from robotcal.apps.cli import main

    f = tmp_path / "base_link.urdf"
    f.write_text(
        '<robot name="r"><link name="root"/><link name="l1"/>'
        '<joint name="j1" type="revolute"><parent link="root"/><child link="l1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint></robot>'
    )
    code = main(
        ["poses", "--model", str(f), "--base-link", "base_link", "--count", "5", "--out", str(tmp_path / "p.csv")]
    )
    err = capsys.readouterr().err
    assert code == 2 and "base_link.urdf" in err and "'base_link'" in err and "--base-link" in err, err


def test_a_half_open_joint_range_survives_export(tmp_path):
    """A joint limited at one end only keeps that end through URDF and MJCF, and in the simulator."""
    import math
    from dataclasses import replace

    from robotcal import load_builtin
    from robotcal.io import mjcf_xml, read_mjcf, read_urdf, urdf_string
    from robotcal.simulation import Simulator

    model = load_builtin("ur5e")
    joints = list(model.joints)
    joints[1] = replace(joints[1], limits=(-1.0, math.inf))
    model = replace(model, joints=tuple(joints))
    (tmp_path / "m.urdf").write_text(urdf_string(model))
    (tmp_path / "m.xml").write_text(mjcf_xml(model))
    for back in (read_urdf(tmp_path / "m.urdf"), read_mjcf(tmp_path / "m.xml")):
        assert back.joint_limits[1, 0] == -1.0 and back.joint_limits[1, 1] == math.inf
    m = Simulator(model).mj_model
    assert m.jnt_limited[1] and m.jnt_range[1, 0] == -1.0
