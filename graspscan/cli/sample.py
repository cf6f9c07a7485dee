"""``graspscan sample``: only the contacts, n sampled on a mesh or a point cloud."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from . import application
from .application import app
from .edge import CommandEdge
from .enumerate import print_sampling_notes
from .options import (
    ApproachLength, Contacts, EdgeAngle, EdgeClearance, FingerRadius, MinPlanarity, Neighbors, Normals, SamplerChoice,
    Scale, Seed, sampling_options,
)
from .text import plural


@app.command(short_help="Only the contacts: n sampled on a mesh.")
def sample(
    mesh: Annotated[Path, typer.Argument(help="Mesh file or point cloud.", readable=False)],
    n: Contacts = None,
    seed: Seed = None,
    sampler: SamplerChoice = None,
    normals: Normals = None,
    neighbors: Neighbors = None,
    min_planarity: MinPlanarity = None,
    edge_clearance: EdgeClearance = None,
    edge_angle: EdgeAngle = None,
    finger_radius: FingerRadius = None,
    approach_length: ApproachLength = None,
    scale: Scale = None,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="Contacts file to write: .parquet, or .txt for text lines x y z nx ny nz.")
    ] = Path("contacts.parquet"),
) -> None:
    """Sample n contacts on a mesh or a point cloud and write them as a contacts Parquet (or text, for a .txt name)."""
    from ..record import ObjectSource, SamplingOptions
    from ..run.object_contacts import run_sample

    sampling = sampling_options(locals())
    with CommandEdge():
        source = ObjectSource(mesh=mesh, scale=scale, sampling=SamplingOptions.given(**sampling))
        contacts = run_sample(source, output, on_sampled=print_sampling_notes)
    application.out.print(f"wrote {plural(len(contacts), 'contact')} to {output}", highlight=False)
