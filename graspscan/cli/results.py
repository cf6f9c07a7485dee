"""``graspscan quality`` and ``graspscan export``: a finished run's grasps rated, or written out with their fingers."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Optional

import typer

from . import application
from .application import app
from .edge import CommandEdge
from .options import AllowChangedMesh, ExportFormat, GraspsFile, MeshOfRun, MinMargin, Quiet, Top, TopBy, Workers
from .progress import quality_progress, rating_hooks


def rate_grasps(path: Path, output: Optional[Path], quiet: bool, interrupted: str, **options) -> None:
    """``run_quality`` with a progress bar and a summary unless ``quiet``, inside the command's edge."""
    from ..analysis.quality_files import run_quality

    progress = None if quiet else quality_progress()
    with CommandEdge(interrupted, signals=True), progress or contextlib.nullcontext():
        hooks = rating_hooks(progress, options["workers"])
        summary = run_quality(path, output, **hooks, **options)
    print_quality_summary(summary, quiet)


def print_quality_summary(summary, quiet: bool) -> None:
    """What ``quality`` (or ``enumerate --quality``) rated, and the file it wrote."""
    chosen = f" (the top by {summary.by})" if summary.by else ""
    if not quiet and summary.robust is not None:
        r = summary.robust
        given = str(r["position_noise_given"])
        share = f" ({given} of the object's size {r['object_size']:.4g})" if given.endswith("%") else ""
        application.out.print(
            f"p_fc of {summary.rows:,} grasps{chosen} from {r['samples']:,} perturbed copies each in {summary.elapsed_s:.2f} s "
            f"(position noise {r['position_noise']:.4g}{share}, normal noise {r['normal_noise_deg']:g} deg, "
            f"friction noise {r['friction_noise']:g}, seed {r['seed']}; {r['undecided_copies']:,} undecided copies counted as not force closure)"
            f"\nwrote {summary.output}",
            highlight=False,
            markup=False,
        )
    elif not quiet:
        origin = ", ".join(f"{x:.6g}" for x in summary.origin)
        application.out.print(
            f"Ferrari-Canny bracket of {summary.rows:,} grasps{chosen} in {summary.elapsed_s:.2f} s "
            f"(torque origin ({origin}), length {summary.length:.6g}; widest bracket {100 * summary.widest:.2f}%)"
            f"\nwrote {summary.output}",
            highlight=False,
            markup=False,
        )


@app.command(short_help="Ferrari-Canny epsilon and volume of a run's grasps, bracketed.")
def quality(
    grasps: GraspsFile,
    output: Annotated[
        Optional[Path], typer.Option("-o", "--output", help="The new grasps Parquet [default: STEM.quality.parquet, with --robust STEM.robust.parquet, beside GRASPS].")
    ] = None,
    top: Top = None,
    by: TopBy = None,
    min_margin: MinMargin = None,
    torque_origin: Annotated[
        Optional[tuple[float, float, float]],
        typer.Option("--torque-origin", help="Torque reference point X Y Z [default: the closed mesh's centre of mass, else the contacts' centroid]."),
    ] = None,
    robust: Annotated[
        Optional[int],
        typer.Option("--robust", metavar="S", help="Instead of epsilon: p_fc, the share of S perturbed copies that are force closure, with its 95% Wilson interval."),
    ] = None,
    position_noise: Annotated[
        Optional[str],
        typer.Option("--position-noise", metavar="D", help="--robust: contact position std, mesh units or P% of the object's size [default: 1%]."),
    ] = None,
    normal_noise: Annotated[
        Optional[float], typer.Option("--normal-noise", metavar="DEG", help="--robust: normal tilt std in degrees [default: 5].")
    ] = None,
    friction_noise: Annotated[
        Optional[float], typer.Option("--friction-noise", metavar="F", help="--robust: mu times exp(F z), z standard normal [default: 0.1].")
    ] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="--robust: the perturbations' seed [default: 0].")] = None,
    mesh: MeshOfRun = None,
    allow_changed_mesh: AllowChangedMesh = False,
    workers: Workers = None,
    quiet: Quiet = False,
    volume: Annotated[
        bool, typer.Option("--volume", help="Also bracket the wrench space's volume (slower) [default: volume columns NaN].")
    ] = False,
) -> None:
    """Ferrari-Canny quality of a run's grasps, bracketed on the true friction cones.

    Writes the grasps (all, --top K or --min-margin X; in rank order) with
    epsilon_lo <= epsilon <= epsilon_hi (the largest origin-centred ball in
    the L1 grasp wrench space: normal forces summing to at most 1, torques
    about the torque origin divided by the object's largest distance from
    it), epsilon_width = (hi - lo) / hi (refined to at most 0.5%),
    volume_lo <= volume <= volume_hi (the space's 6-D volume; with
    --volume, NaN otherwise),
    quality_edges and quality_status (0 interior, 1 not interior: epsilon
    0, 2 flat: wrenches span fewer than 6 dimensions, 3 hull failed) to a
    new file, with a copy of the contacts beside it. The input is never
    overwritten. Without --top or --min-margin every row is rated, on the
    worker pool, streamed a block of rows at a time.

    With --robust S, instead: p_fc, the share of S perturbed copies of each
    grasp that the exact stage proves force closure (each contact slid on
    the surface by --position-noise, its normal tilted by --normal-noise,
    mu scaled by --friction-noise; undecided copies count as not force
    closure), p_fc_lo and p_fc_hi (its 95% Wilson interval) and
    p_fc_undecided; the file's other columns are kept. Seeded by --seed and
    each grasp's contact ids: the same for any --workers.
    """
    from ..run.enumeration import worker_count
    from ..record import ExecutionOptions
    from ..errors import OptionConflictError
    from ..validation import check_not_both

    with CommandEdge():
        check_not_both("--top", top, "--min-margin", min_margin)
        check_not_both("--robust", robust, "--torque-origin", torque_origin)
        noise = {"--position-noise": position_noise, "--normal-noise": normal_noise, "--friction-noise": friction_noise, "--seed": seed}
        loose = [name for name, value in noise.items() if value is not None]
        if robust is None and loose:
            raise OptionConflictError(f"{loose[0]} is an option of --robust S: give --robust S too")
        local_workers = worker_count(ExecutionOptions(workers=workers))
    rate_grasps(
        grasps, output, quiet, "workers stopped, no output written",
        top=top, min_margin=min_margin, by=by, torque_origin=torque_origin, mesh=mesh, workers=local_workers, volume=volume,
        allow_changed_mesh=allow_changed_mesh,
        robust=None if robust is None else {
            "samples": robust, "position_noise": position_noise, "normal_noise": normal_noise,
            "friction_noise": friction_noise, "seed": seed,
        },
    )


@app.command(short_help="Every grasp with its four fingers, as wide Parquet, JSON Lines or npz.")
def export(
    grasps: Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate (or quality).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="The file to write.")],
    fmt: Annotated[ExportFormat, typer.Option("--format", help="wide Parquet, JSON Lines or numpy npz.")] = ExportFormat.wide,
    by: Annotated[
        Optional[str],
        typer.Option("--by", metavar="COLUMN", help="Rows best first by this numeric column: largest first (margin, epsilon_lo, p_fc, ...), mu_min smallest first [default: rank order]."),
    ] = None,
) -> None:
    """One row per grasp with its four fingers' positions, inward normals and fingertip centres, and its span.

    wide and jsonl: i, j, k, l, p0_x .. p3_z, n0_x .. n3_z (the normals: each
    finger's approach direction), c0_x .. c3_z (the fingertip centres p - R n,
    R the run's --finger-radius; the contacts without one), span (the largest
    distance between two centres), margin and the file's other columns
    (quality, labels). npz: ids (K, 4), points (K, 4, 3), normals (K, 4, 3),
    centres (K, 4, 3), span (K,), margin (K,) and one (K,) array per other
    column.
    Rows are in rank order, or with --by best first by that column.
    """
    from ..analysis.export import export_grasps

    with CommandEdge():
        rows = export_grasps(grasps, fmt.value, output, by=by)
    from ..io.order import direction

    order = f" by {by}, {direction(by)}" if by else ""
    application.out.print(f"wrote {rows:,} grasps{order} to {output}", highlight=False, markup=False)
