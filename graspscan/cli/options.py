"""Every option shared by several commands, defined once as an ``Annotated`` alias.

Options given nowhere default to ``None`` ("not given"): the library fills
in the defaults (the run record's parts, ``record.parts``), and the help says which.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer


class Sampler(str, Enum):
    facet = "facet"
    area = "area"
    fps = "fps"  # point clouds: farthest-point sampling
    uniform = "uniform"  # point clouds: uniform over the points
    auto = "auto"  # meshes: facet or area by the spread of the facets' areas; point clouds: fps


class NormalsMode(str, Enum):
    face = "face"
    smooth = "smooth"
    estimate = "estimate"  # point clouds: estimate even when the file has normals
    given = "given"  # point clouds: the file's normals (an error if it has none)


class ExactMethod(str, Enum):
    auto = "auto"
    clarabel = "clarabel"


class ExportFormat(str, Enum):
    wide = "wide"
    jsonl = "jsonl"
    npz = "npz"


def value(choice: Enum | None) -> str | None:
    """A choice option's string, None when it was not given."""
    return None if choice is None else choice.value


def sampling_options(parameters: dict) -> dict:
    """The sampling options among a command's parameters (``locals()`` first thing in its body), by name.

    A command spells each sampling option once, as a parameter named as the
    record's field (``record.SamplingOptions``); this picks those it has
    (``sample`` has no ``--max-span``), choices as their text, for
    ``record.run_record`` or ``SamplingOptions.given``.
    """
    from ..record import SamplingOptions

    return {name: value(parameters[name]) if isinstance(parameters[name], Enum) else parameters[name]
            for name in SamplingOptions.option_names() if name in parameters}


Contacts = Annotated[Optional[int], typer.Option("-n", help="Number of contacts to sample [default: 100].")]
Seed = Annotated[Optional[int], typer.Option("--seed", help="Random seed for contact sampling [default: 0].")]
Mu = Annotated[Optional[float], typer.Option("--mu", help="Coulomb friction coefficient (> 0).")]
FrictionAngle = Annotated[
    Optional[float], typer.Option("--friction-angle", help="Friction cone half angle in degrees [default: 10].")
]
RunMu = Annotated[Optional[float], typer.Option("--mu", help="Coulomb friction coefficient [default: the run's].")]
RunFrictionAngle = Annotated[
    Optional[float],
    typer.Option("--friction-angle", help="Friction cone half angle in degrees [default: the run's, else 10]."),
]
SAMPLER_HELP = (
    "meshes: facet, the paper's scheme, the same share of contacts on every planar facet whatever its area (meshes of "
    "few, large faces), or area, uniform over the area (scanned or finely triangulated meshes), or auto, facet when "
    "the largest facet is at most 100x the smallest, else area (a line says which); point clouds: fps "
    "(farthest-point) or uniform"
)
SamplerChoice = Annotated[
    Optional[Sampler], typer.Option("--sampler", help=f"{SAMPLER_HELP} [default: auto for a mesh, fps for a cloud].")
]
Normals = Annotated[
    Optional[NormalsMode],
    typer.Option(
        "--normals",
        help="Meshes: face normals, or smooth (interpolated) for curved meshes [default: face]. Point clouds: the "
        "file's normals when it has them, else estimated; estimate or given to insist.",
    ),
]
BenchNormals = Annotated[str, typer.Option("--normals", help="auto (smooth for the bundled torus), face or smooth.")]
Neighbors = Annotated[
    Optional[int],
    typer.Option("--neighbors", help="Point clouds: PCA neighbourhood K for the normals [default: 16, more when noisy]."),
]
MinPlanarity = Annotated[
    Optional[float],
    typer.Option(
        "--min-planarity",
        help="Point clouds: contacts only where the point and its neighbours are this planar, in [0, 1] "
        "[default: 0.99, lower on a noisy cloud].",
    ),
]
Workers = Annotated[Optional[int], typer.Option("--workers", help="Worker processes [default: all cores].")]
Scale = Annotated[
    Optional[float],
    typer.Option(
        "--scale",
        metavar="S",
        help="Multiply the object's coordinates (a mesh, a cloud or a contacts file) by S before anything else, e.g. "
        "0.001 for a mesh in millimetres; lengths are then in the scaled units [default: 1].",
    ),
]
Exact = Annotated[
    ExactMethod,
    typer.Option(
        "--exact",
        help="Exact stage: auto (the compiled interior-point method, Clarabel for what it leaves) or clarabel "
        "(Clarabel for every grasp).",
    ),
]
NoMargin = Annotated[bool, typer.Option("--no-margin", help="Verdicts only: no margin column (the fastest run).")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no summary.")]
MeshOfRun = Annotated[
    Optional[Path], typer.Option("--mesh", help="The object's mesh [default: the one the run recorded].", readable=False)
]


class Units(str, Enum):
    """A mesh's length unit (``constants.LENGTH_UNITS_M``)."""

    m = "m"
    cm = "cm"
    mm = "mm"


#: ``--units``: the run's mesh's length unit (``simulate``, ``hand``; the models themselves are in metres).
MeshUnits = Annotated[Units, typer.Option("--units", help="The mesh's units.")]

#: ``--allow-changed-mesh``: every command that uses the object's geometry refuses a mesh whose sha256 is not the run's
#: without it (``surface.recorded.check_mesh_matches``).
AllowChangedMesh = Annotated[
    bool,
    typer.Option(
        "--allow-changed-mesh",
        help="Use the mesh even when its sha256 is not the one the run recorded (another file, or changed since) "
        "[default: refused].",
    ),
]
GraspsFile = Annotated[Path, typer.Argument(help="A grasps Parquet written by graspscan enumerate.", readable=False)]

#: ``--by COLUMN``: the numeric column grasps are ordered by, best first (``io.order``).
By = Annotated[
    Optional[str],
    typer.Option(
        "--by", metavar="COLUMN",
        help="Order by this numeric column of the file, best first: largest first (margin, epsilon_lo, p_fc, ...), mu_min smallest first [default: margin].",
    ),
]

#: ``--top K`` and its ``--by COLUMN``: the rows a rating command (``quality``, ``simulate``, ``hand``) rates.
Top = Annotated[Optional[int], typer.Option("--top", help="Only the K grasps of largest margin (or best by --by).")]
TopBy = Annotated[
    Optional[str],
    typer.Option("--by", metavar="COLUMN", help="--top K by this numeric column, best first: largest (margin, epsilon_lo, p_fc, ...), mu_min and hand_error smallest [default: margin]."),
]
MinMargin = Annotated[Optional[float], typer.Option("--min-margin", help="Only the grasps with margin >= X.")]

LENGTH_HELP = "a length in the object's units, or D% of its size (the largest distance between two of its vertices)"
EdgeClearance = Annotated[
    Optional[str],
    typer.Option(
        "--edge-clearance",
        metavar="D",
        help=f"Meshes: no contact within D of a sharp edge (faces meeting at more than --edge-angle), {LENGTH_HELP}; "
        "contacts are redrawn until all n are clear. Point clouds: --min-planarity plays this part.",
    ),
]
EdgeAngle = Annotated[
    Optional[float],
    typer.Option("--edge-angle", help="Meshes: an edge is sharp when its faces meet at more than this many degrees [default: 20]."),
]
FingerRadius = Annotated[
    Optional[str],
    typer.Option(
        "--finger-radius",
        metavar="R",
        help=f"Only contacts a fingertip sphere of radius R reaches from outside, {LENGTH_HELP}; a grasp whose "
        "fingertip centres (each R out from its contact along the normal) are closer than 2R is skipped.",
    ),
]
ApproachLength = Annotated[
    Optional[str],
    typer.Option(
        "--approach-length",
        metavar="L",
        help=f"With --finger-radius: the fingertip moves in along the normal over L without touching the object, "
        f"{LENGTH_HELP} [default: 0, the sphere alone].",
    ),
]
MaxSpan = Annotated[
    Optional[str],
    typer.Option(
        "--max-span",
        metavar="D",
        help=f"Skip, before the filter, every grasp whose fingertip centres (the contacts without --finger-radius) "
        f"are farther apart than D, {LENGTH_HELP}; counted as rejected_span.",
    ),
]
