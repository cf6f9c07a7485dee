"""``graspscan hand``: which finger goes where on a run's grasps, and whether a real hand reaches them."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Optional

import typer

from . import application
from .application import app
from .edge import CommandEdge
from .options import AllowChangedMesh, GraspsFile, MeshOfRun, MeshUnits, MinMargin, Quiet, Top, TopBy, Units, Workers
from .progress import quality_progress, rating_hooks


@app.command(short_help="Which finger goes where, and whether a real hand reaches a run's grasps (MuJoCo).")
def hand(
    grasps: GraspsFile,
    hand_file: Annotated[Path, typer.Option("--hand", metavar="HAND.toml", help="The hand file (its model, root, four fingers and their fingertips), or a bundled hand's name: shadow_hand.", readable=False)],
    output: Annotated[
        Optional[Path], typer.Option("-o", "--output", help="The new grasps Parquet [default: STEM.hand.parquet beside GRASPS].")
    ] = None,
    top: Top = None,
    by: TopBy = None,
    min_margin: MinMargin = None,
    units: MeshUnits = Units.m,
    starts: Annotated[int, typer.Option("--starts", help="Seeded root starts per finger assignment.")] = 16,
    seed: Annotated[int, typer.Option("--seed", help="The root starts' seed.")] = 0,
    mesh: MeshOfRun = None,
    allow_changed_mesh: AllowChangedMesh = False,
    workers: Workers = None,
    quiet: Quiet = False,
) -> None:
    """Reach a run's grasps with a hand: finger assignments, inverse kinematics, collision checks.

    For each chosen grasp, every assignment of the hand's four fingers to
    its four contacts that a reach bound (the sum of a finger's link
    lengths) does not rule out is tried from --starts root poses by damped
    least squares inside the joint and tendon limits. A grasp is reached
    when each fingertip centre is within 0.1 R of p - R n, each pad within
    45 degrees of n, no hand geom is more than 1 mm inside the object's
    collision shape or another hand geom (mj_geomDistance), in the grasp
    pose and in the pre-grasp pose 2 cm out along -n. Writes the rows with
    hand_ok, finger_of, root_pos, root_quat, qpos, hand_error,
    hand_pad_angle, hand_penetration, hand_max_grip, hand_starts,
    hand_iters and hand_status (reached, beyond reach: proved by the
    bound; fingertip inside the object: proved; no solution found) to a new
    file, with a copy of the contacts beside it. Needs graspscan[sim].
    """
    from ..run.enumeration import worker_count
    from ..record import ExecutionOptions
    from ..validation import check_not_both

    with CommandEdge():
        check_not_both("--top", top, "--min-margin", min_margin)
        local_workers = worker_count(ExecutionOptions(workers=workers))
        from ..hand.files import run_hand

    progress = None if quiet else quality_progress("hand")
    with CommandEdge("workers stopped, no output written", signals=True), progress or contextlib.nullcontext():
        summary = run_hand(
            grasps, hand_file, output, top=top, min_margin=min_margin, by=by, mesh=mesh,
            allow_changed_mesh=allow_changed_mesh, units=units.value, starts=starts, seed=seed, workers=local_workers,
            **rating_hooks(progress, estimate=False),
        )
    if not quiet:
        chosen = f" (the top by {summary.by})" if summary.by else ""
        others = ", ".join(f"{name} {count:,}" for name, count in summary.statuses.items() if name != "reached" and count)
        unchecked = "" if summary.object_checked else "; no mesh: object collisions not checked"
        application.out.print(
            f"hand {summary.hand}: {summary.statuses.get('reached', 0):,} of {summary.rows:,} grasps{chosen} reached "
            f"in {summary.elapsed_s:.2f} s{f' ({others})' if others else ''}{unchecked}\nwrote {summary.output}",
            highlight=False,
            markup=False,
        )
