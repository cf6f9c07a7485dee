"""``graspscan show``: one grasp of a run as a glTF scene and/or a picture, and a summary picture.

The run is read back and the grasp chosen and described by ``view``, drawn
by ``scene`` (glTF) and ``picture`` (PNG); no output may be one of the files
read. A simulated run's ``--png`` alone draws its held share by decile of
each quality measure instead (``held``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..io.metadata import read_run_metadata
from ..io.paths import check_outputs_are_not_inputs, contacts_path_for, stem_of
from ..io.writer import check_lone_output
from .picture import load_matplotlib, render_grasp_png, render_summary_png
from .scene import grasp_scene, write_glb
from .view import GraspView, read_shown_run, run_drawable, select_grasp

__all__ = ["ShowResult", "check_show_paths", "default_scene_path", "show_run"]

@dataclass(frozen=True)
class ShowResult:
    """What ``show_run`` did: the grasp drawn (None for a summary only) and the files written."""

    view: GraspView | None
    written: list[Path]


def default_scene_path(grasps_path: Path, view: GraspView) -> Path:
    """``box.parquet`` -> ``./box.best0.glb`` (``./box.best0-by-p_fc.glb`` by another column than the margin),
    or ``./box.grasp-1-2-3-4.glb`` for a grasp not in the file."""
    by = "" if view.by in (None, "margin") else f"-by-{view.by}"
    label = f"best{view.best}{by}" if view.in_file else "grasp-" + "-".join(str(c) for c in view.ids)
    return Path.cwd() / f"{stem_of(grasps_path)}.{label}.glb"


def show_run(
    grasps_path: str | os.PathLike,
    *,
    best: int | None = None,
    ids=None,
    by: str | None = None,
    scene: str | os.PathLike | None = None,
    mesh: str | os.PathLike | None = None,
    png: str | os.PathLike | None = None,
    summary_png: str | os.PathLike | None = None,
    allow_changed_mesh: bool = False,
) -> ShowResult:
    """``graspscan show``: one grasp as a glTF scene and/or a picture, and a summary picture.

    A grasp is drawn unless only ``summary_png`` is asked for; with neither
    ``scene`` nor ``png`` the scene goes to ``default_scene_path``. ``by``
    names the numeric column ``best`` counts places in (default the margin).
    The object drawn must be the run's (its sha256), unless
    ``allow_changed_mesh`` (``surface.recorded.check_mesh_matches``); the
    scene and the picture record the sha256 of the object they show.
    """
    if png is not None or summary_png is not None:
        load_matplotlib()  # fail before writing anything
    outputs = {"scene": scene, "picture": png, "summary picture": summary_png}
    check_show_paths(grasps_path, mesh, outputs)
    if png is not None and scene is None and summary_png is None and best is None and ids is None and _simulated(grasps_path):
        from .held import render_held_png

        return ShowResult(None, [render_held_png(grasps_path, png)])  # a simulated run: which measure predicts holding
    run = read_shown_run(grasps_path, mesh, by, allow_changed_mesh)
    written: list[Path] = []
    view = None
    if not (summary_png is not None and scene is None and png is None and best is None and ids is None):
        view = _with_hand(run, select_grasp(run, best=best, ids=ids))
        if scene is None and png is None:
            scene = default_scene_path(run.path, view)
            check_show_paths(grasps_path, mesh, {**outputs, "scene": scene})
        drawable = run_drawable(run)
        if scene is not None:
            written.append(write_glb(grasp_scene(view, drawable, run.object_sha256), scene))
        if png is not None:
            written.append(render_grasp_png(view, drawable, png, mesh_sha256=run.object_sha256))
    if summary_png is not None:
        written.append(render_summary_png(run, summary_png))
    return ShowResult(view, written)


def _with_hand(run, view: GraspView) -> GraspView:
    """``view`` with the hand at the grasp's pose when the file is ``graspscan hand``'s and the row has one."""
    import dataclasses
    import math

    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    entry = run.metadata.get("hand")
    names = pq.read_schema(run.path).names
    if not entry or "root_pos" not in names:
        return view
    table = pq.read_table(run.path, columns=["i", "j", "k", "l", "root_pos", "root_quat", "qpos", "hand_status"])
    i, j, k, l = view.ids
    found = table.filter(pc.and_(pc.and_(pc.equal(table["i"], i), pc.equal(table["j"], j)), pc.and_(pc.equal(table["k"], k), pc.equal(table["l"], l))))
    if found.num_rows == 0:
        return view
    row = found.slice(0, 1).to_pylist()[0]
    status = row["hand_status"]
    if any(math.isnan(x) for x in row["root_pos"]):  # nothing was tried (a proof ruled the grasp out)
        return dataclasses.replace(view, hand_status=status)
    from ..hand.draw import hand_parts

    return dataclasses.replace(view, hand=tuple(hand_parts(entry, row)), hand_status=status)


def _simulated(grasps_path) -> bool:
    """Whether the file has ``graspscan simulate``'s columns (``show --png`` then draws holding by decile)."""
    import pyarrow.parquet as pq

    from .held import is_simulated

    try:
        return is_simulated(pq.read_schema(grasps_path))
    except (OSError, ValueError):
        return False  # read_shown_run says what is wrong with it


def check_show_paths(grasps_path, mesh, outputs: dict) -> None:
    """Refuse, before drawing, a scene or picture path no file may be written to (``io.writer.check_lone_output``:
    its folder missing, a folder or a fifo there, a name too long, a run's file), or that is the grasps file, its
    contacts or the mesh."""
    metadata = read_run_metadata(grasps_path)
    recorded = metadata.get("mesh")
    inputs = {
        "grasps file": grasps_path,
        "contacts file": contacts_path_for(grasps_path),
        "mesh": mesh if mesh is not None else recorded,
    }
    check_outputs_are_not_inputs(outputs, inputs)
    for what, path in outputs.items():
        if path is not None:
            check_lone_output(path, inputs, what)
