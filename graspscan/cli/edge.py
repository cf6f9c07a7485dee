"""Where a command meets the terminal: errors, interrupts and warnings, the same for every command.

Every command runs its library calls inside ``CommandEdge``:

- ``GraspscanError``: one red line on stderr, exit status 1 (control
  characters escaped: a message may quote what a forged file says);
  ``OptionConflictError`` is a usage error (click's usage and exit 2),
  ``OptionNotApplicableError`` one line and exit 2;
- Ctrl-C or SIGTERM: one ``interrupted`` line, exit status 128 + the
  signal's number (130, 143), the shell's convention;
- each warning issued meanwhile: one line, ``advice:`` for
  ``SamplingAdvice``, ``warning:`` for any other;
- an ``OSError`` no check foresaw (the system refusing a file): one line
  naming the file and the system's reason, exit status 1; a
  ``MemoryError``: one ``out of memory`` line, exit status 1.

The warnings are shown by a ``showwarning`` that holds only inside the
command's ``warnings.catch_warnings()``; the process's own is left alone.
"""

from __future__ import annotations

import errno
import os
import signal
import sys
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
    ``MemoryError`` (by default ``out of memory; nothing was written``).
    """

    def __init__(self, interrupted: str | None = None, *, signals: bool = False):
        self.interrupted = interrupted
        self.signals = signals
        self.explain: Callable[[BaseException | None], str] = lambda error: ""
        self.out_of_memory: Callable[[], GraspscanError] = lambda: GraspscanError("out of memory; nothing was written")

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
        if isinstance(error, MemoryError):
            raise fail(self.out_of_memory()) from None
        if isinstance(error, OSError) and not isinstance(error, GraspscanError):
            raise fail(GraspscanError(system_refusal(error))) from None
        if isinstance(error, OptionNotApplicableError):
            application.err.print(f"error: {escape(str(error))}", highlight=False, soft_wrap=True)
            raise typer.Exit(code=2) from None
        if isinstance(error, OptionConflictError):
            raise typer.BadParameter(str(error)) from None
        if isinstance(error, GraspscanError):
            raise fail(GraspscanError(f"{error}{self.explain(error)}")) from None
        return False


def system_refusal(error: OSError) -> str:
    """The one line for an ``OSError``: the file it names and the system's reason (``cannot use X: File name too long``)."""
    reason = os.strerror(error.errno) if error.errno is not None else " ".join(str(error).split())
    named = error.filename if error.filename is not None else error.filename2
    return f"cannot use {named}: {reason}" if named is not None else f"cannot write the output: {reason}"


def main(argv: list[str] | None = None) -> None:
    """``graspscan``, the console entry point: the app, and a standard output that refuses the results.

    Results written to a full disk (``> /dev/full``) or a broken pipe fail
    in the write itself, mostly after the command's edge: one line (a pipe
    its reader closed, none) and exit status 1, no traceback; what is left
    in the stream's buffer goes to the null device, so the interpreter's
    last flush complains of nothing.
    """
    try:
        try:
            application.app(args=argv, prog_name="graspscan")
        finally:
            sys.stdout.flush()
    except OSError as error:
        _silence_stdout()
        if error.errno != errno.EPIPE:
            fail(GraspscanError(system_refusal(error).replace("cannot write the output", "cannot write to standard output")))
        sys.exit(1)


def _silence_stdout() -> None:
    """Point standard output's descriptor at the null device (its buffered bytes then flush without error)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, sys.stdout.fileno())
        finally:
            os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no descriptor (a test's stream): nothing to flush at exit
        pass


def _raise_terminated(signum, frame):
    raise Terminated
