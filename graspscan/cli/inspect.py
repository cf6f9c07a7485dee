"""``graspscan check``, ``info``, ``verify`` and ``show``: one grasp, a run's metadata, its proofs, a picture."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..constants import CRITICAL_FRICTION_WIDTH
from . import application
from .application import app
from .edge import CommandEdge
from .options import AllowChangedMesh, By, GraspsFile, MeshOfRun, RunFrictionAngle, RunMu
from .text import Table, printable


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
        Optional[int], typer.Option("--best", help="Grasps file: the grasp at this place in --by order (default margin), 0 = the best.")
    ] = None,
    by: By = None,
    mu: RunMu = None,
    friction_angle: RunFrictionAngle = None,
) -> None:
    """One grasp: the outcome of each of the paper's five tests, the margin and the verdict.

    The friction is the run's, as the grasps file or the contacts file of an
    enumerate run records it (10 degrees for contacts from elsewhere);
    --mu or --friction-angle overrides it, with a note.
    """
    from ..analysis.check import check_grasp
    from ..fingertips import span_text

    with CommandEdge():
        result = check_grasp(file, ids or None, rank=rank, best=best, mu=mu, friction_angle=friction_angle, by=by)
    if result.differs_from_run:
        application.err.print(f"note: mu = {result.mu:.6g} differs from the run's mu = {result.run_mu:.6g}", highlight=False)
    source = " (the run's)" if result.runs_mu else ""
    if result.place:
        application.out.print(result.place, highlight=False, markup=False)
    # the title on a line of its own: a table's title wraps at the table's width, mid-phrase
    title = f"grasp {list(result.ids)}, mu = {result.mu:.6g}{source}"
    application.out.print(title, highlight=False, markup=False, soft_wrap=True)
    report = Table()
    report.add_column("test")
    report.add_column("outcome")
    for name, passed in result.tests:
        report.add_row(name, "[green]passes[/]" if passed else "[red]rejects[/]")
    application.out.print(report)
    verdict = "force closure" if result.force_closure else "not force closure"
    if result.undecided:
        verdict += " (undecided: float64 proves neither)"
    filter_word = "passes" if result.filter_passes else "rejects"
    application.out.print(f"filter {filter_word}; exact margin {result.margin:.6g}; verdict: {verdict}", highlight=False)
    tips = result.fingertips
    for finger, contact in enumerate(result.ids):
        centre, direction = (", ".join(f"{v + 0.0:.6g}" for v in vector) for vector in (tips.centres[0, finger], tips.directions[0, finger]))
        application.out.print(f"finger {finger} (contact {contact}): centre ({centre}), approach direction ({direction})",
                              highlight=False, markup=False)
    application.out.print(span_text(float(tips.span[0]), result.finger_radius), highlight=False, markup=False)
    if result.overlapping:
        pairs = ", ".join(f"{a} and {b} (centres {d:.6g} apart)" for a, b, d in result.overlapping)
        application.out.print(
            f"fingertips of radius {result.finger_radius:.6g} overlap (centres closer than {2 * result.finger_radius:.6g}): "
            f"contacts {pairs}", highlight=False, markup=False,
        )
    for count, why in result.skips:
        application.out.print(f"the run skips this grasp ({count}): {why}", highlight=False, markup=False)
    if result.unsound:  # would be a soundness bug: say so loudly
        application.err.print("[red]filter rejected a force-closure grasp: please report this[/]")
        raise typer.Exit(code=1)


@app.command(short_help="A run's metadata and counts.")
def info(
    path: GraspsFile,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metadata as JSON (for scripts).")] = False,
) -> None:
    """The run's metadata and counts, readable (every value in full).

    A file whose metadata, counts, rows and contacts contradict each other is
    refused, as every command that reads it refuses it.
    """
    import json

    from rich.text import Text

    from ..io.readers import GraspFile

    with CommandEdge():
        metadata = GraspFile(path).metadata  # refused, one line, if it contradicts itself
    if as_json:
        typer.echo(json.dumps(metadata, indent=2, sort_keys=True))
        return
    counts = metadata.pop("counts", {})
    table = Table(title=Text(printable(str(path))), show_header=False)
    table.add_column("key", no_wrap=True)
    table.add_column("value", overflow="fold")  # a sha256 or a path folds onto the next line, never cut to "…"
    for key, value in metadata.items():
        for name, item in (value.items() if isinstance(value, dict) else [(None, value)]):  # a dict: one row a key
            shown = f"{item:,}" if isinstance(item, int) and not isinstance(item, bool) else f"{item}"
            label = str(key) if name is None else f"{key}: {name}"
            table.add_row(Text(printable(label)), Text(printable(shown)))
    for key, value in counts.items():
        shown = f"{value:,}" if isinstance(value, int) else printable(f"{value}")  # a later version's count: any JSON
        table.add_row(Text(f"count: {printable(str(key))}"), Text(shown))
    application.out.print(table)


@app.command(short_help="Re-check every row's force-closure proof.")
def verify(
    grasps: Annotated[
        Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate --certificates.", readable=False)
    ],
    mu: RunMu = None,
    friction_angle: RunFrictionAngle = None,
    all_rows: Annotated[
        bool, typer.Option("--all-rows", help="Re-prove every row's mu_min bracket, however many rows.")
    ] = False,
    seed: Annotated[
        Optional[int],
        typer.Option("--seed", help="The seed of the rows whose mu_min is re-proved, past 50,000 rows [default: a fresh one, printed]."),
    ] = None,
) -> None:
    """Re-check every row's force-closure proof, and the margin it records, against the contacts file beside it.

    The proofs are checked under --mu or --friction-angle when given, else
    under the run's friction, which the file's mu, its friction angle and its
    contacts file must agree on; under the run's, each row's margin must be
    at most what its proof proves. A file that contradicts itself (its
    counts, its rows, its contacts) or whose columns are not of their
    schema's types is refused. Prints each row that fails and exits 1 if any
    does. The mu_min brackets of a --critical-friction file are re-proved
    for every row up to 50,000 rows (a few seconds), else for 20,000 rows
    drawn afresh each time (the seed is printed; --seed draws the same
    rows), unless --all-rows.
    """
    from ..analysis.verify import verify_file

    with CommandEdge():
        report = verify_file(grasps, mu=mu, friction_angle=friction_angle, all_rows=all_rows, seed=seed)
    err = application.err
    if not report.runs_mu:
        err.print(f"note: mu = {report.mu:.6g} differs from the run's mu = {report.run_mu:.6g}", highlight=False)
    for failure in report.failures:
        err.print(f"row {failure.row} {failure.ids}: {failure.reason}", highlight=False, markup=False)
    if report.failed > len(report.failures):
        err.print(f"... and {report.failed - len(report.failures):,} more", highlight=False, markup=False)
    if not report.ok:
        if report.critical_rows:  # certificates and mu_min brackets
            what = f"{report.rows + report.critical_rows:,} checks"
        else:
            what = f"{report.rows:,} rows"
        err.print(f"{report.failed:,} of {what} failed at mu = {report.mu:.6g}", highlight=False, markup=False)
        raise typer.Exit(code=1)
    source = " (the run's)" if report.runs_mu else ""
    if report.rows or not report.critical_of:
        application.out.print(
            f"{grasps}: all {report.rows:,} certificates prove force closure at mu = {report.mu:.6g}{source}",
            highlight=False,
            markup=False,
        )
    if report.critical_of:
        of = f"{report.critical_rows:,} rows"
        if report.critical_seed is not None:
            share = 100 * report.critical_rows / report.critical_of
            of = (f"{report.critical_rows:,} of {report.critical_of:,} rows ({share:.2g}%, drawn with --seed "
                  f"{report.critical_seed}; --all-rows for every row)")
        application.out.print(
            f"{grasps}: mu_min of {of} re-proved: force closure at mu_min, "
            f"not at mu_min (1 - {CRITICAL_FRICTION_WIDTH:g}) where bracketed",
            highlight=False,
            markup=False,
        )


@app.command(short_help="See a grasp: a glTF scene or a picture.")
def show(
    grasps: GraspsFile,
    best: Annotated[
        Optional[int], typer.Option("--best", help="The grasp at this place in --by order (default margin), 0 = the best [default: 0].")
    ] = None,
    by: By = None,
    rank: Annotated[Optional[int], typer.Option("--rank", hidden=True)] = None,  # the old name of --best: refused
    grasp: Annotated[
        Optional[tuple[int, int, int, int]], typer.Option("--grasp", help="The grasp of these four contact ids (in the file or not).")
    ] = None,
    output: Annotated[
        Optional[Path], typer.Option("-o", "--output", help="glTF binary scene [default: ./STEM.bestK.glb if no picture is asked for].")
    ] = None,
    mesh: MeshOfRun = None,
    allow_changed_mesh: AllowChangedMesh = False,
    png: Annotated[Optional[Path], typer.Option("--png", help="A picture of the grasp (needs graspscan[viz]).")] = None,
    summary_png: Annotated[
        Optional[Path], typer.Option("--summary-png", help="Margins histogram and contact use of all grasps (needs graspscan[viz]).")
    ] = None,
) -> None:
    """See a grasp: the mesh, its four contacts and their friction cones as a glTF scene or a picture.

    Cones have their apex at the contact and open outward, along the line of
    the inward normal, with the run's half angle arctan(mu).
    """
    if rank is not None:
        application.err.print(
            "error: show --rank is now --best K (the K-th largest margin); \"rank\" means the lexicographic rank"
        )
        raise typer.Exit(code=2)
    from ..validation import check_extension
    from ..viz.show import check_show_paths, show_run
    from ..viz.view import describe_grasp, describe_span

    with CommandEdge():
        outputs = {"scene": output, "picture": png, "summary picture": summary_png}
        existing = {role: path for role, path in outputs.items() if path is not None and os.path.exists(path)}
        if existing:  # only an existing file can be an input: that refusal is said before a wrong extension
            check_show_paths(grasps, mesh, existing)
        check_extension(output, "-o", "a glTF binary scene", (".glb",))
        check_extension(png, "--png", "a PNG picture", (".png",))
        check_extension(summary_png, "--summary-png", "a PNG picture", (".png",))
        result = show_run(
            grasps, best=best, ids=grasp, by=by, scene=output, mesh=mesh, png=png, summary_png=summary_png,
            allow_changed_mesh=allow_changed_mesh,
        )
    if result.view is not None:
        application.out.print(describe_grasp(result.view), highlight=False)
        application.out.print(describe_span(result.view), highlight=False, markup=False)
    for path in result.written:
        application.out.print(f"wrote {path}", highlight=False, markup=False)
