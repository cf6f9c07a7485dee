"""The ``graspscan`` typer app, its root options (``--version``, ``-h``) and its two consoles.

Named ``application`` rather than ``app``: ``graspscan.cli.app`` is the
typer app itself (the console entry point).
"""

from __future__ import annotations

import os
from typing import Annotated, Optional

import typer

from .._version import __version__

app = typer.Typer(
    name="graspscan",
    help="Every four-finger force-closure grasp of an object: the positive-span filter, then an exact SOCP test.",
    context_settings={"help_option_names": ["-h", "--help"]},
    rich_markup_mode=None,  # help texts are plain: "[default: ...]" must not be read as markup
    pretty_exceptions_show_locals=False,
    no_args_is_help=True,
    add_completion=False,
)

#: Width of the output when it goes to a file or a pipe: no line is wrapped
#: and no table column cut short (a log reads as the terminal would show it).
_UNWRAPPED_WIDTH = 10_000


class _LazyConsole:
    """A rich Console made on first use (importing rich costs every command's start).

    On a terminal it takes the terminal's width. Elsewhere (a log file, a
    pipe) it neither wraps nor truncates, unless COLUMNS asks for a width.
    """

    def __init__(self, stderr: bool = False):
        self._stderr = stderr
        self._console = None

    @property
    def console(self):
        if self._console is None:
            from rich.console import Console

            console = Console(stderr=self._stderr)
            if not console.is_terminal and "COLUMNS" not in os.environ:
                console = Console(stderr=self._stderr, width=_UNWRAPPED_WIDTH)
            self._console = console
        return self._console

    def __getattr__(self, name):
        return getattr(self.console, name)


#: Results go to ``out``, progress, notes, warnings and errors to ``err``.
#: The commands look them up here when they print (``application.out``), so
#: that they can be replaced, e.g. to read their width afresh.
out = _LazyConsole()
err = _LazyConsole(stderr=True)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"graspscan {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        Optional[bool], typer.Option("--version", "-V", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = None,
) -> None:
    """graspscan: exact four-finger force-closure grasps."""
