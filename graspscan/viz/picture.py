"""Pictures of a run: one grasp (``render_grasp_png``), and all its grasps (``render_summary_png``).

Pictures use matplotlib's 3D axes on the Agg canvas (no window, no display),
from the optional extra ``graspscan[viz]``; matplotlib is imported only when
a picture is drawn (``load_matplotlib``). A grasp's picture shows the parts
of its glTF scene (``scene``), seen from the direction that shows its
contacts and cones best (``choose_view``).
"""

from __future__ import annotations

import math
import os
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import trimesh

from ..errors import MissingExtraError
from ..filter.reasons import friction_half_angle
from ..io.files import write_atomically
from .scene import FINGER_COLORS, MESH_ALPHA, POINT_COLOR, mesh_part, scene_parts, scene_scale
from .view import GraspView, ShownRun, describe_grasp

__all__ = ["VIZ_INSTALL", "choose_view", "load_matplotlib", "render_grasp_png", "render_summary_png"]

#: Mesh edges drawn in pictures: where adjacent faces meet at more than this.
FEATURE_EDGE_DEG = 20.0
#: Points drawn for a run without a mesh are this opaque in pictures.
POINT_ALPHA = 0.45

VIZ_INSTALL = "pip install 'graspscan[viz]'"


def load_matplotlib() -> SimpleNamespace:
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


#: A grasp picture's title lines wrap at this many characters (what its width holds at 10 points).
_TITLE_WIDTH = 80


def _near_the_object(parts: list, mesh) -> list:
    """The parts, less the hand's geoms wholly farther than the object's size from its bounding box (a
    forearm): the picture frames the grasp; the glTF scene keeps them all."""
    vertices = mesh if isinstance(mesh, np.ndarray) else np.asarray(mesh.vertices)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    reach = scene_scale(mesh)

    def near(part) -> bool:
        outside = np.maximum(np.maximum(low - part[1], part[1] - high), 0.0)
        return bool(np.linalg.norm(outside, axis=1).min() <= reach)

    return [part for part in parts if not part[0].startswith("hand_") or near(part)]


def _save_png(mpl, fig, path: str | os.PathLike, dpi: int, mesh_sha256: str | None = None) -> Path:
    """Write the figure as PNG, atomically; ``mesh_sha256`` (the object drawn) goes in a text chunk."""
    mpl.Canvas(fig)
    metadata = {"graspscan mesh_sha256": mesh_sha256} if mesh_sha256 else None
    return write_atomically(path, lambda handle: fig.savefig(handle, format="png", dpi=dpi, metadata=metadata))


def render_grasp_png(
    view: GraspView, mesh: trimesh.Trimesh, path: str | os.PathLike, dpi: int = 100, mesh_sha256: str | None = None,
) -> Path:
    """A picture of ``grasp_scene(view, mesh)``, titled with the ids and margin (``mesh_sha256`` recorded in it).

    Raises
    ------
    MissingExtraError
        matplotlib is not installed.
    OutputError
        The file cannot be written.
    """
    mpl = load_matplotlib()
    fig = mpl.Figure(figsize=(6.4, 5.2))
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.08, top=0.98)
    elevation, azimuth = choose_view(view.points, view.normals, scene_scale(mesh))
    parts = _near_the_object(scene_parts(view, mesh), mesh)
    ax = _draw_mesh_axes(mpl, fig, 111, parts, mesh, elevation, azimuth, zoom=1.4)
    lines = describe_grasp(view).replace("; hand: ", "\nhand: ").split("\n")
    ax.set_title("\n".join(textwrap.fill(line, _TITLE_WIDTH) for line in lines), fontsize=10, y=0.97)
    theta = math.degrees(friction_half_angle(view.mu))
    handles = [
        mpl.Line2D([], [], marker="o", linestyle="none", markersize=8, color=np.asarray(c) / 255.0, label=f"contact {i}")
        for i, c in zip(view.ids, FINGER_COLORS)
    ]
    if view.finger_radius is not None:  # the translucent spheres resting on the contacts
        handles.append(mpl.Line2D([], [], marker="o", linestyle="none", markersize=11, color="0.55", alpha=0.6,
                                  label=f"fingertips, radius {view.finger_radius:.3g}"))
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.04), ncol=len(handles), fontsize=8, frameon=False)
    fig.text(
        0.5, 0.02, f"friction cones: half angle {theta:.3g}° (mu = {view.mu:.3g}), apex at the contact, "
        "opening outward along the inward normal's line", ha="center", fontsize=7, color="0.3",
    )
    return _save_png(mpl, fig, path, dpi, mesh_sha256)


def render_summary_png(run: ShownRun, path: str | os.PathLike, dpi: int = 100) -> Path:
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
    mpl = load_matplotlib()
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
        ax = _draw_mesh_axes(mpl, fig, 122, [mesh_part(mesh, 0.6 * MESH_ALPHA)], mesh, 25.0, -60.0, zoom=1.1)
    else:
        ax = fig.add_subplot(122, projection="3d")
        ax.view_init(elev=25.0, azim=-60.0)
        _cube_limits(ax, points)
    dots = ax.scatter(*points.T, c=uses, cmap="viridis", s=28, edgecolors="black", linewidths=0.4, depthshade=False, zorder=3)
    fig.colorbar(dots, ax=ax, shrink=0.7, pad=0.12, label="force-closure grasps using the contact")
    ax.set_title(Path(run.mesh_path).name if run.mesh_path else "contacts", fontsize=10)
    return _save_png(mpl, fig, path, dpi)
