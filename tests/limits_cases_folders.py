"""The result-folder cases of the "Limits and safety" table (docs/limits.md), run by tests/test_folders.py.

Each case is a dict with the keys of every ``tests/limits_cases_*.py`` module, which
``docs/gen_limits.py`` turns into the table:

* ``id``: the test id;
* ``input``: what the user did, one short sentence;
* ``outcome``: ``"refused"``, ``"warned"``, ``"untrusted"`` (a result folder refused as input)
  or ``"interrupted"``;
* ``exit``: the command line's exit status;
* ``message``: a substring of the one line the command prints (an error, a note).

and, for tests/test_folders.py only: ``setup(ctx)``, which builds the situation in ``ctx.tmp``
(``ctx.result`` is a fresh copy of a result folder, ``ctx.data`` a measurement file) and returns
the command line; optionally ``check(ctx)``, what must hold afterwards (the user's file is
still there); ``lock`` (another process holds the folder's lock meanwhile); ``interrupt``
(Ctrl-C at that file write); ``python``, the substring of the library's error where it differs
(``force=True`` for ``--force``); or, instead of ``setup``, ``tamper(folder, name)`` and
``files``: the tamper is applied to each of these files of a result folder in turn, and
``validate`` and ``report`` must both refuse it in under a second.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from robotcal.io._files import sha256

RESULT = (
    "result.json",
    "calibrated.yaml",
    "frames_only.yaml",
    "calibrated.urdf",
    "calibrated.xml",
    "report_data.npz",
    "manifest.json",
)
"""Every file of a result folder (the tamper cases are applied to each)."""
DATA = RESULT[:-1]
"""The files that the manifest lists."""


def identify(ctx: Any, out: Path | str, *more: str) -> list[str]:
    """The identify command line into ``out``."""
    return [
        "identify",
        "--model",
        "ur5e",
        "--data",
        str(ctx.data),
        "--params",
        "joint_offsets,base,tool",
        "--out",
        str(out),
        "--quiet",
        *more,
    ]


def rehash(folder: Path) -> None:
    """Make the manifest match the folder's files again (a tamper that a hash cannot catch)."""
    m = json.loads((folder / "manifest.json").read_text())
    for name in m["files"]:
        data = (folder / name).read_bytes()
        m["files"][name] = {"bytes": len(data), "sha256": sha256(data)}
    (folder / "manifest.json").write_text(json.dumps(m))


def edit_manifest(folder: Path, **files: Any) -> None:
    m = json.loads((folder / "manifest.json").read_text())
    m["files"].update(files)
    (folder / "manifest.json").write_text(json.dumps(m))


def _entry(path: str) -> dict[str, Any]:
    data = Path(path).read_bytes()
    return {"bytes": len(data), "sha256": sha256(data)}


# --------------------------------------------------------------------------- tampers: (folder, name) -> None


def _renamed(f: Path, n: str) -> None:
    (f / n).rename(f / f"{n}.bak")


def _truncated(f: Path, n: str) -> None:
    p = f / n
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _directory(f: Path, n: str) -> None:
    (f / n).unlink()
    (f / n).mkdir()


def _fifo(f: Path, n: str) -> None:
    (f / n).unlink()
    os.mkfifo(f / n)


def _link_out(f: Path, n: str) -> None:
    outside = f.parent / f"outside-{n}"
    shutil.copy(f / n, outside)  # the same bytes, so that only the link is wrong
    (f / n).unlink()
    (f / n).symlink_to(outside)


def _list(f: Path, n: str) -> None:
    (f / n).write_text("[1, 2, 3]\n")


def _rehashed_list(f: Path, n: str) -> None:
    _list(f, n)
    rehash(f)  # the hash matches: the file's own schema must refuse it


def _huge(f: Path, n: str) -> None:
    with open(f / n, "r+b") as fh:
        fh.truncate(600 * 2**20)  # sparse: larger than every limit, costs no disk


CASES: list[dict[str, Any]] = [
    # ------------------------------------------------------------------ --force and the user's files
    {
        "id": "force-user-file",
        "input": "identify --force into a result folder that also holds a file of the user's",
        "outcome": "refused",
        "exit": 2,
        "message": "which robotcal did not write; a folder with other files is never replaced, not even with --force",
        "python": "not even with force=True",
        "setup": lambda ctx: (
            ctx.result.joinpath("notes.txt").write_text("precious"),
            identify(ctx, ctx.result, "--force"),
        )[1],
        "check": lambda ctx: ctx.result.joinpath("notes.txt").read_text() == "precious",
    },
    {
        "id": "force-result-json-only",
        "input": "identify --force into a folder of the user's that holds a file named result.json",
        "outcome": "refused",
        "exit": 2,
        "message": "is not a complete robotcal result",
        "setup": lambda ctx: (
            ctx.tmp.joinpath("mine").mkdir(),
            ctx.tmp.joinpath("mine", "result.json").write_text("{}"),
            ctx.tmp.joinpath("mine", "data.csv").write_text("1,2"),
            identify(ctx, ctx.tmp / "mine", "--force"),
        )[-1],
        "check": lambda ctx: sorted(p.name for p in (ctx.tmp / "mine").iterdir()) == ["data.csv", "result.json"],
    },
    {
        "id": "force-foreign-report",
        "input": "identify --force into a result folder whose report.html the user wrote",
        "outcome": "refused",
        "exit": 2,
        "message": "holds report.html, which robotcal did not write",
        "setup": lambda ctx: (
            ctx.result.joinpath("report.html").write_text("<html>my own notes</html>"),
            identify(ctx, ctx.result, "--force"),
        )[-1],
        "check": lambda ctx: ctx.result.joinpath("report.html").read_text() == "<html>my own notes</html>",
    },
    {
        "id": "result-without-force",
        "input": "identify into a folder that holds a result, without --force",
        "outcome": "refused",
        "exit": 2,
        "message": "holds a result already; pass --force to replace it",
        "python": "pass force=True to replace it",
        "setup": lambda ctx: identify(ctx, ctx.result),
    },
    {
        "id": "not-empty",
        "input": "identify into a folder that holds other files only",
        "outcome": "refused",
        "exit": 2,
        "message": "is not empty and holds no robotcal result (a.txt)",
        "setup": lambda ctx: (
            ctx.tmp.joinpath("other").mkdir(),
            ctx.tmp.joinpath("other", "a.txt").write_text("x"),
            identify(ctx, ctx.tmp / "other", "--force"),
        )[-1],
    },
    # ------------------------------------------------------------------ checks before work
    {
        "id": "out-is-file",
        "input": "identify --out naming an existing file",
        "outcome": "refused",
        "exit": 2,
        "message": "afile: exists and is a file, not a folder",
        "setup": lambda ctx: (ctx.tmp.joinpath("afile").write_text("x"), identify(ctx, ctx.tmp / "afile"))[-1],
    },
    {
        "id": "out-below-file",
        "input": "identify --out below a file (afile/res)",
        "outcome": "refused",
        "exit": 2,
        "message": "cannot be made: ",
        "setup": lambda ctx: (
            ctx.tmp.joinpath("afile").write_text("x"),
            identify(ctx, ctx.tmp / "afile" / "sub" / "res"),
        )[-1],
    },
    {
        "id": "out-dangling-link",
        "input": "identify --out naming a link to nothing",
        "outcome": "refused",
        "exit": 2,
        "message": "is a dangling link",
        "setup": lambda ctx: (ctx.tmp.joinpath("ln").symlink_to(ctx.tmp / "gone"), identify(ctx, ctx.tmp / "ln"))[-1],
        "check": lambda ctx: not (ctx.tmp / "gone").exists(),
    },
    {
        "id": "out-read-only-parent",
        "input": "identify --out inside a read-only folder",
        "outcome": "refused",
        "exit": 2,
        "message": "is read-only",
        "setup": lambda ctx: (ctx.tmp.joinpath("ro").mkdir(mode=0o555), identify(ctx, ctx.tmp / "ro" / "res"))[-1],
    },
    {
        "id": "out-locked",
        "input": "identify into a folder that another robotcal run is writing",
        "outcome": "refused",
        "exit": 2,
        "message": "another robotcal run is writing this folder (lock ",
        "lock": True,
        "setup": lambda ctx: identify(ctx, ctx.result, "--force"),
    },
    {
        "id": "validate-out-below-file",
        "input": "validate --out below a file",
        "outcome": "refused",
        "exit": 2,
        "message": "validation.json: cannot be made: ",
        "setup": lambda ctx: (
            ctx.tmp.joinpath("afile").write_text("x"),
            ["validate", "--result", str(ctx.result), "--data", str(ctx.data), "--out", str(ctx.tmp / "afile" / "v")],
        )[-1],
    },
    {
        "id": "report-over-users-file",
        "input": "report into a result folder whose report.html the user wrote",
        "outcome": "refused",
        "exit": 2,
        "message": "report.html: exists and robotcal did not write it; it is never replaced",
        "setup": lambda ctx: (
            ctx.result.joinpath("report.html").write_text("<p>mine</p>"),
            ["report", str(ctx.result)],
        )[-1],
        "check": lambda ctx: ctx.result.joinpath("report.html").read_text() == "<p>mine</p>",
    },
    {
        "id": "validate-over-users-file",
        "input": "validate into a folder whose validation.json the user wrote",
        "outcome": "refused",
        "exit": 2,
        "message": "validation.json: exists and robotcal did not write it",
        "setup": lambda ctx: (
            ctx.result.joinpath("validation.json").write_text("{}"),
            ["validate", "--result", str(ctx.result), "--data", str(ctx.data)],
        )[-1],
        "check": lambda ctx: ctx.result.joinpath("validation.json").read_text() == "{}",
    },
    {
        "id": "simulate-out-is-folder",
        "input": "simulate --out naming a folder",
        "outcome": "refused",
        "exit": 2,
        "message": "is a folder, not a file",
        "setup": lambda ctx: ["simulate", "--model", "ur5e", "--random", "5", "--out", str(ctx.result)],
    },
    {
        "id": "simulate-truth-below-file",
        "input": "simulate --truth below a file",
        "outcome": "refused",
        "exit": 2,
        "message": "cannot be made: ",
        "setup": lambda ctx: (
            ctx.tmp.joinpath("afile").write_text("x"),
            [
                "simulate",
                "--model",
                "ur5e",
                "--random",
                "5",
                "--out",
                str(ctx.tmp / "m.npz"),
                "--truth",
                str(ctx.tmp / "afile" / "t.yaml"),
            ],
        )[-1],
    },
    {
        "id": "stale-temporary",
        "input": "identify --force into a folder beside a temporary folder left by a killed run",
        "outcome": "warned",
        "exit": 0,
        "message": "a temporary folder left by an interrupted robotcal run",
        "setup": lambda ctx: (
            ctx.result.parent.joinpath(f".{ctx.result.name}.tmp-killed").mkdir(),
            ctx.result.parent.joinpath(f".{ctx.result.name}.tmp-killed", "result.json").write_text("{"),
            [a for a in identify(ctx, ctx.result, "--force") if a != "--quiet"],
        )[-1],
        "check": lambda ctx: not ctx.result.parent.joinpath(f".{ctx.result.name}.tmp-killed").exists(),
    },
    {
        "id": "stale-temporary-file",
        "input": "report into a result folder holding the temporary file of a killed report",
        "outcome": "warned",
        "exit": 0,
        "message": "a temporary file left by an interrupted robotcal run",
        "setup": lambda ctx: (
            ctx.result.joinpath(".report.html.k1ll3d.tmp").write_text("<html>"),
            ["report", str(ctx.result)],
        )[-1],
        "check": lambda ctx: sorted(p.name for p in ctx.result.iterdir() if p.name.startswith(".")) == [],
    },
    {
        "id": "stale-temporary-file-force",
        "input": "identify --force into a result folder holding the temporary file of a killed validate",
        "outcome": "warned",
        "exit": 0,
        "message": "a temporary file left by an interrupted robotcal run",
        "setup": lambda ctx: (
            ctx.result.joinpath(".validation.json.k1ll3d.tmp").write_text("{"),
            [a for a in identify(ctx, ctx.result, "--force") if a != "--quiet"],
        )[-1],
        "check": lambda ctx: sorted(p.name for p in ctx.result.iterdir() if p.name.startswith(".")) == [],
    },
    {
        "id": "interrupted-while-writing",
        "input": "Ctrl-C while identify writes the result folder",
        "outcome": "interrupted",
        "exit": 130,
        "message": "robotcal: interrupted",
        "interrupt": 3,
        "setup": lambda ctx: identify(ctx, ctx.result, "--force"),
    },
    # ------------------------------------------------------------------ the result folder as untrusted input
    *(
        {
            "id": f"tamper-{name}",
            "input": f"validate or report a result whose {which} is {what}",
            "outcome": "untrusted",
            "exit": 2,
            "message": msg,
            "files": files,
            "tamper": kind,
        }
        for name, which, files, what, kind, msg in (
            ("renamed", "file (any of 7)", RESULT, "renamed", _renamed, "is missing"),
            ("directory", "file (any of 7)", RESULT, "replaced by a directory", _directory, "not a regular file"),
            ("fifo", "file (any of 7)", RESULT, "replaced by a FIFO", _fifo, "not a regular file"),
            ("link", "file (any of 7)", RESULT, "a link out of the folder", _link_out, "is a symbolic link"),
            ("truncated", "data file (any of 6)", DATA, "truncated", _truncated, "does not match its manifest entry"),
            ("list", "data file (any of 6)", DATA, "replaced by a JSON list", _list, "does not match its manifest"),
            ("huge", "data file (any of 6)", DATA, "a huge file (600 MB)", _huge, "does not match its manifest entry"),
            (
                "manifest-truncated",
                "manifest",
                ("manifest.json",),
                "truncated",
                _truncated,
                "manifest.json: not valid JSON",
            ),
            (
                "manifest-list",
                "manifest",
                ("manifest.json",),
                "a JSON list",
                _list,
                "manifest.json: not a robotcal result manifest",
            ),
            (
                "manifest-huge",
                "manifest",
                ("manifest.json",),
                "a huge file (600 MB)",
                _huge,
                "more than the limit of 1048576 bytes",
            ),
            (
                "rehashed-npz",
                "report_data.npz",
                ("report_data.npz",),
                "a JSON list, re-hashed",
                _rehashed_list,
                "report_data.npz: not a readable .npz file",
            ),
            (
                "rehashed-yaml",
                "robot YAML (calibrated, frames only)",
                ("calibrated.yaml", "frames_only.yaml"),
                "a list, re-hashed",
                _rehashed_list,
                "expected a mapping at the top level",
            ),
        )
    ),
    {
        "id": "manifest-absolute-name",
        "input": "report a result whose manifest lists /etc/hostname with its right hash",
        "outcome": "untrusted",
        "exit": 2,
        "message": "manifest.json: entry '/etc/hostname': is not a plain file name inside the folder",
        "setup": lambda ctx: (
            edit_manifest(ctx.result, **{"/etc/hostname": _entry("/etc/hostname")}),
            ["report", str(ctx.result)],
        )[-1],
    },
    {
        "id": "manifest-dev-zero",
        "input": "report a result whose manifest lists /dev/zero",
        "outcome": "untrusted",
        "exit": 2,
        "message": "entry '/dev/zero': is not a plain file name",
        "setup": lambda ctx: (
            edit_manifest(ctx.result, **{"/dev/zero": {"bytes": 2**31, "sha256": "0" * 64}}),
            ["report", str(ctx.result)],
        )[-1],
    },
    {
        "id": "manifest-dotdot",
        "input": "validate a result whose manifest lists ../secret",
        "outcome": "untrusted",
        "exit": 2,
        "message": "entry '../secret': is not a plain file name",
        "setup": lambda ctx: (
            ctx.tmp.joinpath("secret").write_text("s"),
            edit_manifest(ctx.result, **{"../secret": _entry(str(ctx.tmp / "secret"))}),
            ["validate", "--result", str(ctx.result), "--data", str(ctx.data)],
        )[-1],
    },
    {
        "id": "manifest-entry-string",
        "input": "report a result whose manifest entry is a string",
        "outcome": "untrusted",
        "exit": 2,
        "message": 'entry result.json: not an object with "bytes" and "sha256"',
        "setup": lambda ctx: (edit_manifest(ctx.result, **{"result.json": "ok"}), ["report", str(ctx.result)])[-1],
    },
    {
        "id": "manifest-link-dev-zero",
        "input": "report a result whose manifest.json links to /dev/zero",
        "outcome": "untrusted",
        "exit": 2,
        "message": "manifest.json: is a symbolic link",
        "setup": lambda ctx: (
            ctx.result.joinpath("manifest.json").unlink(),
            ctx.result.joinpath("manifest.json").symlink_to("/dev/zero"),
            ["report", str(ctx.result)],
        )[-1],
    },
    {
        "id": "manifest-duplicate-key",
        "input": "report a result whose manifest names a file twice",
        "outcome": "untrusted",
        "exit": 2,
        "message": "manifest.json: not valid JSON (key 'result.json' appears twice)",
        "setup": lambda ctx: (
            ctx.result.joinpath("manifest.json").write_text(
                ctx.result.joinpath("manifest.json")
                .read_text()
                .replace('"files": {', '"files": {"result.json": 1, ', 1)
            ),
            ["report", str(ctx.result)],
        )[-1],
    },
    {
        "id": "result-json-list",
        "input": "report a result whose result.json is [1,2,3], the manifest re-hashed",
        "outcome": "untrusted",
        "exit": 2,
        "message": "result.json: not a robotcal result (a JSON list, not an object)",
        "setup": lambda ctx: (
            ctx.result.joinpath("result.json").write_text("[1,2,3]"),
            rehash(ctx.result),
            ["report", str(ctx.result)],
        )[-1],
    },
    {
        "id": "result-json-field",
        "input": "validate a result whose result.json has a field of the wrong type, re-hashed",
        "outcome": "untrusted",
        "exit": 2,
        "message": "result.json: field 'holdout' is str, not an object",
        "setup": lambda ctx: (
            ctx.result.joinpath("result.json").write_text(
                json.dumps({**json.loads(ctx.result.joinpath("result.json").read_text()), "holdout": "none"})
            ),
            rehash(ctx.result),
            ["validate", "--result", str(ctx.result), "--data", str(ctx.data)],
        )[-1],
    },
    {
        "id": "validation-json-fifo",
        "input": "report a result whose validation.json is a FIFO",
        "outcome": "untrusted",
        "exit": 2,
        "message": "validation.json: a FIFO (named pipe), not a regular file",
        "setup": lambda ctx: (os.mkfifo(ctx.result / "validation.json"), ["report", str(ctx.result)])[-1],
    },
]
