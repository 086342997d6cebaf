"""mkdocs hooks (``hooks:`` in mkdocs.yml): the command-line reference and a nav that tolerates new pages.

- ``cli.md`` is generated from :func:`robotcal.apps.cli.build_parser` at every build, so the
  reference lists exactly the commands and options the command line has.
- The docstrings use Sphinx roles (``:func:`identify```); the API pages show them as code, without the role.
- The nav of ``mkdocs.yml`` may name pages that do not exist yet (pages other branches add): they
  are left out, with an INFO line, instead of failing the strict build. Pages that exist but are
  not in the nav are added under *More*, so a new page is never silently unpublished.
"""

from __future__ import annotations

import argparse
import logging
import re
from typing import Any

log = logging.getLogger("mkdocs.hooks.robotcal")

CLI_PAGE = "cli.md"
_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|mod|data|exc|obj|const|math):(<code>)(?:~[\w.]*\.)?")


def _md(text: str) -> str:
    """Plain text (argparse help) as markdown text: no emphasis, links, tags or table breaks."""
    for ch in "\\`*_[]<>|#":
        text = text.replace(ch, "\\" + ch)
    return " ".join(text.split())


def _value(action: argparse.Action) -> str:
    if action.nargs == 0:
        return ""
    if action.choices is not None:
        return " \\| ".join(f"`{c}`" for c in action.choices)
    metavar = action.metavar if action.metavar is not None else action.dest.upper()
    return f"`{metavar if isinstance(metavar, str) else ' '.join(metavar)}`"


def _group_table(parser: argparse.ArgumentParser, group: argparse._ArgumentGroup) -> list[str]:
    rows = []
    formatter = parser._get_formatter()
    for action in group._group_actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
            continue
        name = ", ".join(f"`{s}`" for s in action.option_strings) or f"`{action.dest}`"
        help_text = formatter._expand_help(action) if action.help else ""
        if action.required and action.option_strings:
            help_text = "required; " + help_text
        rows.append(f"| {name} | {_value(action)} | {_md(help_text)} |")
    if not rows:
        return []
    title = group.title or "options"
    head = [f"**{_md(title)}**", ""]
    if group.description:
        head += [_md(group.description), ""]
    return head + ["| option | value | description |", "|---|---|---|", *rows, ""]


def _command_section(name: str, parser: argparse.ArgumentParser, summary: str | None) -> list[str]:
    lines = [f"## robotcal {name}", ""]
    if summary:
        lines += [_md(summary[:1].upper() + summary[1:]) + ".", ""]
    if parser.description and parser.description != summary:
        lines += [_md(parser.description), ""]
    usage = parser.format_usage().strip().removeprefix("usage: ")
    lines += ["```text", usage, "```", ""]
    for group in parser._action_groups:
        lines += _group_table(parser, group)
    return lines


def cli_reference(parser: argparse.ArgumentParser) -> str:
    """The markdown page of a parser with sub-commands: one section per command, one table per option group.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``robotcal`` parser (:func:`robotcal.apps.cli.build_parser`).

    Returns
    -------
    str
        The page, starting with its ``#`` title.
    """
    import robotcal.apps.cli as cli

    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    summaries = {a.dest: a.help for a in sub._choices_actions}
    lines = [
        "# Command-line reference",
        "",
        "Generated from the command line's own argparse parser (`robotcal.apps.cli.build_parser`) at every",
        "build of these pages; `robotcal COMMAND --help` prints the same.",
        "",
        " ".join(" ".join((cli.__doc__ or "").split("\n\n")[1:]).split()).replace("``", "`"),
        "",
        "| command | what it does |",
        "|---|---|",
    ]
    lines += [f"| [`{n}`](#robotcal-{n}) | {_md(summaries.get(n) or '')} |" for n in sub.choices]
    lines.append("")
    for name, command in sub.choices.items():
        lines += _command_section(name, command, summaries.get(name))
    return "\n".join(lines) + "\n"


def _nav_paths(nav: Any) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [p for item in nav for p in _nav_paths(item)]
    if isinstance(nav, dict):
        return [p for value in nav.values() for p in _nav_paths(value)]
    return []


def _prune(nav: Any, present: set[str]) -> Any:
    """The nav without entries whose page is absent (external links stay); None when nothing is left."""
    if isinstance(nav, str):
        if "://" in nav or nav in present:
            return nav
        log.info("nav: %s is not in docs/ (yet); left out of this build", nav)
        return None
    if isinstance(nav, list):
        kept = [k for k in (_prune(item, present) for item in nav) if k is not None]
        return kept or None
    if isinstance(nav, dict):
        kept_d = {k: v for k, v in ((k, _prune(v, present)) for k, v in nav.items()) if v is not None}
        return kept_d or None
    return nav


def on_files(files: Any, config: Any) -> Any:
    """Add the generated command-line page and make the nav match the pages present."""
    from mkdocs.structure.files import File

    from robotcal.apps.cli import build_parser

    if files.get_file_from_path(CLI_PAGE) is None:
        files.append(File.generated(config, CLI_PAGE, content=cli_reference(build_parser())))
    nav = config.get("nav")
    if nav:
        present = {f.src_uri for f in files.documentation_pages()}
        pruned = _prune(nav, present) or []
        listed = set(_nav_paths(pruned))
        extra = sorted(p for p in present if p not in listed)
        if extra:
            log.info("nav: pages not in mkdocs.yml's nav, added under More: %s", ", ".join(extra))
            pruned.append({"More": extra})
        config["nav"] = pruned
    return files


def on_page_content(html: str, page: Any, config: Any, files: Any) -> str:
    """Sphinx roles in docstrings (``:func:`x```, ``:class:`~a.b.C```) shown as plain code: ``x``, ``C``."""
    return _ROLE.sub(r"\1", html)
