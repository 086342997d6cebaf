"""Bounded, strict reading of every input file: measurement CSV and npz, poses, YAML, URDF, MJCF.

Every reader opens its file through :func:`open_regular` (or :func:`read_bounded`), which

* refuses anything that is not a regular file (a directory, a FIFO, ``/dev/zero``, a socket)
  *before* reading it: the path is opened with ``O_NONBLOCK`` (a FIFO without a writer does not
  block) and checked with ``fstat`` on the open descriptor;
* refuses a file larger than the limit for its kind, and never reads more than the limit even
  when the file grows while it is read;
* turns a missing file, a permission error or any other OS error into a one-line
  :class:`~robotcal.core._errors.RobotcalError` naming the file.

Limits
------
The limits are the module constants below. Raise them for one call with the ``limits=``
keyword of the readers (``Limits(max_data_bytes=2**31)``), for a block of code with
``with raised_limits(max_data_bytes=2**31): ...``, or for a whole process (the CLI) with the
environment variables ``ROBOTCAL_MAX_DATA_BYTES``, ``ROBOTCAL_MAX_MODEL_BYTES``,
``ROBOTCAL_MAX_LINE_BYTES``, ``ROBOTCAL_MAX_COLUMNS``, ``ROBOTCAL_MAX_YAML_NODES`` and
``ROBOTCAL_MAX_DEPTH`` (integers).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import functools
import os
import re
import stat
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, TypeVar

import yaml

from robotcal.core._errors import ModelError, RobotcalError

MAX_DATA_BYTES = 512 * 2**20
"""Largest measurement file (CSV, poses CSV, npz), and largest total of an npz's arrays, bytes."""
MAX_MODEL_BYTES = 32 * 2**20
"""Largest robot description (YAML, URDF, MJCF), bytes."""
MAX_LINE_BYTES = 2**20
"""Longest line of a CSV file, bytes."""
MAX_COLUMNS = 4096
"""Most columns in a CSV header."""
MAX_YAML_NODES = 100_000
"""Most YAML nodes in a description, an alias counting as the nodes it stands for."""
MAX_DEPTH = 100
"""Deepest nesting of YAML collections or XML elements."""

F = TypeVar("F", bound=Callable[..., Any])

_ENV = {
    "max_data_bytes": "ROBOTCAL_MAX_DATA_BYTES",
    "max_model_bytes": "ROBOTCAL_MAX_MODEL_BYTES",
    "max_line_bytes": "ROBOTCAL_MAX_LINE_BYTES",
    "max_columns": "ROBOTCAL_MAX_COLUMNS",
    "max_yaml_nodes": "ROBOTCAL_MAX_YAML_NODES",
    "max_depth": "ROBOTCAL_MAX_DEPTH",
}


@dataclass(frozen=True, kw_only=True)
class Limits:
    """Bounds on what a reader accepts (see the module constants for the defaults).

    Attributes
    ----------
    max_data_bytes, max_model_bytes, max_line_bytes : int
        File sizes and CSV line length, bytes.
    max_columns : int
        CSV header columns.
    max_yaml_nodes : int
        YAML nodes after alias expansion.
    max_depth : int
        YAML and XML nesting depth.
    """

    max_data_bytes: int = MAX_DATA_BYTES
    max_model_bytes: int = MAX_MODEL_BYTES
    max_line_bytes: int = MAX_LINE_BYTES
    max_columns: int = MAX_COLUMNS
    max_yaml_nodes: int = MAX_YAML_NODES
    max_depth: int = MAX_DEPTH

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise RobotcalError(f"limits: {f.name}= must be a positive integer, got {v!r}")

    def hint(self, name: str) -> str:
        """How to raise the limit ``name`` (for error messages)."""
        return f"raise it with limits=Limits({name}=...) or the environment variable {_ENV[name]}"


_override: contextvars.ContextVar[dict[str, int]] = contextvars.ContextVar("robotcal_limits", default={})


def current_limits(limits: Limits | None = None) -> Limits:
    """The limits in force: ``limits`` if given, else the defaults, raised by the environment and
    :func:`raised_limits`.

    Raises
    ------
    RobotcalError
        An environment variable that is not a positive integer (naming it).
    """
    if limits is not None:
        return limits
    values: dict[str, int] = {}
    for name, env in _ENV.items():
        text = os.environ.get(env)
        if text is None or not text.strip():
            continue
        if not re.fullmatch(r"[0-9]{1,19}", text.strip()) or int(text) < 1:
            raise RobotcalError(f"environment variable {env}={text!r} is not a positive integer")
        values[name] = int(text)
    values.update(_override.get())
    return Limits(**values)


@contextlib.contextmanager
def raised_limits(**values: int) -> Iterator[Limits]:
    """Change limits for the readers called inside a ``with`` block (this thread/context only).

    Example: ``with raised_limits(max_data_bytes=2**31): read_csv(...)``.
    """
    Limits(**values)  # validates names and values
    token = _override.set({**_override.get(), **values})
    try:
        yield current_limits()
    finally:
        _override.reset(token)


@contextlib.contextmanager
def using_limits(limits: Limits | None) -> Iterator[Limits]:
    """Make ``limits`` (all of its fields) the limits inside a ``with`` block; None changes nothing."""
    if limits is None:
        yield current_limits()
        return
    with raised_limits(**dataclasses.asdict(limits)) as lim:
        yield lim


def with_limits(func: F) -> F:
    """Decorator: a ``limits=`` keyword of ``func`` applies to every reader it calls."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with using_limits(kwargs.get("limits")):
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _os_error(path: str, what: str, e: OSError, error: type[RobotcalError]) -> RobotcalError:
    if isinstance(e, FileNotFoundError):
        return error(f"{path}: no such {what}")
    if isinstance(e, PermissionError):
        return error(f"{path}: cannot read the {what}: permission denied")
    if isinstance(e, IsADirectoryError):
        return error(f"{path}: is a directory, not a regular file; refused")
    return error(f"{path}: cannot read the {what} ({e.strerror or type(e).__name__})")


def open_regular(
    path: str | Path,
    what: str,
    max_bytes: int,
    *,
    error: type[RobotcalError] = ModelError,
    limit_name: str = "max_model_bytes",
    follow: bool = True,
) -> IO[bytes]:
    """Open a regular file for binary reading, after refusing anything else.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for messages ("measurement file", "URDF file", ...).
    max_bytes : int
        Largest size accepted.
    error : type
        The RobotcalError subclass raised.
    limit_name : str
        The :class:`Limits` field that ``max_bytes`` came from (for the hint).
    follow : bool
        Follow a symbolic link; with False a link is refused (as not a regular file).

    Returns
    -------
    file object
        Binary, blocking; the caller closes it. Read it with :func:`read_all` or in blocks of
        at most ``max_bytes + 1`` in total.

    Raises
    ------
    RobotcalError (``error``)
        Missing, not a regular file, unreadable, or larger than ``max_bytes``.
    """
    src = str(path)
    _require_regular(src, what, _stat(src, what, error, follow).st_mode, error)
    try:
        nofollow = 0 if follow else getattr(os, "O_NOFOLLOW", 0)
        fd = os.open(src, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | nofollow)
    except OSError as e:
        raise _os_error(src, what, e, error) from None
    try:
        st = os.fstat(fd)
        _require_regular(src, what, st.st_mode, error)  # replaced between stat and open
        if st.st_size > max_bytes:
            raise error(
                f"{src}: {st.st_size} bytes, more than the limit of {max_bytes} bytes for a {what}; "
                f"{Limits().hint(limit_name)}"
            )
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _stat(src: str, what: str, error: type[RobotcalError], follow: bool) -> os.stat_result:
    """``os.stat`` of ``src``, its failure as an ``error`` that names the file and what it is."""
    try:
        return os.stat(src, follow_symlinks=follow)
    except OSError as e:
        raise _os_error(src, what, e, error) from None
    except ValueError:  # an embedded NUL character
        raise error(f"{src!r}: not a valid path for a {what}") from None


def _require_regular(src: str, what: str, mode: int, error: type[RobotcalError]) -> None:
    """Refuse a file whose ``st_mode`` is not a regular file's, naming what it is instead."""
    if not stat.S_ISREG(mode):
        raise error(f"{src}: {_kind(mode)}, not a regular file; refused (the {what} must be a regular file)")


def read_all(
    f: IO[bytes],
    path: str | Path,
    what: str,
    max_bytes: int,
    *,
    error: type[RobotcalError] = ModelError,
    limit_name: str = "max_model_bytes",
) -> bytes:
    """All of an opened file, refusing it if it holds more than ``max_bytes`` (it may have grown)."""
    try:
        data = f.read(max_bytes + 1)
    except OSError as e:
        raise _os_error(str(path), what, e, error) from None
    if len(data) > max_bytes:
        raise error(f"{path}: more than the limit of {max_bytes} bytes for a {what}; {Limits().hint(limit_name)}")
    return data


def read_bounded(
    path: str | Path,
    what: str,
    max_bytes: int | None = None,
    *,
    error: type[RobotcalError] = ModelError,
    limits: Limits | None = None,
) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (default: the ``max_model_bytes`` limit).

    The one call that the URDF and MJCF readers (through :func:`robotcal.io._xml.parse_xml`)
    and the YAML reader make to read a description.

    Raises
    ------
    RobotcalError (``error``, default ModelError)
        Missing, not a regular file, unreadable or too large, naming the file.
    """
    lim = current_limits(limits)
    cap = lim.max_model_bytes if max_bytes is None else max_bytes
    with open_regular(path, what, cap, error=error) as f:
        return read_all(f, path, what, cap, error=error)


# --------------------------------------------------------------------------- numbers

NUMBER = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
"""The only number syntax accepted in data files: plain ASCII decimal with an optional exponent."""
_NUMBER_RE = re.compile(NUMBER)
_NONFINITE_RE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


def parse_number(text: str) -> float | str:
    """A cell as a float when it is a plain ASCII decimal, else the reason it is refused.

    Returns
    -------
    float or str
        The value (possibly infinite, for ``1e400``), or a message such as ``"is not a number"``.
    """
    if _NUMBER_RE.fullmatch(text):
        return float(text)
    if _NONFINITE_RE.fullmatch(text.strip()):
        return "is not finite"
    try:
        float(text)
    except ValueError:
        return "is not a number"
    return "is not a number (only plain ASCII decimals such as -1.5e-3 are accepted)"


def short(value: Any, n: int = 40) -> str:
    """``repr(value)`` cut to about ``n`` characters, for one-line messages."""
    r = repr(value)
    return r if len(r) <= n else f"{r[: n - 12]}...{r[-8:]} ({len(str(value))} characters)"


# --------------------------------------------------------------------------- YAML


class _Bounds:
    """Composer hooks that bound the nesting depth and the node count after alias expansion."""

    max_nodes = MAX_YAML_NODES
    max_depth = MAX_DEPTH
    source = ""

    def _start(self) -> None:
        self._nodes = 0
        self._depth = 0
        self._size: dict[int, int] = {}

    def _mark(self) -> str:
        ev = self.peek_event()  # type: ignore[attr-defined]
        return f"line {ev.start_mark.line + 1}" if ev is not None and ev.start_mark is not None else "end"

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D102
        if self.check_event(yaml.AliasEvent):  # type: ignore[attr-defined]
            ev = self.peek_event()  # type: ignore[attr-defined]
            node = self.anchors.get(ev.anchor)  # type: ignore[attr-defined]
            if node is not None and id(node) not in self._size:
                raise ModelError(f"{self.source}: line {ev.start_mark.line + 1}: recursive alias *{ev.anchor} refused")
            self._count(self._size.get(id(node), 1) if node is not None else 1)
            return super().compose_node(parent, index)  # type: ignore[misc]
        self._depth += 1
        if self._depth > self.max_depth:
            raise ModelError(
                f"{self.source}: {self._mark()}: YAML nesting deeper than the limit of {self.max_depth}; "
                f"{Limits().hint('max_depth')}"
            )
        self._count(1)
        before = self._nodes
        try:
            node = super().compose_node(parent, index)  # type: ignore[misc]
        finally:
            self._depth -= 1
        self._size[id(node)] = self._nodes - before + 1
        return node

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:  # noqa: D102
        # A key given twice would silently keep the last value: refuse it (merge keys aside).
        if isinstance(node, yaml.MappingNode):
            first: dict[tuple[str, str], int] = {}
            for key, _ in node.value:
                if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
                    line = key.start_mark.line + 1
                    if (key.tag, key.value) in first:
                        raise ModelError(
                            f"{self.source}: line {line}: key {short(key.value)} appears twice in a "
                            f"mapping (first on line {first[key.tag, key.value]})"
                        )
                    first[key.tag, key.value] = line
        return super().construct_mapping(node, deep)  # type: ignore[misc]

    def _count(self, k: int) -> None:
        self._nodes += k
        if self._nodes > self.max_nodes:
            raise ModelError(
                f"{self.source}: {self._mark()}: more than {self.max_nodes} YAML nodes once aliases are "
                f"expanded (an alias bomb?); {Limits().hint('max_yaml_nodes')}"
            )


class _PyLoader(_Bounds, yaml.SafeLoader):
    """Pure-Python SafeLoader with the bounds (when PyYAML has no libyaml)."""

    def __init__(self, stream: Any) -> None:
        yaml.SafeLoader.__init__(self, stream)
        self._start()


_LOADERS: list[Any] = [_PyLoader]  # yaml has no stubs here: the classes are Any
if getattr(yaml, "__with_libyaml__", False):
    from yaml._yaml import CParser  # libyaml's scanner and parser: about 10x faster than PyYAML's

    class _CLoader(_Bounds, yaml.composer.Composer, CParser, yaml.constructor.SafeConstructor, yaml.resolver.Resolver):
        """libyaml's events, composed by PyYAML's composer with the bounds, safe constructors."""

        def __init__(self, stream: Any) -> None:
            CParser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
            self._start()

    _LOADERS.append(_CLoader)


def _construct_int(loader: Any, node: yaml.ScalarNode) -> int | str:
    text = loader.construct_scalar(node)
    if len(text.lstrip("+-")) > 100:  # beyond any sane value; float() of it gives a clear message
        return str(text)
    return int(text)


# Numbers are plain decimals (YAML 1.2 core): YAML 1.1's octal ``010``, sexagesimal ``1:30``,
# ``1_000`` and hex stay strings, which the description reader then refuses as numbers.
for _cls in _LOADERS:
    _cls.yaml_implicit_resolvers = {
        k: [
            (t, r)
            for t, r in v
            if t
            not in (
                "tag:yaml.org,2002:int",
                "tag:yaml.org,2002:float",
            )
        ]
        for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    _cls.add_implicit_resolver(
        "tag:yaml.org,2002:int",
        re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$"),
        list("-+0123456789"),
    )
    _cls.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(
            r"^(?:[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+(?=[eE]))(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)"
            r"|\.(?:nan|NaN|NAN))$"
        ),
        list("-+0123456789."),
    )
    _cls.add_constructor("tag:yaml.org,2002:int", _construct_int)


def load_yaml(path: str | Path, what: str = "model file", limits: Limits | None = None) -> Any:
    """Parse a YAML file safely and within bounds (size, depth, nodes after alias expansion).

    Raises
    ------
    ModelError
        Naming the file: missing, not regular, unreadable, too large, not UTF-8, not YAML, too
        deep or too many nodes.
    """
    lim = current_limits(limits)
    data = read_bounded(path, what, lim.max_model_bytes, limits=lim)
    return parse_yaml(data, str(path), what, lim)


def parse_yaml(data: bytes, src: str, what: str = "model file", limits: Limits | None = None) -> Any:
    """Parse the bytes of a YAML file (read already, bounded) safely and within bounds; see :func:`load_yaml`."""
    lim = current_limits(limits)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ModelError(f"{src}: cannot read the {what}: not UTF-8 (byte {e.start})") from None
    loader_cls = type(
        "_Loader", (_LOADERS[-1],), {"max_nodes": lim.max_yaml_nodes, "max_depth": lim.max_depth, "source": src}
    )
    loader = None
    try:
        loader = loader_cls(text)
        return loader.get_single_data()
    except yaml.YAMLError as e:
        raise ModelError(f"{src}: not valid YAML ({' '.join(str(e).split())[:300]})") from None
    except (ValueError, RecursionError) as e:
        raise ModelError(
            f"{src}: not a valid description ({type(e).__name__}: {' '.join(str(e).split())[:200]})"
        ) from None
    finally:
        if loader is not None:
            loader.dispose()
