"""Seeing the grasps of a run: a glTF scene of one grasp, and pictures.

A run is read back from its grasps Parquet, the ``.contacts.parquet`` beside
it and the mesh its metadata records (or one given instead). One grasp, picked
by its place in margin order (``best``: 0 = the largest margin, ties in row
order) or by its four
contact ids, becomes a ``trimesh.Scene``:

- ``mesh``: the object, light grey and semi-transparent;
- ``contact_0`` .. ``contact_3``: a small sphere at each contact;
- ``cone_0`` .. ``cone_3``: each contact's friction cone, one colour per
  finger (the colours of ``FINGER_COLORS``, in the order of the ids).

Which way the cones point: the forces a finger may apply at contact p with
inward normal n form the cone {f : angle(f, n) <= theta}, theta = arctan(mu),
which opens INTO the object. Drawn there it would sit inside the object,
hidden behind its surface. Each cone is therefore drawn as its mirror image
through the contact: apex at p, axis along -n, so the body lies OUTSIDE the
object, on the side the finger comes from. It has the same axis line (the
contact's inward normal line) and the same half angle, and reads as "a finger
pushing from anywhere in this cone towards its apex applies an admissible
force". The scene's metadata (glTF ``extras``) says so too.

A run without a mesh (its object was a point cloud, or its contacts came
from a file) draws points instead: the cloud's, at most ``SHOW_POINTS`` of
them (evenly spread through the file), or else the run's contacts; in the
scene they are one glTF point primitive named ``points``.

The scene is in the mesh file's coordinates and units (glTF viewers take +y as
up, so a z-up mesh may show lying on its side). Pictures use matplotlib's 3D
axes on the Agg canvas (no window, no display), from the optional extra
``graspscan[viz]``; matplotlib is imported only when a picture is drawn.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import trimesh
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial

from ..exact import FORCE_CLOSURE, contact_frames, force_closure_margin
from ..ranks import FINGERS
from ..contacts import Contacts, _write_atomically, read_contacts
from ..errors import InvalidInputError, MeshError, MissingExtraError, OutputError
from ..surface.mesh import MeshWarning, load_mesh, mesh_sha256
from ..io.output import check_contacts_pair, check_outputs_are_not_inputs, contacts_path_for, read_run_metadata
from ..filter.reasons import friction_half_angle

__all__ = [
    "CONE_HEIGHT_FRACTION",
    "FINGER_COLORS",
    "SPHERE_RADIUS_FRACTION",
    "GraspRun",
    "GraspView",
    "ShowResult",
    "contact_spheres",
    "describe_grasp",
    "friction_cones",
    "grasp_scene",
    "read_grasp_run",
    "render_grasp_png",
    "render_summary_png",
    "select_grasp",
    "show_run",
    "write_glb",
]

#: A cone's height, as a fraction of the mesh's bounding-box diagonal.
CONE_HEIGHT_FRACTION = 0.15
#: A contact sphere's radius, as a fraction of the bounding-box diagonal.
SPHERE_RADIUS_FRACTION = 0.02
#: Triangles around a cone, and the icosphere subdivisions of a contact sphere.
CONE_SECTIONS = 32
SPHERE_SUBDIVISIONS = 2
#: One colour per finger, RGB 0-255 (Okabe-Ito: vermillion, blue, bluish
#: green, reddish purple; told apart with the common colour-vision deficiencies).
FINGER_COLORS = ((213, 94, 0), (0, 114, 178), (0, 158, 115), (204, 121, 167))
#: The object: light grey, this opaque.
MESH_COLOR = (175, 180, 190)
MESH_ALPHA = 0.35
#: Mesh edges drawn in pictures: where adjacent faces meet at more than this.
FEATURE_EDGE_DEG = 20.0

#: A cloud is drawn with at most this many of its points.
SHOW_POINTS = 20_000
#: Points drawn for a run without a mesh: grey, this opaque in pictures.
POINT_COLOR = (95, 100, 110)
POINT_ALPHA = 0.45

VIZ_INSTALL = "pip install 'graspscan[viz]'"
_GRASP_COLUMNS = ("i", "j", "k", "l", "margin")


# --------------------------------------------------------------------------
# reading a run


@dataclass(frozen=True, eq=False)
class GraspRun:
    """A finished run read back.

    Parameters
    ----------
    path : Path
        The grasps Parquet.
    metadata : dict
        Its ``graspscan`` metadata (``read_run_metadata``).
    ids : (m, 4) int64
        Contact ids of each force-closure grasp, in file order.
    margins : (m,) float64
        Their margins (NaN for a ``--no-margin`` run: ranks are then row order).
    contacts : Contacts
        The run's n contacts (the ``.contacts.parquet`` beside ``path``).
    mesh_path : Path or None
        The mesh to draw: the one given, else the one the run recorded.
    mesh_given : bool
        True when ``mesh_path`` was given rather than recorded.
    """

    path: Path
    metadata: dict
    ids: np.ndarray
    margins: np.ndarray
    contacts: Contacts
    mesh_path: Path | None
    mesh_given: bool = False

    @property
    def mu(self) -> float:
        return float(self.metadata["mu"])

    @cached_property
    def margin_order(self) -> np.ndarray:
        """(m,) int64: row indices by margin, largest first, ties in row order."""
        return np.argsort(-self.margins, kind="stable")

    @cached_property
    def mesh(self) -> trimesh.Trimesh:
        """The object's mesh, loaded once.

        Raises
        ------
        MeshError
            No mesh was given or recorded, the recorded one is gone, or it
            cannot be read.

        Warns
        -----
        MeshWarning
            The recorded mesh file changed since the run (sha256 differs).
        """
        if self.mesh_path is None:
            raise MeshError(f"{self.path.name} records no mesh (its contacts came from a file): give --mesh PATH")
        if not self.mesh_given and not self.mesh_path.exists():
            raise MeshError(f"the run's mesh {self.mesh_path} is not there: give --mesh PATH")
        mesh = load_mesh(self.mesh_path)
        recorded = self.metadata.get("mesh_sha256")
        if not self.mesh_given and recorded and mesh_sha256(self.mesh_path) != recorded:
            warnings.warn(
                f"mesh {self.mesh_path} changed since the run (sha256 differs): contacts may be off its surface",
                MeshWarning,
                stacklevel=2,
            )
        return mesh

    def mesh_or_none(self) -> trimesh.Trimesh | None:
        """The mesh when one was given or recorded, else None (errors still raise); None for a point cloud."""
        from ..surface.objects import object_kind

        if self.mesh_path is None or (self.mesh_path.is_file() and object_kind(self.mesh_path) == "cloud"):
            return None
        return self.mesh


def read_grasp_run(path: str | os.PathLike, mesh: str | os.PathLike | None = None) -> GraspRun:
    """Read a run's grasps, metadata and contacts (the mesh is loaded on first use).

    Parameters
    ----------
    path : path-like
        A grasps Parquet written by ``graspscan enumerate``.
    mesh : path-like or None
        The mesh to draw instead of the one the run recorded.

    Raises
    ------
    OutputError
        The grasps file is missing, not Parquet, not graspscan's, or its ids
        do not fit its contacts.
    ContactsError
        The contacts file beside it is missing or malformed.
    """
    path = Path(path)
    metadata = read_run_metadata(path)
    try:
        names = pq.ParquetFile(path).schema_arrow.names
        table = pq.read_table(path, columns=[c for c in _GRASP_COLUMNS if c in names])
    except (OSError, pa.ArrowException) as error:
        raise OutputError(f"cannot read the grasps of {path}: {' '.join(str(error).split())}") from None
    if "verdict" in names:  # a labelled run (--all-grasps): only its force-closure rows are grasps to show
        verdicts = pq.read_table(path, columns=["verdict"]).column("verdict").to_numpy()
        table = table.filter(pa.array(verdicts == FORCE_CLOSURE))  # the exact stage's code, as pipeline writes it
    ids = np.column_stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"]).reshape(-1, FINGERS)
    if "margin" in table.column_names:
        margins = table.column("margin").to_numpy().astype(np.float64)
    else:  # a --no-margin run: verdicts only
        margins = np.full(len(ids), np.nan)
    contacts = read_contacts(check_contacts_pair(path, metadata))
    if ids.size and ids.max() >= len(contacts):
        raise OutputError(
            f"{path} refers to contact {ids.max()}, but {contacts_path_for(path)} holds {len(contacts)} contacts"
        )
    recorded = metadata.get("mesh")
    mesh_path = Path(mesh) if mesh is not None else (Path(recorded) if recorded else None)
    return GraspRun(path, metadata, ids, margins, contacts, mesh_path, mesh_given=mesh is not None)


# --------------------------------------------------------------------------
# picking a grasp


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
        Its place in margin order among the file's grasps (0 = the largest
        margin); None when not in the file. ("Rank" is kept for the
        lexicographic rank of a grasp among the C(n, 4), as in file order.)
    total : int
        How many grasps the file holds.
    mu : float
        The run's friction coefficient.
    """

    ids: tuple[int, int, int, int]
    points: np.ndarray
    normals: np.ndarray
    margin: float
    in_file: bool
    best: int | None
    total: int
    mu: float


def select_grasp(run: GraspRun, best: int | None = None, ids=None) -> GraspView:
    """The grasp at place ``best`` in margin order (default 0), or the one of contacts ``ids``.

    Margin order puts the file's grasps largest margin first, ties in row
    order. Four ``ids`` in any order name a grasp whether or not it is in the
    file; one that is not gets its margin computed (the exact test).

    Raises
    ------
    InvalidInputError
        Both were given, the place is out of range, or the ids are not four
        distinct contact ids of the run.
    """
    total = len(run.margins)
    if best is not None and ids is not None:
        raise InvalidInputError("give --best K or four contact ids, not both")
    if ids is None:
        if best is not None and best > 0 and np.isnan(run.margins).all() and len(run.margins):
            raise InvalidInputError(f"{run.path} has no margins (a --no-margin run): --best K needs them; name the grasp by its ids or --rank")
        best = 0 if best is None else best
        if total == 0:
            raise InvalidInputError(f"{run.path} holds no force-closure grasps: name one with --grasp I J K L")
        if not 0 <= best < total:
            raise InvalidInputError(
                f"--best {best} is out of range: {run.path} holds {total:,} grasps (0..{total - 1:,}, 0 = largest margin)"
            )
        row = int(run.margin_order[best])
        return _view(run, tuple(int(c) for c in run.ids[row]), float(run.margins[row]), True, best)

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
    where = np.flatnonzero(run.margin_order == row)
    return _view(run, tuple(wanted), float(run.margins[row]), True, int(where[0]))


def _view(run: GraspRun, ids: tuple, margin: float, in_file: bool, best: int | None) -> GraspView:
    ids = list(ids)
    return GraspView(
        ids=tuple(ids),
        points=run.contacts.points[ids].copy(),
        normals=run.contacts.normals[ids].copy(),
        margin=margin,
        in_file=in_file,
        best=best,
        total=len(run.margins),
        mu=run.mu,
    )


def describe_grasp(view: GraspView) -> str:
    """One line: the contact ids, the margin and where the grasp stands."""
    ids = ", ".join(str(c) for c in view.ids)
    if view.in_file and math.isnan(view.margin):
        return f"grasp ({ids}): force closure (margin not recorded: --no-margin run), row {view.best:,} of {view.total:,}"
    if view.in_file:
        return f"grasp ({ids}): margin {view.margin:.4g}, best {view.best:,} of {view.total:,} by margin (0 = largest)"
    return f"grasp ({ids}): not in the file (not force closure); computed margin {view.margin:.4g}"


# --------------------------------------------------------------------------
# geometry of the scene


def scene_scale(mesh: trimesh.Trimesh | np.ndarray) -> float:
    """The mesh's (or the (p, 3) points') bounding-box diagonal: what cones and spheres are sized by."""
    vertices = mesh if isinstance(mesh, np.ndarray) else np.asarray(mesh.vertices)
    return float(np.linalg.norm(np.ptp(vertices, axis=0)))


def run_drawable(run: GraspRun) -> trimesh.Trimesh | np.ndarray:
    """What to draw the run's grasps on: its mesh, or (p, 3) points when it has none.

    The points are the run's point cloud (at most ``SHOW_POINTS`` of them,
    evenly spread through the file) when the recorded or given object is a
    cloud, else the run's contacts.
    """
    from ..surface.objects import object_kind

    if run.mesh_path is None:
        return np.asarray(run.contacts.points)
    if object_kind(run.mesh_path) == "cloud":
        from ..surface.cloud import read_cloud

        points = read_cloud(run.mesh_path).points
        return np.asarray(points[:: max(1, -(-len(points) // SHOW_POINTS))])
    return run.mesh


def friction_cones(
    points, normals, half_angle: float, height: float, sections: int = CONE_SECTIONS
) -> tuple[np.ndarray, np.ndarray]:
    """Closed cone meshes with apex at each contact and body along -normal.

    Parameters
    ----------
    points : (c, 3) float
        Apexes (the contacts).
    normals : (c, 3) float
        Unit inward normals; each cone's axis runs from its apex along
        ``-normal`` (outside the object, see the module docstring).
    half_angle : float
        Half angle in radians, in (0, pi/2).
    height : float
        Distance from apex to base.
    sections : int
        Triangles around each cone.

    Returns
    -------
    vertices : (c, sections + 2, 3) float64
        Per cone: the apex, the base centre, then the base rim.
    faces : (2 * sections, 3) int64
        The same for every cone, wound outward: the sides, then the base.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    frames = contact_frames(np.asarray(normals, dtype=np.float64).reshape(-1, 3))
    axis, u, v = frames[..., 0], frames[..., 1], frames[..., 2]  # (c, 3) each
    phi = np.linspace(0.0, 2.0 * math.pi, sections, endpoint=False)
    radius = height * math.tan(half_angle)
    base = points - height * axis
    rim = base[:, None] + radius * (np.cos(phi)[:, None] * u[:, None] + np.sin(phi)[:, None] * v[:, None])
    vertices = np.concatenate((points[:, None], base[:, None], rim), axis=1)
    k = np.arange(sections)
    rim_k, rim_next = 2 + k, 2 + (k + 1) % sections
    # (u, v, n) is right-handed and the body runs along -n, so going round the
    # rim in +phi and closing at the apex winds the sides outward
    sides = np.column_stack((np.zeros(sections, dtype=np.int64), rim_k, rim_next))
    bottom = np.column_stack((np.ones(sections, dtype=np.int64), rim_next, rim_k))
    return vertices, np.concatenate((sides, bottom))


def contact_spheres(points, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Icospheres centred on the contacts.

    Returns
    -------
    vertices : (c, v, 3) float64
    faces : (f, 3) int64, the same for every sphere
    """
    unit = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=1.0)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return points[:, None] + radius * np.asarray(unit.vertices)[None], np.asarray(unit.faces, dtype=np.int64)


def _mesh_part(mesh: trimesh.Trimesh, alpha: float):
    """The object as a scene part: ("mesh", vertices (v, 3), faces (f, 3), rgba 0-255)."""
    rgba = (*MESH_COLOR, round(255 * alpha))
    return "mesh", np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), rgba


def _scene_parts(view: GraspView, mesh: trimesh.Trimesh):
    """(name, vertices (v, 3), faces (f, 3), rgba 0-255) of every part of the scene."""
    scale = scene_scale(mesh)
    theta = friction_half_angle(view.mu)
    cone_v, cone_f = friction_cones(view.points, view.normals, theta, CONE_HEIGHT_FRACTION * scale)
    sphere_v, sphere_f = contact_spheres(view.points, SPHERE_RADIUS_FRACTION * scale)
    parts = [] if isinstance(mesh, np.ndarray) else [_mesh_part(mesh, MESH_ALPHA)]
    for finger, color in enumerate(FINGER_COLORS):
        parts.append((f"contact_{finger}", sphere_v[finger], sphere_f, (*color, 255)))
    for finger, color in enumerate(FINGER_COLORS):
        parts.append((f"cone_{finger}", cone_v[finger], cone_f, (*color, 255)))
    return parts


def grasp_scene(view: GraspView, mesh: trimesh.Trimesh) -> trimesh.Scene:
    """The glTF-ready scene of one grasp (module docstring): mesh, 4 spheres, 4 cones.

    Every part is in world coordinates (identity node transforms); node and
    geometry names are ``mesh``, ``contact_0..3``, ``cone_0..3``. The scene's
    metadata ``graspscan`` holds the ids, margin, mu and cone convention.
    """
    scene = trimesh.Scene()
    for name, vertices, faces, rgba in _scene_parts(view, mesh):
        blend = rgba[3] < 255
        material = PBRMaterial(
            name=name,
            baseColorFactor=[c / 255.0 for c in rgba],
            metallicFactor=0.0,
            roughnessFactor=0.7,
            alphaMode="BLEND" if blend else "OPAQUE",
            doubleSided=True,
        )
        part = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
        part.visual = TextureVisuals(material=material)
        scene.add_geometry(part, geom_name=name, node_name=name)
    if isinstance(mesh, np.ndarray):  # no mesh: the cloud's points
        points = trimesh.PointCloud(mesh, colors=np.tile([*POINT_COLOR, 255], (len(mesh), 1)))
        scene.add_geometry(points, geom_name="points", node_name="points")
    scene.metadata["graspscan"] = {
        "ids": list(view.ids),
        "margin": view.margin,
        "in_file": view.in_file,
        "best": view.best,
        "mu": view.mu,
        "half_angle_deg": math.degrees(friction_half_angle(view.mu)),
        "cones": "apex at the contact, axis along -inward normal (drawn outside the object)",
    }
    return scene


def write_glb(scene: trimesh.Scene, path: str | os.PathLike) -> Path:
    """Write ``scene`` as a glTF binary (``.glb``), atomically.

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    data = scene.export(file_type="glb", include_normals=True)
    return _write_atomically(Path(path), lambda handle: handle.write(data))


# --------------------------------------------------------------------------
# pictures (matplotlib, imported here only)


def _matplotlib() -> SimpleNamespace:
    """The matplotlib pieces the pictures use (Agg canvas, no pyplot state), or a clear error."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
    except ImportError:
        raise MissingExtraError(f"pictures need matplotlib: {VIZ_INSTALL}") from None
    return SimpleNamespace(
        Figure=Figure, Canvas=FigureCanvasAgg, Line2D=Line2D, Poly3D=Poly3DCollection, Line3D=Line3DCollection
    )


def _view_direction(elevation: float, azimuth: float) -> np.ndarray:
    """Unit vector from the scene towards matplotlib's camera (degrees in)."""
    e, a = math.radians(elevation), math.radians(azimuth)
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])


def choose_view(points, normals, scale: float) -> tuple[float, float]:
    """(elevation, azimuth) in degrees that shows the contacts and cones best.

    Scores a grid of camera directions d by the least side-on cone
    (min |n_i x d|: a cone seen end-on is a disc), plus how far apart the
    contacts land in the picture (least projected pairwise distance, over the
    object's size), plus how oblique d is to the coordinate axes (min_k
    |e_k x d|: a view along an axis flattens a box into a rectangle); the
    first best wins, so the choice is deterministic.
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    best, best_score = (25.0, -60.0), -math.inf
    first, second = np.triu_indices(len(points), k=1)
    offsets = points[first] - points[second]  # (pairs, 3)
    for elevation in (20.0, 35.0, 50.0):
        for azimuth in np.arange(-180.0, 180.0, 15.0):
            d = _view_direction(elevation, float(azimuth))
            side_on = np.linalg.norm(np.cross(normals, d), axis=1).min()
            projected = offsets - np.outer(offsets @ d, d)
            spread = np.linalg.norm(projected, axis=1).min() / scale
            oblique = np.linalg.norm(np.cross(np.eye(3), d), axis=1).min()
            score = side_on + spread + oblique
            if score > best_score:
                best, best_score = (elevation, float(azimuth)), score
    return best


def _shaded(vertices: np.ndarray, faces: np.ndarray, rgba, light: np.ndarray) -> np.ndarray:
    """(f, 4) float face colours in [0, 1]: ``rgba`` under a two-sided Lambert light."""
    triangles = vertices[faces]
    normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(normal, axis=1)
    cosine = np.abs(normal @ light) / np.where(length > 0.0, length, 1.0)
    colors = np.empty((len(faces), 4))
    colors[:, :3] = np.asarray(rgba[:3]) / 255.0 * (0.45 + 0.55 * cosine)[:, None]
    colors[:, 3] = rgba[3] / 255.0
    return colors


def _feature_edges(mesh: trimesh.Trimesh) -> np.ndarray:
    """(e, 2, 3) float64: mesh edges where faces meet at more than FEATURE_EDGE_DEG."""
    sharp = np.asarray(mesh.face_adjacency_angles) > math.radians(FEATURE_EDGE_DEG)
    edges = np.asarray(mesh.face_adjacency_edges)[sharp]
    return np.asarray(mesh.vertices)[edges]


def _draw_mesh_axes(mpl, fig, position, parts, mesh, elevation, azimuth, zoom):
    """A 3D axes at ``position``, without axis lines, holding ``parts`` as one depth-sorted collection."""
    ax = fig.add_subplot(position, projection="3d", computed_zorder=False)
    ax.view_init(elev=elevation, azim=azimuth)
    d = _view_direction(elevation, azimuth)
    light = d + np.array([0.0, 0.0, 0.6])
    light /= np.linalg.norm(light)
    # one collection for every triangle, so that matplotlib's painter's sort
    # orders mesh, cones and spheres against each other, triangle by triangle
    triangles = np.concatenate([v[f] for _, v, f, _ in parts])
    colors = np.concatenate([_shaded(v, f, rgba, light) for _, v, f, rgba in parts])
    if isinstance(mesh, np.ndarray):  # no mesh: its points, small and faint, behind the cones
        ax.scatter(*mesh.T, s=2.0, c=[np.asarray(POINT_COLOR) / 255.0], alpha=POINT_ALPHA, linewidths=0, zorder=1)
    extent = np.concatenate((triangles.reshape(-1, 3), mesh)) if isinstance(mesh, np.ndarray) else triangles
    edges = np.zeros((0, 2, 3)) if isinstance(mesh, np.ndarray) else _feature_edges(mesh)
    if len(edges):  # a smooth mesh (the torus) has none
        ax.add_collection3d(mpl.Line3D(edges, colors=(0.25, 0.25, 0.3, 0.6), linewidths=0.8, zorder=1))
    ax.add_collection3d(mpl.Poly3D(triangles, facecolors=colors, edgecolors="none", linewidths=0.0, zorder=2))
    _cube_limits(ax, extent.reshape(-1, 3), zoom)
    ax.set_axis_off()
    return ax


def _cube_limits(ax, points: np.ndarray, zoom: float = 1.0) -> None:
    """Equal scales on all three axes: a cube around ``points`` (p, 3)."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = 0.5 * (low + high), 0.5 * float((high - low).max())
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0), zoom=zoom)


def _save_png(mpl, fig, path: str | os.PathLike, dpi: int) -> Path:
    mpl.Canvas(fig)
    return _write_atomically(Path(path), lambda handle: fig.savefig(handle, format="png", dpi=dpi))


def render_grasp_png(view: GraspView, mesh: trimesh.Trimesh, path: str | os.PathLike, dpi: int = 100) -> Path:
    """A picture of ``grasp_scene(view, mesh)``, titled with the ids and margin.

    Raises
    ------
    MissingExtraError
        matplotlib is not installed.
    OutputError
        The file cannot be written.
    """
    mpl = _matplotlib()
    fig = mpl.Figure(figsize=(6.4, 5.2))
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.08, top=0.98)
    elevation, azimuth = choose_view(view.points, view.normals, scene_scale(mesh))
    ax = _draw_mesh_axes(mpl, fig, 111, _scene_parts(view, mesh), mesh, elevation, azimuth, zoom=1.4)
    ax.set_title(describe_grasp(view), fontsize=10, y=0.97)
    theta = math.degrees(friction_half_angle(view.mu))
    handles = [
        mpl.Line2D([], [], marker="o", linestyle="none", markersize=8, color=np.asarray(c) / 255.0, label=f"contact {i}")
        for i, c in zip(view.ids, FINGER_COLORS)
    ]
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.04), ncol=4, fontsize=8, frameon=False)
    fig.text(
        0.5, 0.02, f"friction cones: half angle {theta:.3g}° (mu = {view.mu:.3g}), apex at the contact, "
        "opening outward along the inward normal's line", ha="center", fontsize=7, color="0.3",
    )
    return _save_png(mpl, fig, path, dpi)


def render_summary_png(run: GraspRun, path: str | os.PathLike, dpi: int = 100) -> Path:
    """All of a run's grasps: a histogram of their margins, and the contacts
    coloured by how many force-closure grasps use each (on the mesh when one
    is given or recorded, else as a bare 3D scatter).

    Raises
    ------
    MissingExtraError
        matplotlib is not installed.
    MeshError
        A mesh is recorded or given but cannot be loaded.
    OutputError
        The file cannot be written.
    """
    mpl = _matplotlib()
    mesh = run.mesh_or_none()
    fig = mpl.Figure(figsize=(11.0, 4.8))
    total = len(run.margins)
    hist = fig.add_subplot(121)
    if total and np.isnan(run.margins).all():
        hist.text(0.5, 0.5, "margins not recorded (--no-margin run)", ha="center", va="center", transform=hist.transAxes)
    elif total:
        hist.hist(run.margins, bins=40, color=np.asarray(FINGER_COLORS[1]) / 255.0)
    else:
        hist.text(0.5, 0.5, "no force-closure grasps", ha="center", va="center", transform=hist.transAxes)
    hist.set_xlabel("margin (t*/mu)")
    hist.set_ylabel("force-closure grasps")
    hist.set_title(f"{total:,} force-closure grasps of {len(run.contacts)} contacts", fontsize=10)

    uses = np.bincount(run.ids.ravel(), minlength=len(run.contacts))
    points = run.contacts.points
    if mesh is not None:  # fainter than in a grasp picture: the dots are the subject
        ax = _draw_mesh_axes(mpl, fig, 122, [_mesh_part(mesh, 0.6 * MESH_ALPHA)], mesh, 25.0, -60.0, zoom=1.1)
    else:
        ax = fig.add_subplot(122, projection="3d")
        ax.view_init(elev=25.0, azim=-60.0)
        _cube_limits(ax, points)
    dots = ax.scatter(*points.T, c=uses, cmap="viridis", s=28, edgecolors="black", linewidths=0.4, depthshade=False, zorder=3)
    fig.colorbar(dots, ax=ax, shrink=0.7, pad=0.12, label="force-closure grasps using the contact")
    ax.set_title(Path(run.mesh_path).name if run.mesh_path else "contacts", fontsize=10)
    return _save_png(mpl, fig, path, dpi)


# --------------------------------------------------------------------------
# the whole command


@dataclass(frozen=True)
class ShowResult:
    """What ``show_run`` did: the grasp drawn (None for a summary only) and the files written."""

    view: GraspView | None
    written: list[Path]


def default_scene_path(grasps_path: Path, view: GraspView) -> Path:
    """``box.parquet`` -> ``./box.best0.glb``, or ``./box.grasp-1-2-3-4.glb`` for a grasp not in the file."""
    name = Path(grasps_path).name
    stem = name[: -len(".parquet")] if name.endswith(".parquet") else name
    label = f"best{view.best}" if view.in_file else "grasp-" + "-".join(str(c) for c in view.ids)
    return Path.cwd() / f"{stem}.{label}.glb"


def show_run(
    grasps_path: str | os.PathLike,
    *,
    best: int | None = None,
    ids=None,
    scene: str | os.PathLike | None = None,
    mesh: str | os.PathLike | None = None,
    png: str | os.PathLike | None = None,
    summary_png: str | os.PathLike | None = None,
) -> ShowResult:
    """``graspscan show``: one grasp as a glTF scene and/or a picture, and a summary picture.

    A grasp is drawn unless only ``summary_png`` is asked for; with neither
    ``scene`` nor ``png`` the scene goes to ``default_scene_path``.
    """
    if png is not None or summary_png is not None:
        _matplotlib()  # fail before writing anything
    outputs = {"scene": scene, "picture": png, "summary picture": summary_png}
    check_show_paths(grasps_path, mesh, outputs)
    run = read_grasp_run(grasps_path, mesh)
    written: list[Path] = []
    view = None
    if not (summary_png is not None and scene is None and png is None and best is None and ids is None):
        view = select_grasp(run, best=best, ids=ids)
        if scene is None and png is None:
            scene = default_scene_path(run.path, view)
            check_show_paths(grasps_path, mesh, {**outputs, "scene": scene})
        drawable = run_drawable(run)
        if scene is not None:
            written.append(write_glb(grasp_scene(view, drawable), scene))
        if png is not None:
            written.append(render_grasp_png(view, drawable, png))
    if summary_png is not None:
        written.append(render_summary_png(run, summary_png))
    return ShowResult(view, written)


def check_show_paths(grasps_path, mesh, outputs: dict) -> None:
    """Refuse, before drawing, a scene or picture path that is the grasps file, its contacts or the mesh."""
    metadata = read_run_metadata(grasps_path)
    recorded = metadata.get("mesh")
    inputs = {
        "grasps file": grasps_path,
        "contacts file": contacts_path_for(grasps_path),
        "mesh": mesh if mesh is not None else recorded,
    }
    check_outputs_are_not_inputs(outputs, inputs)
