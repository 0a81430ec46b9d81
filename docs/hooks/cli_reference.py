"""MkDocs hook: the command line reference (docs/cli.md) generated from the argparse parser, so it
cannot drift from ``tethercontrol --help``. The page's marker line is replaced by a table of the
subcommands, each subcommand's help as the command prints it, and the exit statuses."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

MARKER = "<!-- tethercontrol --help -->"
WIDTH = 100  # help text wrapped as on a 100-column terminal, whatever terminal builds the site
ROOT = Path(__file__).resolve().parents[2]


def _cli():
    # The repository's own code, also where another copy of the package is installed.
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from tethercontrol import cli

    return cli


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    # argparse keeps subparsers on its (undocumented but stable) _SubParsersAction, as sphinx-argparse reads it.
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _help(parser: argparse.ArgumentParser) -> str:
    parser.epilog = None  # the exit statuses are one section of the page, not repeated per command
    parser.formatter_class = lambda prog: argparse.RawDescriptionHelpFormatter(prog, width=WIDTH)
    return parser.format_help().rstrip()


def exit_statuses(text: str) -> list[tuple[int, str]]:
    """(status, meaning) from the ``exit status:`` block of the parser's epilog."""
    return [(int(code), meaning) for code, meaning in re.findall(r"^\s+(\d+)\s+(.+)$", text, flags=re.MULTILINE)]


def cli_reference() -> str:
    """The generated part of the command line page (Markdown)."""
    cli = _cli()
    parser = cli.build_parser()
    commands = _subcommands(parser)
    lines = ["| command | what it does |", "|---|---|"]
    lines += [f"| [`{name}`](#{name}) | {sub.description} |" for name, sub in commands.items()]
    for name, sub in commands.items():
        lines += ["", f"## {name}", "", f"{sub.description}.", "", "```text", _help(sub), "```"]
    lines += ["", "## Exit statuses", "", "| status | meaning |", "|---|---|"]
    lines += [f"| {code} | {meaning} |" for code, meaning in exit_statuses(cli.EXIT_STATUSES)]
    return "\n".join(lines)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if page.file.src_uri != "cli.md":
        return markdown
    if MARKER not in markdown:
        raise ValueError(f"docs/cli.md: the line {MARKER} marks where the generated reference goes")
    return markdown.replace(MARKER, cli_reference())
