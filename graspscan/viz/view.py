"""What ``graspscan show`` draws: a run with its object, and one grasp of it.

A run is read back from its grasps Parquet and the ``.contacts.parquet``
beside it (``io.readers``), with the mesh its metadata records (or one given
instead), loaded on first use (``ShownRun``). A run without a mesh (its
object was a point cloud, or its contacts came from a file) is drawn as
points instead: the cloud's, at most ``SHOW_POINTS`` of them (evenly spread
through the file), or else the run's contacts (``run_drawable``).

One grasp is picked by its place in best-first order (``best``: 0 = the
largest margin, or the largest value of the column ``by`` names; ties in row
order) or by its four contact ids; a grasp that is not in
the file (not force closure) gets its margin computed by the exact test.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInputError, MeshError, printable
from ..exact import force_closure_margin
from ..fingertips import GraspFingertips, grasp_fingertips, span_text
from ..io.readers import GraspRun, read_grasp_run
from ..ranks import FINGERS
from ..surface.mesh import load_mesh
from ..surface.recorded import check_mesh_matches

if TYPE_CHECKING:  # trimesh loads with the mesh (load_mesh), not with this module: check and info need none
    import trimesh

__all__ = [
    "SHOW_POINTS",
    "GraspView",
    "ShownRun",
    "describe_grasp",
    "describe_span",
    "read_shown_run",
    "run_drawable",
    "select_grasp",
]

#: A cloud is drawn with at most this many of its points.
SHOW_POINTS = 20_000


@dataclass(frozen=True, eq=False)
class ShownRun(GraspRun):
    """A run read back to be drawn: a ``GraspRun`` whose object's mesh is loaded on first use.

    ``allow_changed_mesh``: draw a mesh whose sha256 is not the run's
    (``surface.recorded.check_mesh_matches``); ``object_sha256`` is the
    sha256 of the object file drawn, once it is read (None before, or for a
    run drawn as its contacts).
    """

    allow_changed_mesh: bool = False

    @property
    def object_sha256(self) -> str | None:
        return self.__dict__.get("_object_sha256")

    def checked_object(self) -> Path:
        """The object's file, once it is the run's (or allowed not to be); its sha256 in ``object_sha256``.

        Raises
        ------
        MeshError
            No object was given or recorded, or the recorded one is gone.
        MeshChangedError
            It is not the run's object and ``allow_changed_mesh`` is False.
        """
        if self.mesh_path is None:
            raise MeshError(f"{self.path.name} records no mesh (its contacts came from a file): give --mesh PATH")
        if not self.mesh_given and not os.path.exists(self.mesh_path):  # a path the file records: escaped
            raise MeshError(f"the run's mesh {printable(str(self.mesh_path))} is not there: give --mesh PATH")
        if "_object_sha256" not in self.__dict__:
            self.__dict__["_object_sha256"] = check_mesh_matches(self.metadata, self.mesh_path, self.allow_changed_mesh)
        return self.mesh_path

    @cached_property
    def mesh(self) -> trimesh.Trimesh:
        """The object's mesh, loaded once (``checked_object`` first) and scaled by the run's ``--scale`` (its
        contacts' units).

        Raises
        ------
        MeshError
            No mesh was given or recorded, the recorded one is gone, or it
            cannot be read.
        MeshChangedError
            It is not the run's mesh (``checked_object``).
        """
        from ..surface.objects import scaled

        return scaled(load_mesh(self.checked_object()), self.metadata.get("scale"))

    def mesh_or_none(self) -> trimesh.Trimesh | None:
        """The mesh when one was given or recorded, else None (errors still raise); None for a point cloud."""
        from ..surface.objects import object_kind

        if self.mesh_path is None or (os.path.isfile(self.mesh_path) and object_kind(self.mesh_path) == "cloud"):
            return None
        return self.mesh


def read_shown_run(
    path: str | os.PathLike, mesh: str | os.PathLike | None = None, by: str | None = None, allow_changed_mesh: bool = False,
) -> ShownRun:
    """Read a run's grasps, metadata and contacts (``io.readers.read_grasp_run``); the mesh is loaded on first use.

    ``by`` names the column ``--best`` counts places in (default the margin);
    ``allow_changed_mesh`` as ``ShownRun``'s.

    Raises
    ------
    OutputError, ContactsError
        As ``read_grasp_run``.
    """
    run = read_grasp_run(path, mesh, by)
    return ShownRun(**{field.name: getattr(run, field.name) for field in fields(GraspRun)}, allow_changed_mesh=allow_changed_mesh)


def run_drawable(run: ShownRun) -> trimesh.Trimesh | np.ndarray:
    """What to draw the run's grasps on: its mesh, or (p, 3) points when it has none.

    The points are the run's point cloud (at most ``SHOW_POINTS`` of them,
    evenly spread through the file, scaled by the run's ``--scale``) when
    the recorded or given object is a cloud, else the run's contacts.
    """
    from ..surface.objects import object_kind, scaled

    if run.mesh_path is None:
        return np.asarray(run.contacts.points)
    if object_kind(run.mesh_path) == "cloud":
        from ..surface.cloud import read_cloud

        points = scaled(read_cloud(run.checked_object()), run.metadata.get("scale")).points  # in the contacts' units
        return np.asarray(points[:: max(1, -(-len(points) // SHOW_POINTS))])
    return run.mesh


@dataclass(frozen=True, eq=False)
class GraspView:
    """One grasp of a run, ready to draw.

    Parameters
    ----------
    ids : tuple of 4 int
        Contact ids, ascending (the file's i < j < k < l); finger f is ids[f].
    points : (4, 3) float64
        Contact positions.
    normals : (4, 3) float64
        Unit inward normals.
    margin : float
        The margin in the file, or computed when the grasp is not in it.
    in_file : bool
        Whether the grasp is a row of the file (i.e. force closure).
    best : int or None
        Its place in best-first order by ``by`` among the file's grasps (0 =
        the largest); None when not in the file. ("Rank" is kept for the
        lexicographic rank of a grasp among the C(n, 4), as in file order.)
    total : int
        How many grasps the file holds.
    mu : float
        The run's friction coefficient.
    by : str or None
        The column ``best`` counts in (None: row order, a ``--no-margin`` run).
    value : float
        The grasp's value in that column (its margin when ``by`` is the margin).

    finger_radius : float or None
        The run's fingertip radius (its metadata's ``finger_radius``), None
        when it had none.
    hand : tuple
        The hand at the grasp's pose (``hand.draw.hand_parts``), for a file
        ``graspscan hand`` wrote; empty otherwise.
    hand_status : str or None
        The row's ``hand_status``.

    ``fingertips`` are the grasp's fingertip centres, approach directions
    and span (``fingertips.grasp_fingertips``: K = 1).
    """

    ids: tuple[int, int, int, int]
    points: np.ndarray
    normals: np.ndarray
    margin: float
    in_file: bool
    best: int | None
    total: int
    mu: float
    by: str | None = "margin"
    value: float = math.nan

    finger_radius: float | None = None
    hand: tuple = ()
    hand_status: str | None = None

    @property
    def fingertips(self) -> GraspFingertips:
        return grasp_fingertips(self.points[None], self.normals[None], self.finger_radius)


def select_grasp(run: GraspRun, best: int | None = None, ids=None) -> GraspView:
    """The grasp at place ``best`` in best-first order (default 0), or the one of contacts ``ids``.

    Best-first order (``run.best_order``) puts the file's grasps largest
    value of ``run.order_by`` (the margin by default) first, ties in row order. Four ``ids`` in any order name a grasp whether or not it is in the
    file; one that is not gets its margin computed (the exact test).

    Raises
    ------
    InvalidInputError
        Both were given, the place is out of range, or the ids are not four
        distinct contact ids of the run.
    """
    if best is not None and ids is not None:
        raise InvalidInputError("give --best K or four contact ids, not both")
    if ids is None:
        row = run.row_at_place(best)
        return _view(run, tuple(int(c) for c in run.ids[row]), float(run.margins[row]), True, 0 if best is None else best, row)

    n = len(run.contacts)
    wanted = sorted(int(c) for c in ids)
    if len(wanted) != FINGERS or len(set(wanted)) != FINGERS or wanted[0] < 0 or wanted[-1] >= n:
        raise InvalidInputError(f"contact ids must be 4 distinct ids in 0..{n - 1}, got {list(ids)}")
    rows = np.flatnonzero((run.ids == wanted).all(axis=1))
    if rows.size == 0:
        points, normals = run.contacts.points[wanted], run.contacts.normals[wanted]
        margin = float(force_closure_margin(points, normals, run.mu))
        return _view(run, tuple(wanted), margin, False, None)
    row = int(rows[0])
    where = np.flatnonzero(run.best_order == row)
    return _view(run, tuple(wanted), float(run.margins[row]), True, int(where[0]), row)


def _view(run: GraspRun, ids: tuple, margin: float, in_file: bool, best: int | None, row: int | None = None) -> GraspView:
    ids = list(ids)
    value = margin if row is None else run.order_value(row)
    return GraspView(
        ids=tuple(ids),
        points=run.contacts.points[ids].copy(),
        normals=run.contacts.normals[ids].copy(),
        margin=margin,
        in_file=in_file,
        best=best,
        total=len(run.margins),
        mu=run.mu,
        by=run.order_by,
        value=value,

        finger_radius=run.metadata.get("finger_radius"),
    )


def _first(column: str | None) -> str:
    """ "0 = largest" (or "0 = smallest" for a column whose best is the smallest)."""
    from ..io.order import direction

    return "0 = " + direction(column).split()[0]


def describe_grasp(view: GraspView) -> str:
    """One line: the contact ids, the margin and where the grasp stands."""
    ids = ", ".join(str(c) for c in view.ids)
    if view.in_file and math.isnan(view.margin) and view.by in (None, "margin"):
        return f"grasp ({ids}): force closure (margin not recorded: --no-margin run), row {view.best:,} of {view.total:,}"
    hand = "" if view.hand_status is None else f"; hand: {view.hand_status}"
    if view.in_file:
        shown = "" if view.by == "margin" else f", {view.by} {view.value:.4g}"
        margin = "margin not recorded" if math.isnan(view.margin) else f"margin {view.margin:.4g}"
        return f"grasp ({ids}): {margin}{shown}, best {view.best:,} of {view.total:,} by {view.by} ({_first(view.by)}){hand}"
    return f"grasp ({ids}): not in the file (not force closure); computed margin {view.margin:.4g}{hand}"


def describe_span(view: GraspView) -> str:
    """One line: the grasp's span, between its fingertip centres (``fingertips.span_text``)."""
    return span_text(float(view.fingertips.span[0]), view.finger_radius)
