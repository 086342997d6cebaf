"""Lazy public names of a package (PEP 562), so that ``import robotcal`` stays light.

A package's ``__init__`` lists its public names as imports under ``if TYPE_CHECKING:``: type
checkers and readers see them as ordinary imports, while at run time nothing is imported until a
name is first used. Then :func:`lazy_exports`'s ``__getattr__`` imports the one module that
defines the name, binds the name in the package (later uses are plain attribute reads) and
returns it. ``dir()`` lists every public name, imported or not.

The table of names is read from the ``__init__`` file itself, once, on the first lookup, so the
imports under ``TYPE_CHECKING`` are the single list to edit (with ``__all__``).
"""

from __future__ import annotations

import sys

TYPE_CHECKING = False
"""``typing.TYPE_CHECKING`` without importing :mod:`typing` (a few ms, in the time before the console
script handles signals): False at run time, and taken as True by type checkers, which go by the name."""

if TYPE_CHECKING:
    from collections.abc import Callable
    from typing import Any


def _typing_imports(init_file: str, package: str) -> dict[str, tuple[str, str]]:
    """``{public name: (module, name in the module)}`` of the ``from ... import`` statements in the
    file's top-level ``if TYPE_CHECKING:`` blocks (absolute, or relative to ``package``)."""
    import ast

    with open(init_file, encoding="utf-8") as f:
        tree = ast.parse(f.read(), init_file)
    table: dict[str, tuple[str, str]] = {}
    for node in tree.body:
        if not (isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"):
            continue
        for stmt in node.body:
            if not isinstance(stmt, ast.ImportFrom):
                continue
            base = package.split(".")[: len(package.split(".")) - stmt.level + 1] if stmt.level else []
            module = ".".join(base + ([stmt.module] if stmt.module else []))
            for alias in stmt.names:
                table[alias.asname or alias.name] = (module, alias.name)
    return table


def lazy_exports(package: str, init_file: str) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package with lazy public names.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    init_file : str
        Its ``__file__``: the ``__init__.py`` whose ``if TYPE_CHECKING:`` imports name the public
        names and their modules.

    Returns
    -------
    (__getattr__, __dir__)
        To assign in the package: ``__getattr__, __dir__ = lazy_exports(__name__, __file__)``.
    """
    table: dict[str, tuple[str, str]] = {}

    def names() -> dict[str, tuple[str, str]]:
        if not table:
            table.update(_typing_imports(init_file, package))
        return table

    def __getattr__(name: str) -> Any:
        where = names().get(name)
        if where is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = __import__(where[0], fromlist=[where[1]])  # the one module that defines it
        value = getattr(module, where[1])
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names()))

    return __getattr__, __dir__
