"""``graspscan simulate``: a run's grasps tested in a physics simulator (MuJoCo)."""

from __future__ import annotations

import contextlib
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from . import application
from .application import app
from .edge import CommandEdge
from .options import AllowChangedMesh, GraspsFile, MeshOfRun, MeshUnits, Quiet, Top, TopBy, Units, Workers
from .progress import quality_progress, rating_hooks


class Protocol(str, Enum):
    graspscan = "graspscan"
    dexgraspbench = "dexgraspbench"


class Cone(str, Enum):
    elliptic = "elliptic"
    pyramidal = "pyramidal"


class Collision(str, Enum):
    auto = "auto"
    hull = "hull"


class Integrator(str, Enum):
    implicitfast = "implicitfast"
    implicit = "implicit"
    euler = "euler"
    rk4 = "rk4"


def _number(help_text: str, name: str, metavar: str = "X"):
    return typer.Option(name, metavar=metavar, help=help_text)


@app.command(short_help="Each grasp tested in MuJoCo: does it hold, and up to which load.")
def simulate(
    grasps: GraspsFile,
    output: Annotated[Optional[Path], typer.Option("-o", "--output", help="The new grasps Parquet [default: STEM.sim.parquet beside GRASPS].")] = None,
    top: Top = None,
    by: TopBy = None,
    rows: Annotated[Optional[str], typer.Option("--rows", metavar="all", help="Every row of the file (instead of --top K).")] = None,
    protocol: Annotated[Protocol, typer.Option("--protocol", help="graspscan (the settings below) or dexgraspbench (DexGraspBench's, as its repository sets them).")] = Protocol.graspscan,
    grip: Annotated[Optional[float], _number("The largest finger force of the preload, N [default: 10].", "--grip", "N")] = None,
    force: Annotated[Optional[float], _number("The base disturbance force, N [default: 10 m/s^2 times --mass].", "--force", "N")] = None,
    mass: Annotated[Optional[float], _number("The object's mass, kg [default: 0.1; dexgraspbench 0.03].", "--mass", "KG")] = None,
    units: MeshUnits = Units.m,
    mu: Annotated[Optional[float], _number("Friction in the simulation [default: the run's; dexgraspbench 0.6].", "--mu", "MU")] = None,
    finger_radius: Annotated[Optional[float], _number("Fingertip radius, m [default: the run's --finger-radius, else 0.008].", "--finger-radius", "M")] = None,
    finger_mass: Annotated[Optional[float], _number("Fingertip mass, kg [default: 0.02].", "--finger-mass", "KG")] = None,
    stiffness: Annotated[Optional[float], _number("Each fingertip's position-control gain, N/m, critically damped [default: 800].", "--stiffness", "K")] = None,
    timestep: Annotated[Optional[float], _number("MuJoCo's timestep, s [default: 0.002].", "--timestep", "S")] = None,
    impratio: Annotated[Optional[float], _number("MuJoCo's impratio (friction's stiffness over the normal's) [default: 10].", "--impratio", "R")] = None,
    noslip_iterations: Annotated[Optional[int], typer.Option("--noslip-iterations", help="MuJoCo's no-slip solver iterations [default: 2].")] = None,
    cone: Annotated[Optional[Cone], typer.Option("--cone", help="MuJoCo's friction cones [default: elliptic].")] = None,
    integrator: Annotated[Optional[Integrator], typer.Option("--integrator", help="MuJoCo's integrator [default: implicitfast].")] = None,
    condim: Annotated[Optional[int], typer.Option("--condim", help="Contact dimensions: 3 sliding friction, 4 and torsional [default: 3].")] = None,
    solref: Annotated[Optional[tuple[float, float]], typer.Option("--solref", metavar="T D", help="Contact time constant (s) and damping ratio, both geoms [default: 0.005 1].")] = None,
    solimp: Annotated[
        Optional[tuple[float, float, float, float, float]],
        typer.Option("--solimp", metavar="DMIN DMAX WIDTH MID POWER", help="Contact impedance, both geoms [default: 0.95 0.99 0.0005 0.5 2]."),
    ] = None,
    duration: Annotated[Optional[float], _number("Each disturbance's duration, s [default: 1].", "--duration", "S")] = None,
    max_shift: Annotated[Optional[float], _number("Held: the object shifts less than this, m [default: 0.02].", "--max-shift", "M")] = None,
    max_turn: Annotated[Optional[float], _number("Held: the object turns less than this, degrees [default: 15].", "--max-turn", "DEG")] = None,
    allow_strong_grip: Annotated[bool, typer.Option("--allow-strong-grip", help="Run a --grip over 50 times the --force.")] = False,
    collision: Annotated[
        Optional[Collision], typer.Option("--collision", help="auto: the mesh's convex bodies, CoACD for the rest; hull: one convex hull (MuJoCo's way with one mesh) [default: auto].")
    ] = None,
    coacd_threshold: Annotated[Optional[float], _number("CoACD's concavity threshold for a non-convex mesh [default: 0.05].", "--coacd-threshold", "T")] = None,
    coacd_seed: Annotated[Optional[int], typer.Option("--coacd-seed", help="CoACD's seed [default: 0].")] = None,
    dump_xml: Annotated[
        Optional[int], typer.Option("--dump-xml", metavar="ROW", help="Only write row ROW's scene as MJCF with keyframes (STEM.sim.rowROW.xml), for python -m mujoco.viewer.")
    ] = None,
    mesh: MeshOfRun = None,
    allow_changed_mesh: AllowChangedMesh = False,
    workers: Workers = None,
    quiet: Quiet = False,
) -> None:
    """Test each grasp in MuJoCo: four fingertip spheres squeeze the object, then forces and torques push it.

    Every row is preloaded with the forces inside its friction cones of least
    residual |G f| for a largest finger force of --grip (a force-closure
    row's proof); the fingertips (spheres on three slide joints each,
    position-controlled at --stiffness) start tangent at the row's contacts
    and squeeze until the object is still, their set-points corrected until
    the contact forces read back match the preload within 5%. From that state
    the object is pushed along +-x, +-y, +-z of its principal axes with
    --force and twisted about them with --force times half its size, each
    for --duration; it holds when it shifts less than --max-shift and turns
    less than --max-turn under every one. sim_max_load is the largest
    multiple (1, 2, 4, 8, 16) of that load it still holds.

    Writes the rows (--top K by --by, or --rows all; in rank order) with
    sim_held, sim_max_load, sim_shift (m), sim_turn (degrees), sim_worst,
    sim_penetration (m), sim_force_err, sim_residual, sim_preload, sim_forces
    and sim_cone_slack (N), and sim_status (ok, or why there is no verdict)
    to a new file with a copy of the contacts. Needs the sim extra (pip
    install graspscan[sim]). The same bytes for any --workers.
    """
    from ..run.enumeration import worker_count
    from ..record import ExecutionOptions

    options = {
        "grip": grip, "force": force, "mass": mass, "units": units.value, "mu": mu, "finger_radius": finger_radius,
        "finger_mass": finger_mass, "stiffness": stiffness, "timestep": timestep, "impratio": impratio,
        "noslip_iterations": noslip_iterations, "cone": cone.value if cone else None,
        "integrator": integrator.value if integrator else None, "condim": condim, "solref": solref, "solimp": solimp,
        "duration": duration, "max_shift": max_shift, "max_turn": max_turn, "allow_strong_grip": allow_strong_grip or None,
        "coacd_threshold": coacd_threshold, "coacd_seed": coacd_seed, "collision": collision.value if collision else None,
    }
    if dump_xml is not None:
        from ..sim.dump import default_xml_path, dump_row_xml
        from ..sim.run import default_sim_path

        with CommandEdge():
            written = dump_row_xml(
                grasps, dump_xml, default_xml_path(output or default_sim_path(grasps), dump_xml), mesh=mesh,
                protocol=protocol.value, allow_changed_mesh=allow_changed_mesh, **options,
            )
        application.out.print(f"wrote {written} (python -m mujoco.viewer --mjcf={written})", highlight=False, markup=False)
        return
    from ..sim.run import simulate_grasps

    with CommandEdge():
        local_workers = worker_count(ExecutionOptions(workers=workers))
    progress = None if quiet else quality_progress("simulate")
    with CommandEdge("workers stopped, no output written", signals=True), progress or contextlib.nullcontext():
        summary = simulate_grasps(
            grasps, output, top=top, by=by, rows=rows, mesh=mesh, workers=local_workers, protocol=protocol.value,
            allow_changed_mesh=allow_changed_mesh, **rating_hooks(progress, estimate=False), **options,
        )
    if not quiet:
        application.out.print(summary_line(summary), highlight=False, markup=False)


def summary_line(summary) -> str:
    """``simulated 40 grasps (the top by margin) in 3.1 s: 31 held (mean max load 6.2), 7 failed (most at -z), ...``."""
    chosen = f" (the top by {summary.by})" if summary.by else ""
    verdicts = summary.held + summary.failed
    line = f"simulated {summary.rows:,} grasps{chosen} in {summary.elapsed_s:.1f} s: {summary.held:,} held"
    if verdicts:
        line += f" (mean max load {summary.mean_max_load:.2f})"
    line += f", {summary.failed:,} failed" + (f" (most at {summary.worst})" if summary.worst else "")
    others = {status: count for status, count in summary.statuses.items() if status != "ok"}
    if others:
        detail = ", ".join(f"{count:,} {status}" for status, count in sorted(others.items(), key=lambda item: -item[1]))
        line += f", {sum(others.values()):,} without a verdict ({detail})"
    return f"{line}\nwrote {summary.output}"
