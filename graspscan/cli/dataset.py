"""``graspscan enumerate A.stl B.obj ... -o grasps/``: the lines a dataset run prints.

One line per object as it is committed (``box: 455,888 force-closure grasps
of 3,921,225 in 5.7 s``; a failure on stderr: ``broken: failed: REASON``),
one progress bar over every object's grasps (plain lines off a terminal),
then a summary line. The run itself is ``run.dataset.run_dataset``.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from . import application
from .progress import dataset_hooks, dataset_progress
from .text import escape, plural, printable


def run_dataset_command(inputs: list[Path], common, quiet: bool) -> bool:
    """Run the dataset of ``common`` (``record.common_record``: its output the folder) and print its lines; True if some object failed."""
    from ..run.dataset import run_dataset

    def on_object(record) -> None:
        if not record.done:
            application.err.print(f"[red]{escape(record.name)}: {escape(printable(record.status))}[/]", highlight=False, soft_wrap=True)
        elif not quiet:
            resumed = " (done before, skipped)" if record.skipped else f" in {record.elapsed_s:.1f} s"
            application.out.print(
                f"{escape(record.name)}: {record.force_closure:,} force-closure grasps of {record.total:,}{resumed}",
                highlight=False, soft_wrap=True,
            )

    progress = None if quiet else dataset_progress()
    with progress or contextlib.nullcontext():
        hooks = dataset_hooks(progress) if progress else {}
        summary = run_dataset(inputs, common, on_object=on_object, **hooks)
    if not quiet:
        failed = summary.failed
        names = f" ({', '.join(record.name for record in failed[:5])}{', ...' if len(failed) > 5 else ''})" if failed else ""
        skipped = f" ({len(summary.skipped):,} of them before, skipped)" if summary.skipped else ""
        application.out.print(
            f"{plural(len(summary.objects), 'object')}: {len(summary.objects) - len(failed):,} done{skipped}, "
            f"{len(failed):,} failed{escape(names)} in {summary.elapsed_s:.1f} s; wrote {escape(str(summary.output))}/",
            highlight=False, soft_wrap=True,
        )
    return bool(summary.failed)
