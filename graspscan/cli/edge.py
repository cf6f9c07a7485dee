"""Where a command meets the terminal: errors, interrupts and warnings, the same for every command.

Every command runs its library calls inside ``CommandEdge``:

- ``GraspscanError``: one red line on stderr, exit status 1 (control
  characters escaped: a message may quote what a forged file says);
  ``OptionConflictError`` is a usage error (click's usage and exit 2),
  ``OptionNotApplicableError`` one line and exit 2;
- Ctrl-C or SIGTERM: one ``interrupted`` line, exit status 128 + the
  signal's number (130, 143), the shell's convention;
- each warning issued meanwhile: one line, ``advice:`` for
  ``SamplingAdvice``, ``warning:`` for any other.

The warnings are shown by a ``showwarning`` that holds only inside the
command's ``warnings.catch_warnings()``; the process's own is left alone.
"""

from __future__ import annotations

import signal
import warnings
from collections.abc import Callable

import typer

from ..errors import GraspscanError, OptionConflictError, OptionNotApplicableError, SamplingAdvice
from . import application
from .text import escape, printable


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like a Ctrl-C (so the same clean-up runs)."""


def interrupt_exit_code(error: KeyboardInterrupt) -> int:
    """128 + the signal's number, the shell's convention: 143 for SIGTERM, 130 for Ctrl-C."""
    return 128 + (signal.SIGTERM if isinstance(error, Terminated) else signal.SIGINT)


def fail(error: Exception) -> typer.Exit:
    """One red line on stderr (the message is not read as markup, its control characters escaped) and exit status 1."""
    application.err.print(f"[red]error:[/] {escape(printable(str(error)))}", highlight=False, soft_wrap=True)
    return typer.Exit(code=1)


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr: ``advice: ...`` for sampling advice, ``warning: ...`` for the others."""
    label = "advice" if issubclass(category, SamplingAdvice) else "warning"
    application.err.print(f"[yellow]{label}:[/] {escape(printable(str(message)))}", highlight=False, soft_wrap=True)


class CommandEdge:
    """The context every command's work runs in (see the module's docstring).

    Parameters
    ----------
    interrupted : str, optional
        What an interrupt left, after ``interrupted:`` (e.g. "workers
        stopped, no output written"); without it the line is ``interrupted``.
    signals : bool
        SIGTERM interrupts like Ctrl-C, and SIGINT is made to interrupt even
        when the shell started the command with it ignored (``&`` in a
        non-interactive shell); for the commands that run workers.

    ``explain(error)`` (settable once the command knows more, e.g. its
    request) adds text to an error's or an interrupt's line (``error`` None
    for an interrupt); ``out_of_memory()`` makes the error for a
    ``MemoryError`` (without it a ``MemoryError`` propagates).
    """

    def __init__(self, interrupted: str | None = None, *, signals: bool = False):
        self.interrupted = interrupted
        self.signals = signals
        self.explain: Callable[[BaseException | None], str] = lambda error: ""
        self.out_of_memory: Callable[[], GraspscanError] | None = None

    def __enter__(self) -> CommandEdge:
        self._warnings = warnings.catch_warnings()
        self._warnings.__enter__()
        warnings.showwarning = show_warning  # restored by catch_warnings on exit
        if self.signals:
            self._previous = signal.signal(signal.SIGTERM, _raise_terminated)
            self._previous_interrupt = signal.signal(signal.SIGINT, signal.default_int_handler)
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        try:
            if self.signals:
                signal.signal(signal.SIGTERM, self._previous)
                signal.signal(signal.SIGINT, self._previous_interrupt)
        finally:
            self._warnings.__exit__(None, None, None)
        if error is None or isinstance(error, typer.Exit):
            return False
        if isinstance(error, KeyboardInterrupt):
            what = f":[/] {escape(self.interrupted + self.explain(None))}" if self.interrupted else "[/]"
            application.err.print(f"[red]interrupted{what}", highlight=False)
            raise typer.Exit(code=interrupt_exit_code(error)) from None
        if isinstance(error, MemoryError) and self.out_of_memory is not None:
            raise fail(self.out_of_memory()) from None
        if isinstance(error, OptionNotApplicableError):
            application.err.print(f"error: {escape(str(error))}", highlight=False, soft_wrap=True)
            raise typer.Exit(code=2) from None
        if isinstance(error, OptionConflictError):
            raise typer.BadParameter(str(error)) from None
        if isinstance(error, GraspscanError):
            raise fail(GraspscanError(f"{error}{self.explain(error)}")) from None
        return False


def _raise_terminated(signum, frame):
    raise Terminated
