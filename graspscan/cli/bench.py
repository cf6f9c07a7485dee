"""``graspscan bench``: the paper's Table 1 on this machine, unfiltered vs filtered."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from . import application
from .application import app
from .edge import CommandEdge
from .options import BenchNormals, Contacts, Exact, ExactMethod, FrictionAngle, Mu, NoMargin, Seed, Workers
from .progress import enumerate_hooks, enumerate_progress
from .text import Table


@app.command(short_help="The paper's Table 1 on this machine: unfiltered vs filtered.")
def bench(
    meshes: Annotated[
        Optional[list[Path]],
        typer.Argument(help="Meshes to bench [default: the six bundled objects].", metavar="MESH", show_default=False, readable=False),
    ] = None,
    n: Contacts = None,
    mu: Mu = None,
    friction_angle: FrictionAngle = None,
    seed: Seed = None,
    grasps: Annotated[
        Optional[int], typer.Option("--grasps", help="Random distinct grasps per object [default: 200,000].")
    ] = None,
    full: Annotated[bool, typer.Option("--full", help="All C(n, 4) grasps of each object.")] = False,
    workers: Workers = None,
    json_path: Annotated[Optional[Path], typer.Option("--json", help="Write every figure as JSON.")] = None,
    markdown_path: Annotated[Optional[Path], typer.Option("--markdown", help="Write the table as Markdown.")] = None,
    normals: BenchNormals = "auto",
    no_margin: NoMargin = False,
    exact: Exact = ExactMethod.auto,
) -> None:
    """The paper's Table 1 experiment: unfiltered vs filtered pipeline on the same grasps."""
    from ..run.paper_table import TABLE_COLUMNS, table_rows
    from ..run.benchmark import BenchRequest, run_bench
    from ..validation import friction_coefficient

    with CommandEdge(signals=True):
        request = BenchRequest(
            mu=friction_coefficient(mu, friction_angle), meshes=tuple(meshes or ()), n=n, seed=seed, grasps=grasps,
            full=full, workers=workers, normals=normals, margin=not no_margin, exact_method=exact.value,
            json_path=json_path, markdown_path=markdown_path,
        )
        with enumerate_progress() as progress:
            hooks = enumerate_hooks(progress)
            done = run_bench(request, on_start=hooks["on_start"], on_chunk=hooks["on_chunk"])
    grasps_per_object = "all" if request.full else f"{request.sample:,} random"
    table = Table(title=f"graspscan bench: n = {request.sampling.n}, mu = {request.mu:.4g}, {grasps_per_object} grasps per object")
    for title, _, _ in TABLE_COLUMNS:
        table.add_column(title, justify="left" if title == "Object" else "right")
    for cells in table_rows(done.report):
        table.add_row(*cells)
    application.out.print(table)
    machine = done.report["machine"]
    application.out.print(f"{machine['cpu']}, {machine['cores']} cores, {done.workers} workers", highlight=False)
    application.out.print(f"mismatches between the pipelines: {done.mismatches}", highlight=False)
    if done.mismatches:
        raise typer.Exit(code=1)
