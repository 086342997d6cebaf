"""A light ``import robotcal`` and a core install without MuJoCo and matplotlib (issue 15, point 4).

What an import loads is asserted in a fresh interpreter. The missing extras are simulated by
blocking their import in a subprocess (``sys.modules['mujoco'] = None``): the command that needs
one exits 2 naming the extra, and the library raises :class:`MissingExtraError`.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.special
import scipy.stats

from conftest import measure, perturbed
from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.design import candidate_poses
from robotcal.identification._problem import _chi
from robotcal.io import write_native

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "robotcal"
SUBPACKAGES = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file())
HEAVY = ("mujoco", "matplotlib", "scipy.stats")
ENTRY = "from robotcal.apps._entry import main; sys.exit(main())"


def _python(code: str, *args: str, block: tuple[str, ...] = (), cwd: Path | None = None):
    """Run ``code`` in a fresh interpreter, with the modules in ``block`` made unimportable."""
    prelude = "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in block)
    return subprocess.run(
        [sys.executable, "-c", prelude + code, *args], capture_output=True, text=True, timeout=300, cwd=cwd
    )


def _loaded(code: str) -> set[str]:
    run = _python(code + "\nimport json; print(json.dumps(sorted(sys.modules)))")
    assert run.returncode == 0, run.stderr
    return set(json.loads(run.stdout.splitlines()[-1]))


def _heavy(modules: set[str]) -> set[str]:
    return {m for m in modules if any(m == h or m.startswith(h + ".") for h in HEAVY)}


def test_import_robotcal_loads_nothing_heavy():
    loaded = _loaded("import robotcal")
    assert _heavy(loaded) == set()
    assert "numpy" not in loaded and "scipy" not in loaded  # the facade is lazy: nothing until a name is used


@pytest.mark.slow
def test_every_top_level_name_works_without_mujoco_matplotlib_or_scipy_stats():
    loaded = _loaded("import robotcal\nfor n in robotcal.__all__: getattr(robotcal, n)")
    assert _heavy(loaded) == set()
    assert {"robotcal.identification._solve", "robotcal.workflow._calibrate", "numpy", "scipy.linalg"} <= loaded


@pytest.mark.slow
def test_identification_and_the_readers_load_no_rotation_or_optimizer():
    """scipy.spatial.transform and scipy.optimize take a third of a second to import: only
    orientation data, random planes and the prior's fallback import them, when they need them."""
    loaded = _loaded("import robotcal\nfor n in robotcal.__all__: getattr(robotcal, n)")
    assert {m for m in loaded if m.startswith(("scipy.spatial", "scipy.optimize"))} == set()


def test_the_command_line_imports_light():
    """``robotcal --help`` needs argparse only: numpy, rich and the library load inside the commands."""
    loaded = _loaded("import robotcal.apps.cli")
    assert _heavy(loaded) == set()
    for name in ("numpy", "scipy", "rich", "yaml", "robotcal.identification", "robotcal.workflow"):
        assert name not in loaded, name


def test_help_runs_without_numpy():
    run = _python("import sys\nsys.modules['numpy'] = None\n" + ENTRY, "identify", "--help")
    assert run.returncode == 0, run.stderr
    assert "--model" in run.stdout and "--data" in run.stdout


EXTRA_MODULES = (
    "robotcal.io._mjcf",
    "robotcal.io._mjcf_writer",
    "robotcal.simulation._mujoco",
    "robotcal.simulation._contacts",
    "robotcal.simulation._hold",
    "robotcal.simulation._torques",
    "robotcal.simulation._study",
    "robotcal.workflow._dynamics",
)
"""The modules that are MuJoCo's (the simulation's contacts and study run the simulator, and so does the
simulated dynamics case of ``workflow._dynamics``); ``report`` is matplotlib's."""


@pytest.mark.slow
def test_subpackage_names_load_no_extra_unless_they_are_the_extras():
    """Every public name of every subpackage, in one interpreter, except the extras' own modules."""
    light = {
        name: sorted(
            n for n, module in _typing_names(PACKAGE / name / "__init__.py").items() if module not in EXTRA_MODULES
        )
        for name in SUBPACKAGES
        if name != "report"
    }
    loaded = _loaded(
        f"import importlib\nfor p, names in {light!r}.items():\n    [getattr(importlib.import_module('robotcal.' + p), n) for n in names]"
    )
    assert _heavy(loaded) == set()
    assert sum(map(len, light.values())) > 150 and "robotcal.workflow._bundle" in loaded


def _typing_names(init: Path) -> dict[str, str]:
    tree = ast.parse(init.read_text(encoding="utf-8"))
    names = {}
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for stmt in node.body:
                if isinstance(stmt, ast.ImportFrom):
                    names.update({a.asname or a.name: stmt.module for a in stmt.names})
    return names


FACADES = ["robotcal"] + [f"robotcal.{s}" for s in SUBPACKAGES if s != "apps"]


@pytest.mark.slow
def test_lazy_facades_list_and_resolve_every_public_name():
    declared = {name: _typing_names(PACKAGE.parent / Path(*name.split(".")) / "__init__.py") for name in FACADES}
    code = f"""
import importlib, json
got = {{}}
for name, declared in {declared!r}.items():
    p = importlib.import_module(name)
    listed = dir(p)  # before the package's names are used
    same = [n for n in p.__all__ if getattr(p, n) is getattr(importlib.import_module(declared[n]), n)]
    try:
        p.no_such_name
        missing = None
    except AttributeError as e:
        missing = str(e)
    got[name] = {{"all": p.__all__, "dir": listed, "same": same, "missing": missing}}
print(json.dumps(got))
"""
    run = _python(code)
    assert run.returncode == 0, run.stderr
    for name, got in json.loads(run.stdout).items():
        assert set(got["all"]) == set(declared[name]), name  # __all__ and the TYPE_CHECKING imports agree
        assert set(got["all"]) <= set(got["dir"]), name  # dir() is complete before anything is imported
        assert sorted(got["same"]) == sorted(got["all"]), name  # each name is its module's object
        assert got["missing"] == f"module {name!r} has no attribute 'no_such_name'"


def test_chi_quantile_from_scipy_special_equals_scipy_stats():
    qs = [1e-9, 1e-6, 0.01, 0.25, 0.5, 0.75, 0.9, 0.95, 0.975, 0.99, 0.999, 1 - 1e-9]
    dofs = [1, 2, 3, 4, 5, 6, 7, 9, 12, 30, 100, 1000]
    ours = np.array([[_chi(q, d) for d in dofs] for q in qs])
    ref = np.sqrt(scipy.stats.chi2.ppf(np.array(qs)[:, None], np.array(dofs)[None, :]))
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=0)
    assert abs(_chi(0.5, 3) - 1.5381722544550522) < 1e-12  # the chi median of a 3-D residual


@pytest.mark.slow
def test_interval_quantiles_from_scipy_special_and_no_scipy_stats_in_a_comparison():
    """The held-out intervals take t and normal quantiles from scipy.special (scipy.stats costs 0.7 s of
    every identify and validate); the interval equals the one of scipy.stats' quantiles, bit for bit."""
    code = (
        "import sys, numpy as np; from robotcal.validation import compare_errors\n"
        "rng = np.random.default_rng(0)\n"
        "for n in (8, 30, 500):\n"
        "    c = compare_errors(rng.normal(0, 1e-3, (n, 3)), rng.normal(0, 5e-4, (n, 3)), seed=1)\n"
        "    print(c['before_mm']['rms_ci95'], c['after_mm']['rms_ci95'], c['difference_mm']['ci95'])\n"
        "print('scipy.stats' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[3] == "False"
    np.testing.assert_array_equal(
        [float(scipy.stats.t.ppf(0.975, d)) for d in (7, 29, 499)],
        [float(scipy.special.stdtrit(d, 0.975)) for d in (7, 29, 499)],
    )
    assert float(scipy.stats.norm.ppf(0.975)) == float(scipy.special.ndtri(0.975))


@pytest.fixture(scope="module")
def data_file(tmp_path_factory) -> Path:
    model = load_builtin("ur5e")
    data = measure(perturbed(model, np.random.default_rng(1)), candidate_poses(model, 20, seed=2), 5e-5, 3)
    path = tmp_path_factory.mktemp("light") / "m.npz"
    write_native(path, data, model)
    return path


def _identify_args(data: Path, out: Path) -> list[str]:
    """One fit of named parameters (`auto` would cross-validate: 45 fits that no check here needs)."""
    return ["identify", "--model", "ur5e", "--data", str(data), "--params", "all", "--out", str(out), "--quiet"]


@pytest.fixture(scope="module")
def full_result(data_file) -> Path:
    """The result folder of the full install (in this process: MuJoCo and matplotlib are here)."""
    out = data_file.parent / "full"
    assert main(_identify_args(data_file, out)) == 0
    return out


@pytest.mark.slow
def test_simulate_without_mujoco_exits_2_naming_the_extra(tmp_path):
    run = _python(ENTRY, "simulate", "--model", "ur5e", "--out", str(tmp_path / "s.csv"), block=("mujoco",))
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert "MuJoCo" in run.stderr and "pip install 'robotcal[sim]'" in run.stderr
    assert not (tmp_path / "s.csv").exists()


@pytest.mark.slow
@pytest.mark.parametrize("blocked", ["mujoco", "matplotlib"])
def test_demo_without_an_extra_names_all(tmp_path, blocked):
    run = _python(ENTRY, "demo", "--out", str(tmp_path / "d"), block=(blocked,))
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.count("\n") == 1 and "pip install 'robotcal[all]'" in run.stderr
    assert not (tmp_path / "d").exists()


@pytest.mark.slow
def test_library_raises_missing_extra_as_import_error(tmp_path):
    code = """
from robotcal import load_robot
from robotcal.core import MissingExtraError, RobotcalError
out = []
for call in (lambda: load_robot(sys.argv[1]), lambda: __import__('robotcal.simulation').simulation.Simulator,
             lambda: __import__('robotcal.report').report.write_report):
    try:
        call()
        out.append('no error')
    except MissingExtraError as e:
        out.append((isinstance(e, ImportError), isinstance(e, RobotcalError), e.name, e.extra, str(e)))
import json; print(json.dumps(out))
"""
    xml = tmp_path / "arm.xml"
    xml.write_text("<mujoco/>")
    run = _python(code, str(xml), block=("mujoco", "matplotlib"))
    assert run.returncode == 0, run.stderr
    (mj, mj_sim, mpl) = json.loads(run.stdout)
    assert mj[:4] == [True, True, "mujoco", "sim"] and "pip install 'robotcal[sim]'" in mj[4]
    assert mj_sim[:4] == [True, True, "mujoco", "sim"]
    assert mpl[:4] == [True, True, "matplotlib", "report"] and "pip install 'robotcal[report]'" in mpl[4]


@pytest.mark.pipeline  # identify, validate and report in subprocesses: not in make test-fast
def test_identify_without_extras_writes_the_result_without_calibrated_xml(tmp_path, data_file, full_result):
    full, core = full_result, tmp_path / "core"
    run = _python(ENTRY, *_identify_args(data_file, core), block=("mujoco", "matplotlib"))
    assert run.returncode == 0, run.stderr
    assert sorted(os.listdir(full)) == sorted(os.listdir(core) + ["calibrated.xml"])
    for name in ("calibrated.yaml", "frames_only.yaml", "calibrated.urdf", "report_data.npz"):
        assert (full / name).read_bytes() == (core / name).read_bytes(), name  # the same calibration
    s_full, s_core = (json.loads((d / "result.json").read_text()) for d in (full, core))
    said = [w for w in s_core["warnings"] if w not in s_full["warnings"]]
    assert len(said) == 1 and "calibrated.xml is not written" in said[0] and "robotcal[sim]" in said[0]
    assert s_core["files"] == [f for f in s_full["files"] if f != "calibrated.xml"]
    assert "calibrated.xml" not in json.loads((core / "manifest.json").read_text())["files"]
    # the folder is a valid result: validate and (with matplotlib) report read it
    val = _python(ENTRY, "validate", "--result", str(core), "--data", str(data_file), "--quiet", block=("mujoco",))
    assert val.returncode == 0, val.stderr
    rep = _python(ENTRY, "report", str(core), block=("mujoco",))
    assert rep.returncode == 0, rep.stderr
    assert "calibrated.xml is not written" in (core / "report.html").read_text()


@pytest.mark.slow
def test_report_without_matplotlib_refuses_naming_the_extra(full_result):
    out = full_result
    before = sorted(os.listdir(out))
    run = _python(ENTRY, "report", str(out), block=("matplotlib",))
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.count("\n") == 1 and "pip install 'robotcal[report]'" in run.stderr
    assert sorted(os.listdir(out)) == before  # no report.html, nothing else touched


def test_the_core_install_and_the_extras():
    import tomllib

    root = PACKAGE.parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    names = {re.split(r"[<>=!~ \[]", d)[0].lower() for d in project["dependencies"]}
    assert names == {"numpy", "scipy", "pyyaml", "defusedxml", "rich", "threadpoolctl"}
    extras = project["optional-dependencies"]
    assert extras["sim"] == ["mujoco==4.0.1"] and [d.split(">")[0] for d in extras["report"]] == ["matplotlib"]
    assert extras["all"] == ["robotcal[sim,report]"] and {"test", "dev"} <= set(extras)
    assert project["scripts"] == {"robotcal": "robotcal.apps._entry:main"}
    makefile = (root / "Makefile").read_text(encoding="utf-8")
    assert "pip install --quiet -e '.[all]'" in makefile and "pip install --quiet -e '.[all,test,dev]'" in makefile
