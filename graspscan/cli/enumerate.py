"""``graspscan enumerate``: every force-closure grasp of an object's contacts, to Parquet."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..constants import CRITICAL_FRICTION_WIDTH
from . import application
from .application import app
from .edge import CommandEdge
from .text import escape, printable
from .options import (
    ApproachLength,
    Contacts,
    EdgeAngle,
    EdgeClearance,
    Exact,
    ExactMethod,
    FingerRadius,
    FrictionAngle,
    MaxSpan,
    MinPlanarity,
    Mu,
    Neighbors,
    NoMargin,
    Normals,
    Quiet,
    SamplerChoice,
    Scale,
    Seed,
    Workers,
    sampling_options,
    value,
)
from .progress import enumerate_hooks, enumerate_progress, quality_hooks, quality_progress
from .text import plural


def print_sampling_notes(lines: list[str]) -> None:
    """The lines about the sampling (the sampler chosen, a cloud's normals, candidates rejected), on stderr."""
    for line in lines:
        application.err.print(escape(printable(line)), highlight=False, soft_wrap=True)


def rank_range(text: str | None) -> tuple[int | None, int | None] | None:
    """``--ranks A:B`` as (A, B); an empty side is open (``A:`` to the last grasp, ``:B`` from the first)."""
    if text is None:
        return None
    start, colon, stop = text.partition(":")
    try:
        if not colon:
            raise ValueError
        return (int(start) if start.strip() else None, int(stop) if stop.strip() else None)
    except ValueError:
        raise typer.BadParameter(f"--ranks takes A:B (grasps of ranks A to B - 1), got {text!r}") from None


@app.command("enumerate", short_help="Every force-closure grasp of n contacts, to Parquet.")
def enumerate_command(
    mesh: Annotated[Optional[list[Path]], typer.Argument(
            help="Mesh file (STL, OBJ, PLY, OFF, GLB/GLTF) or point cloud (PLY, XYZ/TXT/CSV, NPY, Parquet, PCD); "
            "several, or a folder of them, make a dataset (-o FOLDER/).",
            readable=False,
        )] = None,
    n: Contacts = None,
    mu: Mu = None,
    friction_angle: FrictionAngle = None,
    seed: Seed = None,
    sampler: SamplerChoice = None,
    normals: Normals = None,
    neighbors: Neighbors = None,
    min_planarity: MinPlanarity = None,
    edge_clearance: EdgeClearance = None,
    edge_angle: EdgeAngle = None,
    finger_radius: FingerRadius = None,
    approach_length: ApproachLength = None,
    max_span: MaxSpan = None,
    min_spacing: Annotated[Optional[str], typer.Option(
        "--min-spacing", metavar="D",
        help="Skip, before the filter, every grasp two of whose fingertip centres (the contacts without --finger-radius) "
        "are closer than D: a hand whose fingers cannot come that close together; a length in the object's units, "
        "or D% of its size; counted as rejected_fingers.",
    )] = None,
    scale: Scale = None,
    contacts: Annotated[
        Optional[Path],
        typer.Option("--contacts", help="Contacts Parquet or text file (x y z nx ny nz) instead of sampling.", readable=False),
    ] = None,
    output: Annotated[
        Optional[str],
        typer.Option("-o", "--output", help="Grasps Parquet [default: ./STEM.parquet; ./STEM.grasps.parquet with --contacts]; "
                     "a folder (or a name ending in /) for a dataset of one or more objects."),
    ] = None,
    workers: Workers = None,
    chunk_size: Annotated[Optional[int], typer.Option("--chunk-size", help="Grasps per chunk.")] = None,
    no_filter: Annotated[bool, typer.Option("--no-filter", help="Send every grasp to the exact test.")] = False,
    scheduler: Annotated[
        Optional[str],
        typer.Option(
            "--scheduler",
            help="Run the chunks on this Dask scheduler's cluster (tcp://HOST:PORT) instead of local workers; "
            "needs pip install 'graspscan[dask]'.",
        ),
    ] = None,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Continue an interrupted run of the same command from its checkpoint (refused if any parameter "
            "or the mesh changed); with no checkpoint, start fresh.",
        ),
    ] = False,
    no_checkpoint: Annotated[
        bool, typer.Option("--no-checkpoint", help="Keep no checkpoint (a killed run cannot resume; no extra disk).")
    ] = False,
    checkpoint_interval: Annotated[
        Optional[float],
        typer.Option("--checkpoint-interval", help="Seconds of finished chunks per checkpoint write [default: 10]."),
    ] = None,
    no_margin: NoMargin = False,
    certificates: Annotated[
        bool,
        typer.Option(
            "--certificates", help="Store each row's proof: a forces column (12 float64); graspscan verify re-checks it."
        ),
    ] = False,
    exact: Exact = ExactMethod.auto,
    ranks: Annotated[
        Optional[str],
        typer.Option(
            "--ranks",
            metavar="A:B",
            help="Only the grasps of lexicographic ranks A..B-1 (A: or :B leave one end open).",
        ),
    ] = None,
    yes: Annotated[
        bool, typer.Option("--yes", help="Start a run of more than 1e12 grasps (refused without it).")
    ] = False,
    quiet: Quiet = False,
    with_quality: Annotated[
        bool, typer.Option("--quality", help="Then add the Ferrari-Canny columns of graspscan quality to OUT.")
    ] = False,
    all_grasps: Annotated[
        bool,
        typer.Option("--all-grasps", help="Write every grasp, labelled: the filter's reason, the exact verdict (-1 not computed, 0 not force closure, 1 force closure, 2 undecided), the margin (NaN if not computed)."),
    ] = False,
    sample_rejected: Annotated[
        Optional[float],
        typer.Option("--sample-rejected", help="Like --all-grasps, but only this fraction (drawn with --seed) of the grasps the filter rejected."),
    ] = None,
    critical_friction: Annotated[
        bool,
        typer.Option(
            "--critical-friction",
            help=f"Add mu_min: the least friction each grasp needs, proved to {CRITICAL_FRICTION_WIDTH:g} (WHERE mu_min <= X is the run at mu = X).",
        ),
    ] = False,
) -> None:
    """Find every force-closure grasp of n sampled contacts and write them to Parquet.

    Writes OUT (one row per force-closure grasp: i, j, k, l, margin, in rank
    order) and OUT's .contacts.parquet beside it. The files appear only when
    the run is complete.

    While it runs, finished chunks are recorded in the hidden folder
    .OUT.checkpoint beside OUT; after Ctrl-C, SIGTERM or a kill, the same
    command with --resume continues from them and writes the same file an
    uninterrupted run would. The folder is removed when the run finishes.
    A run without --resume replaces a leftover checkpoint (with a warning).

    Before the first chunk it prints the number of grasps and how long the
    run takes, start-up included, at the rate of a sample timed on the run's
    own workers (a run too quick to time well says so instead). C(n, 4)
    grows as n^4: a run of more than 1e12 grasps starts only with --yes.

    Several objects, or a folder of them, are written as one dataset: -o
    FOLDER/ holds FOLDER/object=NAME/part-00000.parquet for each object,
    their contacts under FOLDER/_contacts/ and one row per object in
    FOLDER/_objects.parquet; --resume skips the objects already done.
    """
    from ..record import RowOptions, common_record, run_record
    from ..run.dataset_kind import is_dataset_run
    from ..run.wording import out_of_memory_error, resume_hint

    sampling = sampling_options(locals())

    def shared() -> dict:  # the options of a single run and of a dataset's objects alike, by the record's names
        return dict(
            **sampling, scale=scale, mu=mu, friction_angle=friction_angle, use_filter=not no_filter, margin=not no_margin,
            certificates=certificates, exact_method=value(exact), critical_friction=critical_friction,
            labelled=RowOptions.labelled_fraction(all_grasps, sample_rejected), workers=workers, scheduler=scheduler,
            chunk_size=chunk_size, confirm_large=yes, checkpoint=not no_checkpoint,
            checkpoint_interval_s=checkpoint_interval, resume=resume, output=output,
        )

    if is_dataset_run(mesh or [], output):
        from .dataset import run_dataset_command

        with CommandEdge("workers stopped; finished objects kept, --resume continues", signals=True):
            common = common_record(contacts=contacts, ranks=ranks, quality=with_quality, **shared())
            failed = run_dataset_command(mesh, common, quiet)
        raise typer.Exit(1 if failed else 0)
    with CommandEdge("workers stopped, no output written", signals=True) as edge:
        record = run_record(mesh=mesh[0] if mesh else None, contacts=contacts, ranks=rank_range(ranks), quality=with_quality,
                            **shared())
        edge.explain = lambda error: resume_hint(record, error)
        edge.out_of_memory = lambda: out_of_memory_error(record)
        summary = run_with_progress(record, quiet)
    if summary.rated is None:
        print_run_summary(summary, quiet)
    else:
        from .results import print_quality_summary  # quality's command module: registered after this one

        print_quality_summary(summary.rated, quiet)


def run_with_progress(record, quiet: bool):
    """``run.driver.run_enumerate`` with the run's bar and, for --quality, its summary between the phases and the rating's bar."""
    from ..run.driver import run_enumerate
    from ..run.enumeration import worker_count

    progress = None if quiet else enumerate_progress()
    hooks = {**(enumerate_hooks(progress) if progress else {}), **({} if quiet else {"on_sampled": print_sampling_notes})}
    if not record.output.quality:
        with progress or contextlib.nullcontext():
            return run_enumerate(record, **hooks)
    rating = None if quiet else quality_progress()
    shown = contextlib.ExitStack()
    if progress is not None:
        shown.enter_context(progress)

    def between(summary) -> None:  # the run's bar goes, its summary is said, the rating's bar comes
        shown.close()
        print_run_summary(summary, quiet, written=False)  # nothing is at the output until the rating ends
        if rating is not None:
            shown.enter_context(rating)

    with shown:
        return run_enumerate(
            record, on_enumerated=between,
            quality_hooks=quality_hooks(rating, worker_count(record.execution)) if rating else {}, **hooks,
        )


def print_run_summary(summary, quiet: bool, written: bool = True) -> None:
    """The run's summary: its grasps, what rejected them, the force-closure ones and (``written``) the files written."""
    if quiet:
        return
    counts = summary.counts
    resumed = f", {summary.resumed:,} of them from the checkpoint" if summary.resumed else ""
    undecided = f" ({counts.undecided:,} undecided, not written)" if counts.undecided else ""
    fingers = "".join(f"{words}, " for words in summary.skipped)
    application.out.print(
        f"{plural(summary.total, 'grasp')}{resumed}: {fingers}{counts.rejected_force + counts.rejected_torque:,} rejected by the filter "
        f"({counts.rejected_force:,} force, {counts.rejected_torque:,} torque), {counts.exact_checks:,} exact checks, "
        f"[green]{counts.force_closure:,} force closure[/]{undecided} in {summary.elapsed_s:.2f} s "
        f"({summary.grasps_per_second:,.0f} grasps/s)"
        + (f"\nwrote {summary.output} and {summary.contacts_output}" if written else "; rating them"),
        highlight=False,
    )
