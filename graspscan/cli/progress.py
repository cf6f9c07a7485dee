"""The progress of the commands that run workers, on stderr.

On a terminal: rich progress bars, gone when done. Anywhere else (a log
file, a pipe, a batch scheduler's output): ``StatusLines``, one plain line
every ``PLAIN_INTERVAL_S`` seconds (done / total, rate, ETA) and a last line
at the end, with no control character (no ``\\r``, no ANSI escape), so a log
reads line by line. ``status_line`` prints one line of status the same way
(a bar on a terminal stays below it).

A test hook: when the environment variable ``GRASPSCAN_READY_FILE`` names
a file, a command that runs workers creates it once its first result is
back (``announce_ready``), so that a test signals the command while its work
loop runs instead of sleeping for a guess at its start-up.
"""

from __future__ import annotations

import os
import sys
import time
import unicodedata
from pathlib import Path

from . import application

__all__ = [
    "PLAIN_INTERVAL_S",
    "READY_FILE_VARIABLE",
    "StatusLines",
    "announce_ready",
    "dataset_hooks",
    "dataset_progress",
    "enumerate_hooks",
    "enumerate_progress",
    "quality_hooks",
    "quality_progress",
    "rating_hooks",
    "status_line",
    "stderr_is_terminal",
]

#: Seconds between two plain progress lines (the first comes this long after the start).
PLAIN_INTERVAL_S = 5.0

#: The test hook's variable (module docstring): the file a command creates once its work loop runs.
READY_FILE_VARIABLE = "GRASPSCAN_READY_FILE"


def announce_ready(hooks: dict, name: str) -> dict:
    """``hooks`` with ``hooks[name]`` (a progress callback) also creating ``$GRASPSCAN_READY_FILE`` on its first call.

    Unchanged when the variable is not set: the test hook costs a run nothing.
    """
    path = os.environ.get(READY_FILE_VARIABLE)
    if not path:
        return hooks
    inner = hooks.get(name)

    def hook(*args) -> None:
        if inner is not None:
            inner(*args)
        Path(path).touch()

    return {**hooks, name: hook}


def stderr_is_terminal() -> bool:
    """Whether stderr is a terminal (then progress is a live bar, else plain lines)."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # no stderr, or a closed one
        return False


def _plain(text: str) -> str:
    """``text`` on one line with every control or format character (escape, ``\\r``, newline) made a space."""
    return "".join(" " if unicodedata.category(c) in ("Cc", "Cf", "Cs", "Zl", "Zp") else c for c in str(text))


def status_line(text: str) -> None:
    """Print one line of status on stderr: above the bar on a terminal, a plain line elsewhere."""
    if stderr_is_terminal():
        application.err.console.print(_plain(text), highlight=False, markup=False)
    else:
        print(_plain(text), file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}"


class StatusLines:
    """Plain progress lines for a log: ``WHAT done/total (P%), DETAIL; RATE/s, elapsed H:MM:SS, ETA H:MM:SS``.

    A line is printed on ``advance`` once ``interval_s`` seconds have passed
    since the last (never more often), and a last one, ending ``done``,
    when the ``with`` block ends without an error.

    Parameters
    ----------
    what : str
        What is counted (``grasps``).
    interval_s : float, optional
        Seconds between two lines (default ``PLAIN_INTERVAL_S``).
    clock : callable
        Seconds, monotonic (for tests).
    """

    def __init__(self, what: str, interval_s: float | None = None, clock=time.monotonic):
        self.what = what
        self.interval_s = float(PLAIN_INTERVAL_S if interval_s is None else interval_s)
        self._clock = clock
        self.total: int | None = None
        self.done = 0
        self.detail = ""
        self._resumed = 0
        self._started = clock()
        self._last = self._started
        self._counting = False

    def __enter__(self) -> StatusLines:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None and self._counting:
            self.report(final=True)

    def line(self, text: str) -> None:
        """Print one plain line now (a note between the progress lines)."""
        print(_plain(text), file=sys.stderr, flush=True)

    def start(self, total: int | None) -> None:
        """Start counting (again) towards ``total`` (None: unknown); the last line of a count before ends it."""
        if self._counting and self.done:
            self.report(final=True)
        self.total, self.done, self.detail, self._resumed = total, 0, "", 0
        self._started = self._last = self._clock()
        self._counting = True

    def resume(self, done: int, detail: str = "") -> None:
        """``done`` were done before this run (a checkpoint): counted, but not in the rate."""
        self.done, self._resumed, self.detail = done, done, detail

    def advance(self, done: int, detail: str = "") -> None:
        """``done`` are done now; a line if the last is ``interval_s`` old."""
        self.done, self.detail = done, detail
        finished = self.total is not None and done >= self.total  # the last line says it
        if not finished and self._clock() - self._last >= self.interval_s:
            self.report()

    def report(self, final: bool = False) -> None:
        """Print the line of the count now."""
        now = self._clock()
        self._last = now
        elapsed = now - self._started
        parts = [f"{self.what} {self.done:,}" + (f"/{self.total:,}" if self.total is not None else "")]
        if self.total:
            parts[0] += f" ({100.0 * self.done / self.total:.1f}%)"
        if self.detail:
            parts[0] += f", {self.detail}"
        rate = (self.done - self._resumed) / elapsed if elapsed > 0 else 0.0
        timing = [f"{rate:,.0f}/s" if elapsed > 0 else "", f"elapsed {_duration(elapsed)}"]
        if final:
            timing.append("done")
        elif self.total is not None and rate > 0:
            timing.append(f"ETA {_duration(max(0, self.total - self.done) / rate)}")
        self.line(f"{parts[0]}; {', '.join(t for t in timing if t)}")


def _grasps_progress(title: str, counted: str, detail: str):
    """A bar of grasps on a terminal (``title``, the bar, ``counted``, ``detail``, rate, elapsed, ETA), else plain lines."""
    if not stderr_is_terminal():
        return StatusLines("grasps")
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn(f"[bold]{title}"),
        BarColumn(),
        TextColumn(counted),
        TextColumn(detail),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=application.err.console,
        transient=True,
    )


def enumerate_progress():
    """The progress of ``enumerate`` and ``bench``: grasps done, force closure found, rate, ETA."""
    return _grasps_progress("grasps", "{task.completed:,.0f}/{task.total:,.0f}", "force closure [green]{task.fields[found]:,}")


def _plain_enumerate_hooks(lines: StatusLines) -> dict:
    def found(counts) -> str:
        return f"force closure {counts.force_closure:,}"

    return {
        "on_start": lines.start,
        "on_chunk": lambda counts: lines.advance(counts.grasps, found(counts)),
        "on_resume": lambda counts: lines.resume(counts.grasps, found(counts)),
        "on_estimate": lambda estimate: lines.line(estimate.describe()),
    }


def enumerate_hooks(progress) -> dict:
    """``run_enumerate`` callbacks that drive ``enumerate_progress``'s bar (or its plain lines)."""
    return announce_ready(_plain_enumerate_hooks(progress) if isinstance(progress, StatusLines) else _enumerate_bar_hooks(progress),
                          "on_chunk")


def _enumerate_bar_hooks(progress) -> dict:
    """``enumerate_hooks`` of a rich progress bar."""
    task = None

    def on_start(total: int) -> None:
        nonlocal task
        task = progress.add_task("enumerate", total=total, found=0, rate="")

    resumed = 0

    def on_resume(counts) -> None:  # grasps taken from a checkpoint: not part of this run's rate
        nonlocal resumed
        resumed = counts.grasps
        progress.update(task, completed=counts.grasps, found=counts.force_closure)

    def on_chunk(counts) -> None:
        elapsed = progress.tasks[task].elapsed or 0.0
        rate = f"{(counts.grasps - resumed) / elapsed:,.0f}/s" if elapsed > 0 else ""
        progress.update(task, completed=counts.grasps, found=counts.force_closure, rate=rate)

    def on_estimate(estimate) -> None:  # before the first chunk: the size of the run and how long it takes here
        progress.console.print(estimate.describe(), highlight=False, markup=False)

    return {"on_start": on_start, "on_chunk": on_chunk, "on_resume": on_resume, "on_estimate": on_estimate}


def dataset_progress():
    """The progress of a dataset run: every object's grasps, the objects done, rate, ETA."""
    return _grasps_progress("dataset", "grasps {task.completed:,.0f}/{task.total:,.0f}", "objects {task.fields[objects]}")


def dataset_hooks(progress) -> dict:
    """``run_dataset`` callbacks that drive ``dataset_progress``'s bar (or its plain lines).

    The first progress comes right after the start: the grasps of the
    objects done before (skipped), counted but not in the rate.
    """
    state = {"objects": 0, "total": 0, "task": None, "before": None}

    def ended_of(ended: int) -> str:
        return f"{ended:,}/{state['objects']:,}"

    def on_start(grasps: int, count: int) -> None:
        state.update(objects=count, total=grasps)
        if isinstance(progress, StatusLines):
            progress.start(grasps)

    def on_progress(done: int, ended: int) -> None:
        first = state["before"] is None
        if first:
            state["before"] = done
        if isinstance(progress, StatusLines):
            (progress.resume if first else progress.advance)(done, f"objects {ended_of(ended)}")
        elif first:
            state["task"] = progress.add_task("dataset", total=state["total"], completed=done, objects=ended_of(ended), rate="")
        else:
            elapsed = progress.tasks[state["task"]].elapsed or 0.0
            rate = f"{(done - state['before']) / elapsed:,.0f}/s" if elapsed > 0 else ""
            progress.update(state["task"], completed=done, objects=ended_of(ended), rate=rate)

    return {"on_start": on_start, "on_progress": on_progress}


def quality_progress(what: str = "quality"):
    """The progress of a rating command (``quality``, ``simulate``): grasps rated of those chosen, ETA."""
    if not stderr_is_terminal():
        return StatusLines(what)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn(f"[bold]{what}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=application.err.console,
        transient=True,
    )


def copies_estimate(copies: int, seconds: float, workers: int) -> str:
    """``quality --robust``'s line before it starts: the copies and how long they take (as ``enumerate``'s)."""
    from ..run.enumeration import duration_text

    on = f"{workers} worker{'s' if workers != 1 else ''}"
    return f"{copies:,} perturbed copies, about {duration_text(seconds)} on {on} at this machine's rate"


def quality_hooks(progress, workers: int = 1) -> dict:
    """``run_quality`` callbacks that drive ``quality_progress``'s bar (or its plain lines), and the estimate line."""
    if isinstance(progress, StatusLines):
        return {
            "on_start": progress.start, "on_progress": progress.advance,
            "on_estimate": lambda copies, seconds: progress.line(copies_estimate(copies, seconds, workers)),
        }
    task = progress.add_task("quality", total=None)
    return {
        "on_start": lambda total: progress.update(task, total=total),
        "on_progress": lambda done: progress.update(task, completed=done),
        "on_estimate": lambda copies, seconds: progress.console.print(
            copies_estimate(copies, seconds, workers), highlight=False, markup=False
        ),
    }


def rating_hooks(progress, workers: int = 1, *, estimate: bool = True) -> dict:
    """The rating commands' callbacks: ``quality_hooks`` (none without a bar or lines), without ``on_estimate``
    for the commands that have no estimate line (``simulate``, ``hand``: ``estimate=False``). With the test
    hook's variable set, ``on_progress`` also announces the first batch back (``announce_ready``)."""
    hooks = {} if progress is None else quality_hooks(progress, workers)
    if not estimate:
        hooks.pop("on_estimate", None)
    return announce_ready(hooks, "on_progress")
