"""The progress bars of the commands that run workers (on stderr, gone when done)."""

from __future__ import annotations

from . import application


def enumerate_progress():
    """The bar of ``enumerate`` and ``bench``: grasps done, force closure found, rate, ETA."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn("[bold]grasps"),
        BarColumn(),
        TextColumn("{task.completed:,.0f}/{task.total:,.0f}"),
        TextColumn("force closure [green]{task.fields[found]:,}"),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=application.err.console,
        transient=True,
    )


def enumerate_hooks(progress) -> dict:
    """``run_enumerate`` callbacks that drive ``enumerate_progress``'s bar."""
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


def quality_progress():
    """The bar of ``quality``: grasps rated of those chosen, ETA."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn("[bold]quality"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=application.err.console,
        transient=True,
    )


def quality_hooks(progress) -> dict:
    """``run_quality`` callbacks that drive ``quality_progress``'s bar."""
    task = progress.add_task("quality", total=None)
    return {
        "on_start": lambda total: progress.update(task, total=total),
        "on_progress": lambda done: progress.update(task, completed=done),
    }
