"""Property-based tests: malformed CSV and YAML never give a traceback or a partial result."""

from __future__ import annotations

import contextlib
import io
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from robotcal import forward_kinematics, load_builtin, load_model
from robotcal.apps.cli import main
from robotcal.core import DataError, RobotcalError
from robotcal.io import builtin_path, read_csv

MODEL = load_builtin("kuka-iiwa14")
HEADER = list(MODEL.joint_names) + ["x", "y", "z"]

cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(-3, 3).map(lambda v: f"{v:.6g}"),
    st.sampled_from(["", "nan", "inf", "-inf", "abc", "1e400", "0x10", "1,2", '"3"', " ", "1e-3", "--1"]),
    st.text(max_size=6),
)
rows = st.lists(st.lists(cells, min_size=0, max_size=12), min_size=0, max_size=12)
prefixes = st.sampled_from(["", "# units: length=mm angle=deg\n", "# units: length=furlong\n", "# units:\n", "\ufeff"])


def _csv(prefix: str, header: list[str], body: list[list[str]]) -> str:
    return prefix + ",".join(header) + "\n" + "\n".join(",".join(r) for r in body) + "\n"


@pytest.mark.slow
@settings(max_examples=120, deadline=None)
@given(
    prefix=prefixes,
    body=rows,
    drop=st.booleans(),
    header=st.sampled_from([HEADER, HEADER[:-1], ["a", "b"], HEADER + ["t"]]),
)
def test_csv_reader_never_raises_anything_but_a_robotcal_error(prefix, body, drop, header):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "f.csv"
        p.write_text(_csv(prefix, header, body), encoding="utf-8")
        try:
            data, report = read_csv(p, MODEL, drop_invalid=drop)
        except RobotcalError as e:
            assert str(p) in str(e)
        else:
            assert np.all(np.isfinite(data.q)) and np.all(np.isfinite(data.position))
            assert report.used == len(data) and report.used + len(report.dropped) == report.rows


@pytest.mark.slow
@settings(max_examples=120, deadline=None)
@given(text=st.text(max_size=200))
def test_csv_reader_survives_arbitrary_text(text):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "f.csv"
        p.write_text(text, encoding="utf-8")
        with contextlib.suppress(RobotcalError):  # a clear error is fine; anything else fails the test
            read_csv(p, MODEL)


DOC = yaml.safe_load(builtin_path("paper-arm").read_text())
values = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-10, 10),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=5),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=6,
)


@pytest.mark.slow
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    joint=st.integers(0, 6),
    key=st.sampled_from(
        [
            "theta",
            "d",
            "a",
            "alpha",
            "limits",
            "inertial",
            "type",
            "convention",
            "name",
            "beta",
            "hayati",
            "origin",
            "axis",
        ]
    ),
    value=values,
    top=st.sampled_from([None, "units", "base", "tool", "joints", "name", "as_built", "convention"]),
    top_value=values,
)
def test_yaml_loader_never_raises_anything_but_a_robotcal_error(joint, key, value, top, top_value):
    import copy

    doc = copy.deepcopy(DOC)
    doc["joints"][joint][key] = value
    if top is not None:
        doc[top] = top_value
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.yaml"
        p.write_text(yaml.safe_dump(doc))
        try:
            load_model(p)
        except RobotcalError as e:
            assert str(p) in str(e) or "model" in str(e)


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=300))
def test_yaml_loader_survives_arbitrary_text(text):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.yaml"
        p.write_text(text, encoding="utf-8")
        with contextlib.suppress(RobotcalError):
            load_model(p)


GOOD = np.random.default_rng(0).uniform(-1, 1, size=(30, 7))


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(bad=st.lists(st.tuples(st.integers(0, 29), st.integers(0, 9), cells), min_size=1, max_size=4))
def test_identify_never_leaves_a_partial_result(bad):
    from robotcal import forward_kinematics

    pos = forward_kinematics(MODEL, GOOD)[:, :3, 3]
    body = [[f"{v:.17g}" for v in np.concatenate([q, p])] for q, p in zip(GOOD, pos)]
    for r, c, v in bad:
        body[r][c] = v
    with tempfile.TemporaryDirectory() as d:
        p, out = Path(d) / "f.csv", Path(d) / "out"
        p.write_text(_csv("", HEADER, body))
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = main(
                [
                    "identify",
                    "--model",
                    "kuka-iiwa14",
                    "--data",
                    str(p),
                    "--params",
                    "joint_offsets",
                    "--holdout",
                    "0",
                    "--out",
                    str(out),
                    "--quiet",
                ]
            )
        assert code in (0, 1, 2)
        files = sorted(f.name for f in out.iterdir()) if out.exists() else []
        assert not [f for f in files if f.startswith(".")], files  # no temporary leftovers
        implausible = code == 1 and "nothing was written (--accept-implausible" in err.getvalue()
        if code == 2 or implausible:  # bad input, or a result that must not be trusted: nothing written
            assert "result.json" not in files
        else:
            assert "result.json" in files


# ----------------------------------------------------------------------------- the number grammar

_GRAMMAR = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_DIGITS = ["\u0660", "\u06f0", "\u0966", "\u09e6", "\uff10", "\U0001d7ce"]  # Arabic-Indic ... mathematical bold
_SPACES = ["\u00a0", "\u2003", "\u3000", "\u2009", "\x85"]


@st.composite
def disguised_numbers(draw):
    """Cells that Python's float() reads as a number but that are not plain ASCII decimals."""
    text = draw(st.floats(-3, 3, allow_nan=False).map(lambda v: f"{v:.6g}"))
    how = draw(st.sampled_from(["underscore", "digits", "space", "nonfinite"]))
    if how == "underscore":
        pairs = [k for k in range(1, len(text)) if text[k - 1].isdigit() and text[k].isdigit()]
        assume(pairs)
        k = draw(st.sampled_from(pairs))
        text = text[:k] + "_" + text[k:]
    elif how == "digits":
        zero = draw(st.sampled_from(_DIGITS))
        keep = draw(st.lists(st.booleans(), min_size=len(text), max_size=len(text)))
        text = "".join(chr(ord(zero) + int(c)) if c.isdigit() and not k else c for c, k in zip(text, keep))
    elif how == "space":
        s = draw(st.sampled_from(_SPACES))
        text = draw(st.sampled_from([s + text, text + s, s + text + s]))
    else:
        text = draw(st.sampled_from(["", "+", "-"])) + draw(
            st.sampled_from(["nan", "NaN", "inf", "Inf", "INFINITY", "infinity"])
        )
    float(text)  # the premise: Python would read it
    assume(not _GRAMMAR.fullmatch(text))
    return text


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(cell=disguised_numbers(), row=st.integers(0, 3), column=st.integers(0, len(HEADER) - 1))
def test_float_accepts_it_but_the_grammar_refuses_it(cell, row, column):
    pos = forward_kinematics(MODEL, GOOD[:4])[:, :3, 3]
    body = [[f"{v:.17g}" for v in np.concatenate([q, p])] for q, p in zip(GOOD[:4], pos)]
    body[row][column] = cell
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "f.csv"
        p.write_text(_csv("", HEADER, body), encoding="utf-8")
        with pytest.raises(DataError) as e:
            read_csv(p, MODEL)
        want = "is not finite" if "n" in cell.lower() else "is not a number"
        assert str(e.value).startswith(f"{p}: row {row + 2}: column {HEADER[column]!r}: "), str(e.value)
        assert want in str(e.value), str(e.value)
