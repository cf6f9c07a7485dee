"""The ``graspscan`` command line: parses options, calls the library, prints.

No numerics here. Library errors (``GraspscanError``) become one red line on
stderr and exit status 1; usage errors exit 2 (click's convention).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import warnings
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from .. import __version__
from ..constants import DEFAULT_FRICTION_ANGLE_DEG
from ..errors import GraspscanError, InvalidInputError
from ..validation import check_extension, check_mu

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


def escape(text: str) -> str:
    """rich's markup escape, imported when needed."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


def Table(*args, **kwargs):  # noqa: N802 - stands in for rich.table.Table
    """rich's Table, imported when a command draws one."""
    from rich.table import Table as RichTable

    return RichTable(*args, **kwargs)


out = _LazyConsole()
err = _LazyConsole(stderr=True)


class Sampler(str, Enum):
    facet = "facet"
    area = "area"
    fps = "fps"  # point clouds: farthest-point sampling
    uniform = "uniform"  # point clouds: uniform over the points


class NormalsMode(str, Enum):
    face = "face"
    smooth = "smooth"
    estimate = "estimate"  # point clouds: estimate even when the file has normals
    given = "given"  # point clouds: the file's normals (an error if it has none)


class ExactMethod(str, Enum):
    auto = "auto"
    clarabel = "clarabel"


def _version(value: bool) -> None:
    if value:
        typer.echo(f"graspscan {__version__}")
        raise typer.Exit()


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    label = "advice" if category.__name__ == "SamplingAdvice" else "warning"  # no import of sampling.py here
    err.print(f"[yellow]{label}:[/] {escape(str(message))}", highlight=False, soft_wrap=True)


@app.callback()
def main(
    version: Annotated[
        Optional[bool], typer.Option("--version", "-V", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = None,
) -> None:
    """graspscan: exact four-finger force-closure grasps."""
    warnings.showwarning = _one_line_warning


def plural(count: int, noun: str) -> str:
    """``1 grasp``, ``2 grasps``, ``10,626 grasps``."""
    return f"{count:,} {noun}" if count == 1 else f"{count:,} {noun}s"


def fail(error: Exception) -> typer.Exit:
    """One red line on stderr (the message is not read as markup) and exit status 1."""
    err.print(f"[red]error:[/] {escape(str(error))}", highlight=False, soft_wrap=True)
    return typer.Exit(code=1)


def resolve_mu(mu: float | None, friction_angle: float | None) -> float:
    """--mu or --friction-angle (degrees); the paper's 10 degrees by default."""
    if mu is not None and friction_angle is not None:
        raise typer.BadParameter("give --mu or --friction-angle, not both")
    if mu is not None:
        return check_mu(mu)
    angle = DEFAULT_FRICTION_ANGLE_DEG if friction_angle is None else friction_angle
    if not 0.0 < angle < 90.0:
        raise InvalidInputError(f"--friction-angle must be between 0 and 90 degrees, got {angle}")
    return check_mu(math.tan(math.radians(angle)))


MuOption = Annotated[Optional[float], typer.Option("--mu", help="Coulomb friction coefficient (> 0).")]
AngleOption = Annotated[
    Optional[float], typer.Option("--friction-angle", help="Friction cone half angle in degrees [default: 10].")
]
SeedOption = Annotated[int, typer.Option("--seed", help="Random seed for contact sampling.")]
SAMPLER_HELP = (
    "meshes: facet, the paper's scheme, the same share of contacts on every planar facet whatever its area (meshes of "
    "few, large faces), or area, uniform over the area (scanned or finely triangulated meshes); point clouds: fps "
    "(farthest-point) or uniform"
)
SamplerOption = Annotated[
    Optional[Sampler], typer.Option("--sampler", help=f"{SAMPLER_HELP} [default: facet for a mesh, fps for a cloud].")
]
NORMALS_OPTION = typer.Option(
    "--normals",
    help="Meshes: face normals, or smooth (interpolated) for curved meshes [default: face]. Point clouds: the "
    "file's normals when it has them, else estimated; estimate or given to insist.",
)
NormalsOption = Annotated[
    NormalsMode,
    NORMALS_OPTION,
]
NeighborsOption = Annotated[
    Optional[int],
    typer.Option("--neighbors", help="Point clouds: PCA neighbourhood K for the normals [default: 16, more when noisy]."),
]
MinPlanarityOption = Annotated[
    Optional[float],
    typer.Option(
        "--min-planarity",
        help="Point clouds: contacts only where the point and its neighbours are this planar, in [0, 1] "
        "[default: 0.99, lower on a noisy cloud].",
    ),
]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like a Ctrl-C (so the same clean-up runs)."""


def _interrupt_exit_code(error: KeyboardInterrupt) -> int:
    """128 + the signal's number, the shell's convention: 143 for SIGTERM, 130 for Ctrl-C."""
    return 128 + (signal.SIGTERM if isinstance(error, Terminated) else signal.SIGINT)


class _TerminateAsInterrupt:
    """SIGTERM raises ``Terminated`` (a KeyboardInterrupt) in the main thread, like Ctrl-C.

    SIGINT is made to interrupt too: a job started with ``&`` from a
    non-interactive shell inherits it ignored, and ``kill -INT`` would then do
    nothing while the run goes on.
    """

    def __enter__(self):
        def handler(signum, frame):
            raise Terminated

        self.previous = signal.signal(signal.SIGTERM, handler)
        self.previous_interrupt = signal.signal(signal.SIGINT, signal.default_int_handler)
        return self

    def __exit__(self, *exc):
        signal.signal(signal.SIGTERM, self.previous)
        signal.signal(signal.SIGINT, self.previous_interrupt)


def _progress_hooks(progress) -> dict:
    """``run_enumerate`` callbacks that drive the progress bar."""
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


def _progress():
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
        console=err.console,
        transient=True,
    )


def _rank_range(text: str | None) -> tuple[int | None, int | None] | None:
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


def _resume_hint(request) -> str:
    """How to continue a run that stopped with finished chunks in its checkpoint ('' if none)."""
    from ..run.checkpoint import checkpoint_path_for

    if request is None or not request.checkpoint or not Path(request.output).name:
        return ""
    if not any(checkpoint_path_for(request.output).glob("chunks-*")):
        return ""
    return f"; finished chunks kept in {checkpoint_path_for(request.output)}: the same command with --resume continues"


@app.command("enumerate", short_help="Every force-closure grasp of n contacts, to Parquet.")
def enumerate_command(
    mesh: Annotated[Optional[Path], typer.Argument(
            help="Mesh file (STL, OBJ, PLY, OFF, GLB/GLTF) or point cloud (PLY, XYZ/TXT/CSV, NPY, Parquet, PCD).",
            readable=False,
        )] = None,
    n: Annotated[Optional[int], typer.Option("-n", help="Number of contacts to sample [default: 100].")] = None,
    mu: MuOption = None,
    friction_angle: AngleOption = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Random seed for contact sampling [default: 0].")] = None,
    sampler: SamplerOption = None,
    normals: Annotated[Optional[NormalsMode], NORMALS_OPTION] = None,
    neighbors: NeighborsOption = None,
    min_planarity: MinPlanarityOption = None,
    contacts: Annotated[
        Optional[Path],
        typer.Option("--contacts", help="Contacts Parquet or text file (x y z nx ny nz) instead of sampling.", readable=False),
    ] = None,
    output: Annotated[
        Optional[Path],
        typer.Option("-o", "--output", help="Grasps Parquet [default: ./STEM.parquet; ./STEM.grasps.parquet with --contacts]."),
    ] = None,
    workers: Annotated[Optional[int], typer.Option("--workers", help="Worker processes [default: all cores].")] = None,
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
    no_margin: Annotated[
        bool, typer.Option("--no-margin", help="Verdicts only: no margin column (the fastest run).")
    ] = False,
    certificates: Annotated[
        bool,
        typer.Option(
            "--certificates", help="Store each row's proof: a forces column (12 float64); graspscan verify re-checks it."
        ),
    ] = False,
    exact: Annotated[
        ExactMethod, typer.Option("--exact", help="Exact stage: auto (the batched interior-point method, Clarabel for what it leaves) or clarabel (Clarabel for every grasp).")
    ] = ExactMethod.auto,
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
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no summary.")] = False,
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

    Before the first chunk it prints the number of grasps and how long they
    take at this machine's rate (from a short timed sample). C(n, 4) grows
    as n^4: a run of more than 1e12 grasps starts only with --yes.
    """
    from ..run.checkpoint import DEFAULT_CHECKPOINT_INTERVAL_S
    from ..errors import CheckpointError, OutputInUseError
    from ..run.request import EnumerateRequest, check_request_paths, default_output_path, run_enumerate
    from ..run.executors import default_workers

    if mesh is None and contacts is None:
        raise typer.BadParameter("give a MESH or --contacts FILE")
    labelled_sample = sample_rejected is not None  # --seed also draws the --sample-rejected fraction
    sampling = [
        name
        for name, value in (
            ("-n", n), ("--seed", None if labelled_sample else seed), ("--sampler", sampler), ("--normals", normals),
            ("--neighbors", neighbors), ("--min-planarity", min_planarity),
        )
        if value is not None
    ]
    if contacts is not None and sampling:
        err.print(
            f"error: {', '.join(sampling)} only apply to sampling on a MESH; --contacts {escape(str(contacts))} gives the contacts",
            highlight=False, soft_wrap=True,
        )
        raise typer.Exit(code=2)
    if scheduler is not None and workers is not None:
        raise typer.BadParameter("give --workers or --scheduler, not both")
    if no_checkpoint and (resume or checkpoint_interval is not None):
        raise typer.BadParameter("--no-checkpoint leaves nothing to resume from or to write")
    rank_range = _rank_range(ranks)
    if all_grasps and sample_rejected is not None:
        raise typer.BadParameter("give --all-grasps or --sample-rejected, not both")
    labelled = 1.0 if all_grasps else sample_rejected
    if labelled is not None and with_quality:
        raise typer.BadParameter("--quality rates force-closure grasps; run graspscan quality on a labelled file instead")
    if no_margin and with_quality:
        raise typer.BadParameter("--quality picks grasps by margin; drop --no-margin (or run graspscan quality on the file)")
    request = None
    try:
        friction = resolve_mu(mu, friction_angle)
        source = contacts if contacts is not None else mesh
        request = EnumerateRequest(
            output=output if output is not None else default_output_path(source, contacts_file=contacts is not None),
            mu=friction,
            mesh_path=mesh,
            contacts_path=contacts,
            n=100 if n is None else n,
            seed=0 if seed is None else seed,
            sampler=sampler.value if sampler else None,
            normals=(normals or NormalsMode.face).value,
            neighbors=neighbors,
            min_planarity=min_planarity,
            workers=workers,
            chunk_size=chunk_size,
            use_filter=not no_filter,
            scheduler=scheduler,
            checkpoint=not no_checkpoint,
            checkpoint_interval_s=DEFAULT_CHECKPOINT_INTERVAL_S if checkpoint_interval is None else checkpoint_interval,
            resume=resume,
            margin=not no_margin,
            certificates=certificates,
            exact_method=exact.value,
            ranks=rank_range,
            yes=yes,
            labelled=labelled,
        )
        check_request_paths(request)  # an output that is an input is the worse mistake: said first
        check_extension(request.output, "-o", "Parquet", (".parquet",))
        progress = None if quiet else _progress()
        with _TerminateAsInterrupt(), progress or contextlib.nullcontext():
            summary = run_enumerate(request, **(_progress_hooks(progress) if progress else {}))
    except KeyboardInterrupt as error:
        err.print(f"[red]interrupted:[/] workers stopped, no output written{escape(_resume_hint(request))}", highlight=False)
        raise typer.Exit(code=_interrupt_exit_code(error)) from None
    except MemoryError:
        raise fail(GraspscanError(f"out of memory{_memory_hint(n) if contacts is None else ''}; nothing was written")) from None
    except (CheckpointError, OutputInUseError) as error:
        raise fail(error) from None
    except GraspscanError as error:
        raise fail(GraspscanError(f"{error}{_resume_hint(request)}")) from None
    if not quiet:
        counts = summary.counts
        resumed = f", {summary.resumed:,} of them from the checkpoint" if summary.resumed else ""
        undecided = f" ({counts.undecided:,} undecided, not written)" if counts.undecided else ""
        out.print(
            f"{plural(summary.total, 'grasp')}{resumed}: {counts.rejected_force + counts.rejected_torque:,} rejected by the filter "
            f"({counts.rejected_force:,} force, {counts.rejected_torque:,} torque), {counts.exact_checks:,} exact checks, "
            f"[green]{counts.force_closure:,} force closure[/]{undecided} in {summary.elapsed_s:.2f} s "
            f"({summary.grasps_per_second:,.0f} grasps/s)\nwrote {summary.output} and {summary.contacts_output}",
            highlight=False,
        )
    if with_quality:
        # Post-processing the finished file: it is read whole, then replaced atomically with the rated one.
        _rate_grasps(
            summary.output, summary.output, quiet, f"{summary.output} stays as enumerate wrote it, without quality",
            replace_input=True, workers=workers or default_workers(),
        )


def _memory_hint(n: int) -> str:
    return f" (n = {n:,} contacts, C(n, 4) = {math.comb(n, 4):,} grasps)" if n >= 4 else ""


@app.command(short_help="The paper's Table 1 on this machine: unfiltered vs filtered.")
def bench(
    meshes: Annotated[
        Optional[list[Path]],
        typer.Argument(help="Meshes to bench [default: the six bundled objects].", metavar="MESH", show_default=False, readable=False),
    ] = None,
    n: Annotated[int, typer.Option("-n", help="Contacts per object.")] = 100,
    mu: MuOption = None,
    friction_angle: AngleOption = None,
    seed: SeedOption = 0,
    grasps: Annotated[
        Optional[int], typer.Option("--grasps", help="Random distinct grasps per object [default: 200,000].")
    ] = None,
    full: Annotated[bool, typer.Option("--full", help="All C(n, 4) grasps of each object.")] = False,
    workers: Annotated[Optional[int], typer.Option("--workers", help="Worker processes [default: all cores].")] = None,
    json_path: Annotated[Optional[Path], typer.Option("--json", help="Write every figure as JSON.")] = None,
    markdown_path: Annotated[Optional[Path], typer.Option("--markdown", help="Write the table as Markdown.")] = None,
    normals: Annotated[
        str, typer.Option("--normals", help="auto (smooth for the bundled torus), face or smooth.")
    ] = "auto",
    no_margin: Annotated[bool, typer.Option("--no-margin", help="Verdicts only, as enumerate --no-margin.")] = False,
    exact: Annotated[
        ExactMethod, typer.Option("--exact", help="Exact stage: auto (the batched interior-point method, Clarabel for what it leaves) or clarabel (Clarabel for every grasp).")
    ] = ExactMethod.auto,
) -> None:
    """The paper's Table 1 experiment: unfiltered vs filtered pipeline on the same grasps."""
    import json

    from ..run.bench import (
        DEFAULT_BENCH_GRASPS,
        TABLE_COLUMNS,
        bench_object,
        bench_report,
        bundled_objects,
        markdown_table,
        object_for_path,
        table_rows,
    )
    from ..run.executors import default_workers
    from ..run.chunk import ExactOptions

    if full and grasps is not None:
        raise typer.BadParameter("give --grasps or --full, not both")
    if normals not in ("auto", "face", "smooth"):
        raise typer.BadParameter("--normals must be auto, face or smooth")
    try:
        friction = resolve_mu(mu, friction_angle)
        if n < 4:
            raise InvalidInputError(f"n must be at least 4 for four-finger grasps, got {n}")
        if grasps is not None and grasps < 1:
            raise InvalidInputError(f"--grasps must be >= 1, got {grasps}")
        if workers is not None and workers < 1:  # as enumerate: 0 is no worker, not every core
            raise InvalidInputError(f"workers must be >= 1, got {workers}")
        objects = [object_for_path(p, normals) for p in meshes] if meshes else bundled_objects()
        sample = None if full else (grasps or DEFAULT_BENCH_GRASPS)
        worker_count = workers or default_workers()
        results = []
        with _TerminateAsInterrupt(), _progress() as progress:
            hooks = _progress_hooks(progress)
            for item in objects:
                results.append(
                    bench_object(
                        item, n=n, mu=friction, seed=seed, grasps=sample, workers=worker_count,
                        on_start=lambda label, total: hooks["on_start"](total), on_chunk=hooks["on_chunk"],
                        exact=ExactOptions(margin=not no_margin, method=exact.value),
                    )
                )
        parameters = {
            "n": n, "mu": friction, "friction_angle_deg": math.degrees(math.atan(friction)), "seed": seed,
            "grasps": "full" if full else sample, "meshes": [str(o.path) for o in objects],
            "margin": not no_margin, "exact": exact.value,
        }
        report = bench_report(results, parameters, worker_count)
        if json_path:
            _write_text(json_path, json.dumps(report, indent=2) + "\n")
        if markdown_path:
            _write_text(markdown_path, markdown_table(report))
    except KeyboardInterrupt as error:
        err.print("[red]interrupted[/]", highlight=False)
        raise typer.Exit(code=_interrupt_exit_code(error)) from None
    except GraspscanError as error:
        raise fail(error) from None
    table = Table(title=f"graspscan bench: n = {n}, mu = {friction:.4g}, {'all' if full else f'{sample:,} random'} grasps per object")
    for title, _, _ in TABLE_COLUMNS:
        table.add_column(title, justify="left" if title == "Object" else "right")
    for cells in table_rows(report):
        table.add_row(*cells)
    out.print(table)
    machine = report["machine"]
    out.print(f"{machine['cpu']}, {machine['cores']} cores, {worker_count} workers", highlight=False)
    mismatches = sum(r.mismatches + r.clarabel_mismatches for r in results)  # unfiltered vs filtered, batched vs Clarabel
    out.print(f"mismatches between the pipelines: {mismatches}", highlight=False)
    if mismatches:
        raise typer.Exit(code=1)


def _write_text(path: Path, text: str) -> None:
    from ..errors import OutputError

    try:
        path.write_text(text)
    except OSError as error:
        raise OutputError(f"cannot write {path}: {error.strerror}") from None


@app.command(short_help="Only the contacts: n sampled on a mesh.")
def sample(
    mesh: Annotated[Path, typer.Argument(help="Mesh file or point cloud.", readable=False)],
    n: Annotated[int, typer.Option("-n", help="Number of contacts.")] = 100,
    seed: SeedOption = 0,
    sampler: SamplerOption = None,
    normals: NormalsOption = NormalsMode.face,
    neighbors: NeighborsOption = None,
    min_planarity: MinPlanarityOption = None,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="Contacts file to write: .parquet, or .txt for text lines x y z nx ny nz.")
    ] = Path("contacts.parquet"),
) -> None:
    """Sample n contacts on a mesh or a point cloud and write them as a contacts Parquet (or text, for a .txt name)."""
    from ..io.contacts_file import write_contacts_parquet, write_contacts_text
    from ..surface.mesh import mesh_sha256
    from ..surface.objects import load_object, sample_object
    from ..io.paths import check_outputs_are_not_inputs

    try:
        check_outputs_are_not_inputs({"contacts output": output}, {"mesh": mesh})
        check_extension(output, "-o", "a contacts Parquet or text file", (".parquet", ".txt"))
        obj = load_object(mesh, normals.value, neighbors)
        used_sampler = sampler.value if sampler else None
        contacts = sample_object(
            obj, n, rng=seed, sampler=used_sampler, normals=normals.value, min_planarity=min_planarity
        )
        made = {"version": __version__, "mesh": str(mesh.resolve()), "mesh_sha256": mesh_sha256(mesh), "n": n, "seed": seed,
                "sampler": used_sampler, "normals": normals.value}
        if output.suffix.lower() == ".txt":
            write_contacts_text(contacts, output)
        else:
            write_contacts_parquet(contacts, output, metadata=made)
    except GraspscanError as error:
        raise fail(error) from None
    out.print(f"wrote {plural(len(contacts), 'contact')} to {output}", highlight=False)


@app.command(short_help="One grasp: the paper's five tests, the margin, the verdict.")
def check(
    file: Annotated[Path, typer.Argument(help="Contacts file (Parquet or text), or a grasps Parquet from enumerate.", readable=False)],
    ids: Annotated[
        Optional[list[int]], typer.Argument(help="The grasp's four contact ids I J K L.", metavar="ID", show_default=False)
    ] = None,
    rank: Annotated[
        Optional[int], typer.Option("--rank", help="The grasp of this lexicographic rank among the C(n, 4) (file order).")
    ] = None,
    best: Annotated[
        Optional[int], typer.Option("--best", help="Grasps file: the grasp at this place in margin order, 0 = largest.")
    ] = None,
    mu: Annotated[Optional[float], typer.Option("--mu", help="Coulomb friction coefficient [default: the run's].")] = None,
    friction_angle: Annotated[
        Optional[float], typer.Option("--friction-angle", help="Friction cone half angle in degrees [default: the run's, else 10].")
    ] = None,
) -> None:
    """One grasp: the outcome of each of the paper's five tests, the margin and the verdict.

    The friction is the run's, as the grasps file or the contacts file of an
    enumerate run records it (10 degrees for contacts from elsewhere);
    --mu or --friction-angle overrides it, with a note.
    """
    from ..analysis.check import check_target
    from ..exact import FORCE_CLOSURE, UNDECIDED, decide
    from ..filter.reasons import five_test_outcomes, friction_half_angle

    try:
        target = check_target(file, ids or None, rank=rank, best=best)
        given = mu is not None or friction_angle is not None
        friction = resolve_mu(mu, friction_angle) if given or target.run_mu is None else target.run_mu
        if given and target.run_mu is not None and not math.isclose(friction, target.run_mu, rel_tol=1e-12):
            err.print(f"note: mu = {friction:.6g} differs from the run's mu = {target.run_mu:.6g}", highlight=False)
        ids = list(target.ids)
        points, normals = target.contacts.points[ids], target.contacts.normals[ids]
        outcomes = five_test_outcomes(points, normals, friction_half_angle(friction))
        decided = decide(points[None], normals[None], friction)
        margin, code = float(decided.margin[0]), int(decided.verdict[0])
    except GraspscanError as error:
        raise fail(error) from None
    names = ["force space (§4)"] + [f"torque space about contact {c} (§5)" for c in ids]
    source = " (the run's)" if target.run_mu is not None and friction == target.run_mu else ""
    report = Table(title=f"grasp {ids}, mu = {friction:.6g}{source}")
    report.add_column("test")
    report.add_column("outcome")
    for name, passed in zip(names, outcomes):
        report.add_row(name, "[green]passes[/]" if passed else "[red]rejects[/]")
    out.print(report)
    verdict = {FORCE_CLOSURE: "force closure"}.get(code, "not force closure")
    if code == UNDECIDED:
        verdict += " (undecided: float64 proves neither)"
    filter_word = "passes" if all(outcomes) else "rejects"
    out.print(f"filter {filter_word}; exact margin {margin:.6g}; verdict: {verdict}", highlight=False)
    if not all(outcomes) and code == FORCE_CLOSURE:  # would be a soundness bug: say so loudly
        err.print("[red]filter rejected a force-closure grasp: please report this[/]")
        raise typer.Exit(code=1)


@app.command(short_help="A run's metadata and counts.")
def info(
    path: Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate.", readable=False)],
    as_json: Annotated[bool, typer.Option("--json", help="Print the metadata as JSON (for scripts).")] = False,
) -> None:
    """The run's metadata and counts, readable (every value in full)."""
    import json

    from rich.text import Text

    from ..io.metadata import check_contacts_pair, read_run_metadata

    try:
        metadata = read_run_metadata(path)
        check_contacts_pair(path, metadata)
    except GraspscanError as error:
        raise fail(error) from None
    if as_json:
        typer.echo(json.dumps(metadata, indent=2, sort_keys=True))
        return
    counts = metadata.pop("counts", {})
    table = Table(title=Text(printable(str(path))), show_header=False)
    table.add_column("key", no_wrap=True)
    table.add_column("value", overflow="fold")  # a sha256 or a path folds onto the next line, never cut to "…"
    for key, value in metadata.items():
        shown = f"{value:,}" if isinstance(value, int) and not isinstance(value, bool) else f"{value}"
        table.add_row(Text(printable(str(key))), Text(printable(shown)))
    for key, value in counts.items():
        shown = f"{value:,}" if isinstance(value, int) else printable(f"{value}")  # a later version's count: any JSON
        table.add_row(Text(f"count: {printable(str(key))}"), Text(shown))
    out.print(table)


def printable(text: str) -> str:
    """``text`` with every control or format character (ANSI escapes, bidi marks, newlines) as a ``\\x..`` escape."""
    import unicodedata

    return "".join(
        character.encode("unicode_escape").decode("ascii")
        if unicodedata.category(character) in ("Cc", "Cf", "Cs", "Zl", "Zp")
        else character
        for character in text
    )


@app.command(short_help="Re-check every row's force-closure proof.")
def verify(
    grasps: Annotated[
        Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate --certificates.", readable=False)
    ],
) -> None:
    """Re-check every row's force-closure proof against the contacts file beside it (mu from the metadata).

    Prints each row that fails and exits 1 if any does.
    """
    from ..analysis.verify import verify_file

    try:
        report = verify_file(grasps)
    except GraspscanError as error:
        raise fail(error) from None
    for failure in report.failures:
        err.print(f"row {failure.row} {failure.ids}: {failure.reason}", highlight=False, markup=False)
    if report.failed > len(report.failures):
        err.print(f"... and {report.failed - len(report.failures):,} more", highlight=False, markup=False)
    if not report.ok:
        err.print(f"{report.failed:,} of {report.rows:,} rows failed", highlight=False, markup=False)
        raise typer.Exit(code=1)
    out.print(f"{grasps}: all {report.rows:,} certificates prove force closure", highlight=False, markup=False)


@app.command(short_help="See a grasp: a glTF scene or a picture.")
def show(
    grasps: Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate.", readable=False)],
    best: Annotated[
        Optional[int], typer.Option("--best", help="The grasp at this place in margin order, 0 = largest [default: 0].")
    ] = None,
    rank: Annotated[Optional[int], typer.Option("--rank", hidden=True)] = None,  # the old name of --best: refused
    grasp: Annotated[
        Optional[tuple[int, int, int, int]], typer.Option("--grasp", help="The grasp of these four contact ids (in the file or not).")
    ] = None,
    output: Annotated[
        Optional[Path], typer.Option("-o", "--output", help="glTF binary scene [default: ./STEM.bestK.glb if no picture is asked for].")
    ] = None,
    mesh: Annotated[Optional[Path], typer.Option("--mesh", help="The object's mesh [default: the one the run recorded].", readable=False)] = None,
    png: Annotated[Optional[Path], typer.Option("--png", help="A picture of the grasp (needs graspscan[viz]).")] = None,
    summary_png: Annotated[
        Optional[Path], typer.Option("--summary-png", help="Margins histogram and contact use of all grasps (needs graspscan[viz]).")
    ] = None,
) -> None:
    """See a grasp: the mesh, its four contacts and their friction cones as a glTF scene or a picture.

    Cones have their apex at the contact and open outward, along the line of
    the inward normal, with the run's half angle arctan(mu).
    """
    from ..viz.show import show_run
    from ..viz.view import describe_grasp

    if rank is not None:
        err.print("error: show --rank is now --best K (the K-th largest margin); \"rank\" means the lexicographic rank")
        raise typer.Exit(code=2)
    try:
        from ..viz.show import check_show_paths

        outputs = {"scene": output, "picture": png, "summary picture": summary_png}
        existing = {role: path for role, path in outputs.items() if path is not None and path.exists()}
        if existing:  # only an existing file can be an input: that refusal is said before a wrong extension
            check_show_paths(grasps, mesh, existing)
        check_extension(output, "-o", "a glTF binary scene", (".glb",))
        check_extension(png, "--png", "a PNG picture", (".png",))
        check_extension(summary_png, "--summary-png", "a PNG picture", (".png",))
        result = show_run(grasps, best=best, ids=grasp, scene=output, mesh=mesh, png=png, summary_png=summary_png)
    except GraspscanError as error:
        raise fail(error) from None
    if result.view is not None:
        out.print(describe_grasp(result.view), highlight=False)
    for path in result.written:
        out.print(f"wrote {path}", highlight=False, markup=False)


class ExportFormat(str, Enum):
    wide = "wide"
    jsonl = "jsonl"
    npz = "npz"


def _quality_progress():
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn("[bold]quality"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=err.console,
        transient=True,
    )


def _rate_grasps(path: Path, output: Optional[Path], quiet: bool, interrupted: str, **options) -> None:
    """``quality_files.run_quality`` with a progress bar and a summary unless ``quiet``; errors as one line."""
    from ..analysis.quality_files import run_quality

    progress = None if quiet else _quality_progress()
    hooks = {}
    if progress is not None:
        task = progress.add_task("quality", total=None)
        hooks = {
            "on_start": lambda total: progress.update(task, total=total),
            "on_progress": lambda done: progress.update(task, completed=done),
        }
    try:
        with _TerminateAsInterrupt(), progress or contextlib.nullcontext():
            summary = run_quality(path, output, **hooks, **options)
    except KeyboardInterrupt:
        err.print(f"[red]interrupted:[/] {escape(interrupted)}", highlight=False)
        raise typer.Exit(code=130) from None
    except GraspscanError as error:
        raise fail(error) from None
    if not quiet:
        origin = ", ".join(f"{x:.6g}" for x in summary.origin)
        out.print(
            f"Ferrari-Canny bracket of {summary.rows:,} grasps in {summary.elapsed_s:.2f} s "
            f"(torque origin ({origin}), length {summary.length:.6g}; widest bracket {100 * summary.widest:.2f}%)"
            f"\nwrote {summary.output}",
            highlight=False,
            markup=False,
        )


@app.command(short_help="Ferrari-Canny epsilon and volume of a run's grasps, bracketed.")
def quality(
    grasps: Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate.")],
    output: Annotated[
        Optional[Path], typer.Option("-o", "--output", help="The new grasps Parquet [default: STEM.quality.parquet beside GRASPS].")
    ] = None,
    top: Annotated[Optional[int], typer.Option("--top", help="Only the K grasps of largest margin.")] = None,
    min_margin: Annotated[Optional[float], typer.Option("--min-margin", help="Only the grasps with margin >= X.")] = None,
    torque_origin: Annotated[
        Optional[tuple[float, float, float]],
        typer.Option("--torque-origin", help="Torque reference point X Y Z [default: the closed mesh's centre of mass, else the contacts' centroid]."),
    ] = None,
    mesh: Annotated[Optional[Path], typer.Option("--mesh", help="The object's mesh [default: the one the run recorded].")] = None,
    workers: Annotated[Optional[int], typer.Option("--workers", help="Worker processes [default: all cores].")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no summary.")] = False,
) -> None:
    """Ferrari-Canny quality of a run's grasps, bracketed on the true friction cones.

    Writes the grasps (all, --top K or --min-margin X; in rank order) with
    epsilon_lo <= epsilon <= epsilon_hi (the largest origin-centred ball in
    the L1 grasp wrench space: normal forces summing to at most 1, torques
    about the torque origin divided by the object's largest distance from
    it), epsilon_width = (hi - lo) / hi (refined to at most 2%),
    volume_lo <= volume <= volume_hi (the space's 6-D volume),
    quality_edges and quality_status (0 interior, 1 not interior: epsilon
    0, 2 flat: wrenches span fewer than 6 dimensions, 3 hull failed) to a
    new file, with a copy of the contacts beside it. The input is never
    overwritten.
    """
    from ..run.executors import default_workers

    if top is not None and min_margin is not None:
        raise typer.BadParameter("give --top or --min-margin, not both")
    _rate_grasps(
        grasps, output, quiet, "workers stopped, no output written",
        top=top, min_margin=min_margin, torque_origin=torque_origin, mesh=mesh, workers=workers or default_workers(),
    )


@app.command(short_help="Every grasp with its four fingers, as wide Parquet, JSON Lines or npz.")
def export(
    grasps: Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate (or quality).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="The file to write.")],
    fmt: Annotated[ExportFormat, typer.Option("--format", help="wide Parquet, JSON Lines or numpy npz.")] = ExportFormat.wide,
) -> None:
    """One row per grasp with its four fingers' positions and inward normals.

    wide and jsonl: i, j, k, l, p0_x .. p3_z, n0_x .. n3_z, margin and the
    file's other columns (quality, labels). npz: ids (K, 4), points (K, 4, 3),
    normals (K, 4, 3), margin (K,) and one (K,) array per other column.
    """
    from ..analysis.export import export_grasps

    try:
        rows = export_grasps(grasps, fmt.value, output)
    except GraspscanError as error:
        raise fail(error) from None
    out.print(f"wrote {rows:,} grasps to {output}", highlight=False, markup=False)


def run() -> None:  # pragma: no cover - console entry for python -m
    sys.exit(app())


if __name__ == "__main__":  # pragma: no cover
    run()
