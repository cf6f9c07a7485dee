"""The ``graspscan`` command line: parses options, calls the library, prints.

No numerics here. Library errors (``GraspscanError``) become one red line on
stderr and exit status 1; usage errors exit 2 (click's convention).
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import warnings
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from . import __version__
from .constants import DEFAULT_FRICTION_ANGLE_DEG
from .errors import GraspscanError, InvalidInputError

app = typer.Typer(
    name="graspscan",
    help="Every four-finger force-closure grasp of an object: the positive-span filter, then an exact SOCP test.",
    context_settings={"help_option_names": ["-h", "--help"]},
    rich_markup_mode=None,  # help texts are plain: "[default: ...]" must not be read as markup
    pretty_exceptions_show_locals=False,
    no_args_is_help=True,
    add_completion=False,
)
out = Console()
err = Console(stderr=True)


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


def _version(value: bool) -> None:
    if value:
        out.print(f"graspscan {__version__}")
        raise typer.Exit()


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    err.print(f"[yellow]warning:[/] {message}", highlight=False)


@app.callback()
def main(
    version: Annotated[
        Optional[bool], typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = None,
) -> None:
    """graspscan: exact four-finger force-closure grasps."""
    warnings.showwarning = _one_line_warning


def fail(error: Exception) -> typer.Exit:
    """One red line on stderr (the message is not read as markup) and exit status 1."""
    err.print(f"[red]error:[/] {escape(str(error))}", highlight=False, soft_wrap=True)
    return typer.Exit(code=1)


def resolve_mu(mu: float | None, friction_angle: float | None) -> float:
    """--mu or --friction-angle (degrees); the paper's 10 degrees by default."""
    if mu is not None and friction_angle is not None:
        raise typer.BadParameter("give --mu or --friction-angle, not both")
    if mu is not None:
        return mu
    angle = DEFAULT_FRICTION_ANGLE_DEG if friction_angle is None else friction_angle
    if not 0.0 < angle < 90.0:
        raise InvalidInputError(f"--friction-angle must be between 0 and 90 degrees, got {angle}")
    return math.tan(math.radians(angle))


MuOption = Annotated[Optional[float], typer.Option("--mu", help="Coulomb friction coefficient (> 0).")]
AngleOption = Annotated[
    Optional[float], typer.Option("--friction-angle", help="Friction cone half angle in degrees [default: 10].")
]
SeedOption = Annotated[int, typer.Option("--seed", help="Random seed for contact sampling.")]
SamplerOption = Annotated[
    Optional[Sampler],
    typer.Option(
        "--sampler",
        help="Meshes: facet (the paper's scheme, default) or area (uniform on area); "
        "point clouds: fps (farthest-point, default) or uniform.",
    ),
]
NormalsOption = Annotated[
    NormalsMode,
    typer.Option(
        "--normals",
        help="Meshes: face normals, or smooth (interpolated) for curved meshes. Point clouds: the file's normals "
        "when it has them, else estimated; estimate or given to insist.",
    ),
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


class _TerminateAsInterrupt:
    """SIGTERM raises KeyboardInterrupt in the main thread, like Ctrl-C."""

    def __enter__(self):
        def handler(signum, frame):
            raise KeyboardInterrupt

        self.previous = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, *exc):
        signal.signal(signal.SIGTERM, self.previous)


def _progress_hooks(progress: Progress) -> dict:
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

    return {"on_start": on_start, "on_chunk": on_chunk, "on_resume": on_resume}


def _progress() -> Progress:
    return Progress(
        TextColumn("[bold]grasps"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("force closure [green]{task.fields[found]:,}"),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=err,
        transient=True,
    )


def _resume_hint(request) -> str:
    """How to continue a run that stopped with finished chunks in its checkpoint ('' if none)."""
    from .checkpoint import checkpoint_path_for

    if request is None or not request.checkpoint or not any(checkpoint_path_for(request.output).glob("chunks-*")):
        return ""
    return f"; finished chunks kept in {checkpoint_path_for(request.output)}: the same command with --resume continues"


@app.command("enumerate")
def enumerate_command(
    mesh: Annotated[
        Optional[Path],
        typer.Argument(help="Mesh file (STL, OBJ, PLY, OFF, GLB/GLTF) or point cloud (PLY, XYZ/TXT/CSV, NPY, Parquet, PCD)."),
    ] = None,
    n: Annotated[int, typer.Option("-n", help="Number of contacts to sample.")] = 100,
    mu: MuOption = None,
    friction_angle: AngleOption = None,
    seed: SeedOption = 0,
    sampler: SamplerOption = None,
    normals: NormalsOption = NormalsMode.face,
    neighbors: NeighborsOption = None,
    min_planarity: MinPlanarityOption = None,
    contacts: Annotated[
        Optional[Path], typer.Option("--contacts", help="Contacts Parquet or text file (x y z nx ny nz) instead of sampling.")
    ] = None,
    output: Annotated[Optional[Path], typer.Option("-o", "--output", help="Grasps Parquet [default: ./STEM.parquet].")] = None,
    workers: Annotated[Optional[int], typer.Option("--workers", help="Worker processes [default: all cores].")] = None,
    chunk_size: Annotated[Optional[int], typer.Option("--chunk-size", help="Grasps per chunk.")] = None,
    no_filter: Annotated[bool, typer.Option("--no-filter", help="Send every grasp to the exact test.")] = False,
    scheduler: Annotated[
        Optional[str],
        typer.Option(
            "--scheduler",
            help="Run the chunks on this Dask scheduler's cluster (tcp://HOST:PORT) instead of local workers; "
            "needs pip install 'graspscan\\[dask]'.",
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
        typer.Option("--checkpoint-interval", help="Seconds of finished chunks per checkpoint write \\[default: 10]."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no summary.")] = False,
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
    """
    from .checkpoint import DEFAULT_CHECKPOINT_INTERVAL_S
    from .errors import CheckpointError
    from .runs import EnumerateRequest, default_output_path, run_enumerate

    if mesh is None and contacts is None:
        raise typer.BadParameter("give a MESH or --contacts FILE")
    if scheduler is not None and workers is not None:
        raise typer.BadParameter("give --workers or --scheduler, not both")
    if no_checkpoint and (resume or checkpoint_interval is not None):
        raise typer.BadParameter("--no-checkpoint leaves nothing to resume from or to write")
    request = None
    try:
        friction = resolve_mu(mu, friction_angle)
        source = contacts if contacts is not None else mesh
        request = EnumerateRequest(
            output=output if output is not None else default_output_path(source),
            mu=friction,
            mesh_path=mesh,
            contacts_path=contacts,
            n=n,
            seed=seed,
            sampler=sampler.value if sampler else None,
            normals=normals.value,
            neighbors=neighbors,
            min_planarity=min_planarity,
            workers=workers,
            chunk_size=chunk_size,
            use_filter=not no_filter,
            scheduler=scheduler,
            checkpoint=not no_checkpoint,
            checkpoint_interval_s=DEFAULT_CHECKPOINT_INTERVAL_S if checkpoint_interval is None else checkpoint_interval,
            resume=resume,
        )
        progress = None if quiet else _progress()
        with _TerminateAsInterrupt(), progress or contextlib.nullcontext():
            summary = run_enumerate(request, **(_progress_hooks(progress) if progress else {}))
    except KeyboardInterrupt:
        err.print(f"[red]interrupted:[/] workers stopped, no output written{escape(_resume_hint(request))}", highlight=False)
        raise typer.Exit(code=130) from None
    except CheckpointError as error:
        raise fail(error) from None
    except GraspscanError as error:
        raise fail(GraspscanError(f"{error}{_resume_hint(request)}")) from None
    if not quiet:
        counts = summary.counts
        resumed = f", {summary.resumed:,} of them from the checkpoint" if summary.resumed else ""
        out.print(
            f"{summary.total:,} grasps{resumed}: {counts.rejected_force + counts.rejected_torque:,} rejected by the filter "
            f"({counts.rejected_force:,} force, {counts.rejected_torque:,} torque), {counts.exact_checks:,} exact checks, "
            f"[green]{counts.force_closure:,} force closure[/] in {summary.elapsed_s:.2f} s "
            f"({summary.grasps_per_second:,.0f} grasps/s)\nwrote {summary.output} and {summary.contacts_output}",
            highlight=False,
        )


@app.command()
def bench(
    meshes: Annotated[Optional[list[Path]], typer.Argument(help="Meshes to bench [default: the six bundled objects].")] = None,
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
) -> None:
    """The paper's Table 1 experiment: unfiltered vs filtered pipeline on the same grasps."""
    import json

    from .bench import (
        DEFAULT_BENCH_GRASPS,
        TABLE_COLUMNS,
        bench_object,
        bench_report,
        bundled_objects,
        markdown_table,
        object_for_path,
        table_rows,
    )
    from .pipeline import default_workers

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
                    )
                )
        parameters = {
            "n": n, "mu": friction, "friction_angle_deg": math.degrees(math.atan(friction)), "seed": seed,
            "grasps": "full" if full else sample, "meshes": [str(o.path) for o in objects],
        }
        report = bench_report(results, parameters, worker_count)
        if json_path:
            _write_text(json_path, json.dumps(report, indent=2) + "\n")
        if markdown_path:
            _write_text(markdown_path, markdown_table(report))
    except KeyboardInterrupt:
        err.print("[red]interrupted[/]", highlight=False)
        raise typer.Exit(code=130) from None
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
    mismatches = sum(r.mismatches for r in results)
    out.print(f"mismatches between the pipelines: {mismatches}", highlight=False)
    if mismatches:
        raise typer.Exit(code=1)


def _write_text(path: Path, text: str) -> None:
    from .errors import OutputError

    try:
        path.write_text(text)
    except OSError as error:
        raise OutputError(f"cannot write {path}: {error.strerror}") from None


@app.command()
def sample(
    mesh: Annotated[Path, typer.Argument(help="Mesh file or point cloud.")],
    n: Annotated[int, typer.Option("-n", help="Number of contacts.")] = 100,
    seed: SeedOption = 0,
    sampler: SamplerOption = None,
    normals: NormalsOption = NormalsMode.face,
    neighbors: NeighborsOption = None,
    min_planarity: MinPlanarityOption = None,
    output: Annotated[Path, typer.Option("-o", "--output", help="Contacts Parquet to write.")] = Path("contacts.parquet"),
) -> None:
    """Sample n contacts on a mesh or a point cloud and write them as a contacts Parquet."""
    from .contacts import write_contacts_parquet
    from .objects import load_object, sample_object

    try:
        obj = load_object(mesh, normals.value, neighbors)
        contacts = sample_object(
            obj, n, rng=seed, sampler=sampler.value if sampler else None, normals=normals.value,
            min_planarity=min_planarity,
        )
        write_contacts_parquet(contacts, output)
    except GraspscanError as error:
        raise fail(error) from None
    out.print(f"wrote {len(contacts)} contacts to {output}", highlight=False)


@app.command()
def check(
    contacts: Annotated[Path, typer.Argument(help="Contacts Parquet or text file.")],
    i: Annotated[int, typer.Argument(help="First contact id.")],
    j: Annotated[int, typer.Argument(help="Second contact id.")],
    k: Annotated[int, typer.Argument(help="Third contact id.")],
    l: Annotated[int, typer.Argument(help="Fourth contact id.")],
    mu: MuOption = None,
    friction_angle: AngleOption = None,
) -> None:
    """One grasp: the outcome of each of the paper's five tests, the margin and the verdict."""
    from .closure import force_closure_margin
    from .constants import tol
    from .contacts import read_contacts
    from .span import five_test_outcomes, friction_half_angle

    try:
        friction = resolve_mu(mu, friction_angle)
        table = read_contacts(contacts)
        ids = [i, j, k, l]
        if len(set(ids)) < 4 or min(ids) < 0 or max(ids) >= len(table):
            raise InvalidInputError(f"contact ids must be 4 distinct ids in 0..{len(table) - 1}, got {ids}")
        points, normals = table.points[ids], table.normals[ids]
        outcomes = five_test_outcomes(points, normals, friction_half_angle(friction))
        margin = float(force_closure_margin(points, normals, friction))
    except GraspscanError as error:
        raise fail(error) from None
    names = ["force space (§4)"] + [f"torque space about contact {c} (§5)" for c in ids]
    report = Table(title=f"grasp {ids}, mu = {friction:.6g}")
    report.add_column("test")
    report.add_column("outcome")
    for name, passed in zip(names, outcomes):
        report.add_row(name, "[green]passes[/]" if passed else "[red]rejects[/]")
    out.print(report)
    verdict = "force closure" if margin > tol.margin else "not force closure"
    filter_word = "passes" if all(outcomes) else "rejects"
    out.print(f"filter {filter_word}; exact margin {margin:.6g}; verdict: {verdict}", highlight=False)
    if not all(outcomes) and margin > tol.margin:  # would be a soundness bug: say so loudly
        err.print("[red]filter rejected a force-closure grasp: please report this[/]")
        raise typer.Exit(code=1)


@app.command()
def info(path: Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate.")]) -> None:
    """The run's metadata and counts, readable."""
    from .output import read_run_metadata

    try:
        metadata = read_run_metadata(path)
    except GraspscanError as error:
        raise fail(error) from None
    counts = metadata.pop("counts", {})
    table = Table(title=str(path), show_header=False)
    for key, value in metadata.items():
        table.add_row(key, f"{value}")
    for key, value in counts.items():
        table.add_row(f"count: {key}", f"{value:,}")
    out.print(table)


@app.command()
def show(
    grasps: Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate.")],
    rank: Annotated[Optional[int], typer.Option("--rank", help="The grasp of this margin rank, 0 = largest \\[default: 0].")] = None,
    grasp: Annotated[
        Optional[tuple[int, int, int, int]], typer.Option("--grasp", help="The grasp of these four contact ids (in the file or not).")
    ] = None,
    output: Annotated[
        Optional[Path], typer.Option("-o", "--output", help="glTF binary scene \\[default: ./STEM.rankR.glb if no picture is asked for].")
    ] = None,
    mesh: Annotated[Optional[Path], typer.Option("--mesh", help="The object's mesh \\[default: the one the run recorded].")] = None,
    png: Annotated[Optional[Path], typer.Option("--png", help="A picture of the grasp (needs graspscan\\[viz]).")] = None,
    summary_png: Annotated[
        Optional[Path], typer.Option("--summary-png", help="Margins histogram and contact use of all grasps (needs graspscan\\[viz]).")
    ] = None,
) -> None:
    """See a grasp: the mesh, its four contacts and their friction cones as a glTF scene or a picture.

    Cones have their apex at the contact and open outward, along the line of
    the inward normal, with the run's half angle arctan(mu).
    """
    from .show import describe_grasp, show_run

    try:
        result = show_run(grasps, rank=rank, ids=grasp, scene=output, mesh=mesh, png=png, summary_png=summary_png)
    except GraspscanError as error:
        raise fail(error) from None
    if result.view is not None:
        out.print(describe_grasp(result.view), highlight=False)
    for path in result.written:
        out.print(f"wrote {path}", highlight=False, markup=False)


def run() -> None:  # pragma: no cover - console entry for python -m
    sys.exit(app())


if __name__ == "__main__":  # pragma: no cover
    run()
