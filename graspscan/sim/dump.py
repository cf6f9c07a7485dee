"""One row's scene as MJCF, to look at in MuJoCo's viewer: ``graspscan simulate --dump-xml ROW``.

The file is the exact model the row is simulated in (the object's
collision pieces inline, the fingertips, every option) with two keyframes:
``start``, the fingertips tangent at the row's contacts with the preload's
set-points, and ``squeezed``, the state after the squeeze and its set-point
corrections. ``python -m mujoco.viewer --mjcf=FILE`` opens it; the viewer's
keyframe list loads either.
"""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow as pa

from ..errors import InvalidInputError
from ..io.files import write_atomically

__all__ = ["default_xml_path", "dump_row_xml"]


def default_xml_path(output: Path, row: int) -> Path:
    """``box.sim.parquet`` -> ``box.sim.row3.xml`` beside it."""
    name = output.name[: -len(".parquet")] if output.name.endswith(".parquet") else output.name
    return output.with_name(f"{name}.row{row}.xml")


def dump_row_xml(
    path: str | os.PathLike, row: int, xml: str | os.PathLike, *, mesh=None, protocol: str = "graspscan",
    allow_changed_mesh: bool = False, **options,
) -> Path:
    """Write row ``row`` (0-based, the file's order) of a run as MJCF with keyframes (module docstring).

    Raises
    ------
    InvalidInputError
        No such row, or it has a status that leaves nothing to simulate (off
        the collision shape, no equilibrium preload).
    OutputError, MeshError, ContactsError, MissingExtraError
    """
    from .. import constants as c
    from .preload import preload_of
    from .run import prepare_run
    from .scene import Scene
    from .settings import sim_settings
    from .squeeze import squeeze

    settings = sim_settings(protocol, **options)
    run = prepare_run(Path(path), settings, mesh, allow_changed_mesh)
    total = run.grasps.parquet.metadata.num_rows
    if not (isinstance(row, int) and 0 <= row < total):
        raise InvalidInputError(f"--dump-xml must be a row of the file, 0..{total - 1}, got {row}")
    record = run.grasps.read().slice(row, 1)
    record = pa.RecordBatch.from_pydict(record.to_pydict(), schema=record.schema)
    points, normals, proof, off = run.tasks(run.grasps.ids(record), record)[0]
    if off:
        raise InvalidInputError(f"row {row} has a contact off the collision shape: nothing is simulated for it")
    preload = preload_of(points, normals, run.settings.mu, run.settings.grip, proof)
    if not preload.residual <= c.SIM_PRELOAD_RESIDUAL:
        raise InvalidInputError(f"row {row} has no equilibrium preload (residual {preload.residual:.3g} of the grip): nothing is simulated for it")
    scene = Scene(run.model, run.settings)
    metres = points * run.model.scale
    centres = metres - run.settings.finger_radius * normals
    scene.start(centres, centres + preload.world / run.settings.stiffness)
    start = scene.key()
    squeeze(scene, metres, normals, preload.world, run.settings)
    text = scene.xml({"start": start, "squeezed": scene.key()})
    return write_atomically(Path(xml), lambda handle: handle.write(text.encode()))
