"""Loading a mesh from any format graspscan reads, validated and oriented outward.

``load_mesh`` reads STL, OBJ, PLY, OFF and GLB/GLTF through trimesh, keeps the
geometry only (materials and textures are never read, so Pillow is not
needed), merges every geometry of a scene into one mesh with its transform
applied, and then ``clean_mesh`` makes it safe to sample:

- exact duplicate vertices are merged (STL stores a triangle soup);
- degenerate triangles (flatter than ``tol_surface.degenerate_face`` of the mesh's
  size) and duplicate triangles (the same three vertices) are dropped;
- inconsistent winding is repaired by walking each connected shell;
- every closed shell with negative volume (inside out) is inverted, so that
  face normals point out of the object and their negatives point in.

A closed mesh is taken as a union of solid bodies: a closed shell that bounds
an internal cavity is oriented like a body too. Where bodies overlap (a convex
decomposition, as simulators ship collision meshes) the part of a body's
surface inside another body is out of a finger's reach: the mesh loads with
one ``MeshWarning`` saying how much area that is, and the samplers place
contacts only on the outer surface (``bodies.py``; a cavity inside a body is
hidden the same way). A surface that is not closed still loads, with one
``MeshWarning``: there is no inside to point to where it is open.

``mesh_formats`` reads a file's triangles; ``topology`` holds the steps on
the mesh's connectivity (winding, shells, planar facets).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from .bodies import Bodies
from .mesh_formats import MESH_FORMATS, read_triangles, trimesh_module
from .topology import closed_shell_labels, degenerate_faces, orient_shells, zero_thickness_shells
from ..constants import MAX_MESH_COORDINATE
from ..errors import MeshError, MeshWarning
from ..io.files import file_sha256, input_file_problem

if TYPE_CHECKING:  # imported where a mesh is read or built: a run from a contacts file, check and info need none
    import trimesh

__all__ = [
    "MESH_FORMATS",
    "MeshWarning",
    "check_object_input",
    "clean_mesh",
    "load_mesh",
    "mesh_sha256",
]


def load_mesh(path: str | os.PathLike) -> trimesh.Trimesh:
    """Read a mesh file into one clean, outward-oriented triangle mesh.

    Parameters
    ----------
    path : str or path-like
        An ``.stl``, ``.obj``, ``.ply``, ``.off``, ``.glb`` or ``.gltf`` file.

    Returns
    -------
    mesh : trimesh.Trimesh
        All the file's triangles, in the file's coordinates, cleaned as
        ``clean_mesh`` describes. ``mesh.metadata["graspscan"]`` records what
        was dropped or repaired.

    Raises
    ------
    MeshError
        The file is missing, unreadable, of an unsupported type, corrupt,
        empty, holds no triangles or holds a non-finite coordinate.

    Warns
    -----
    MeshWarning
        Once, if the surface is not closed: its inward normals may be wrong
        where it is open. Once, if closed bodies overlap: how much of the
        surface lies inside another body (``metadata["graspscan"]`` has
        ``bodies``, ``faces_hidden``, ``faces_partly_hidden`` and
        ``hidden_area_fraction``).
    """
    path = Path(path)
    vertices, faces = read_triangles(path)
    return _clean_arrays(vertices, faces, str(path), stacklevel=3)


def clean_mesh(mesh: trimesh.Trimesh, *, name: str = "(in memory)") -> trimesh.Trimesh:
    """Return a validated, repaired copy of ``mesh`` (the steps of ``load_mesh``).

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Any triangle mesh; only its vertices and faces are used.
    name : str
        What to call the mesh in error and warning messages.

    Returns
    -------
    mesh : trimesh.Trimesh
        A new mesh: exact duplicate vertices merged, degenerate and duplicate
        faces dropped, winding made consistent, closed shells outward.

    Raises
    ------
    MeshError
        No triangles, a non-finite coordinate or a face index out of range.
    """
    import trimesh

    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshError(f"{name} must be a trimesh.Trimesh, got {type(mesh).__name__}")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    return _clean_arrays(vertices, faces, name, stacklevel=3)


def check_object_input(path: str | os.PathLike) -> Path:
    """``path`` as a Path, if it names a regular file a mesh or cloud reader may open (never opened here).

    For the commands that take an object file, before any output is
    checked or any work done (a missing input is said as missing).

    Raises
    ------
    MeshError
        A name too long, no such file, a folder, a fifo or a device,
        unreadable or empty (``io.files.input_file_problem``).
    """
    problem = input_file_problem(path, "mesh file")
    if problem:
        raise MeshError(problem)
    return Path(path)


def mesh_sha256(path: str | os.PathLike) -> str:
    """Return the SHA-256 hex digest of a mesh file's bytes (for run metadata; ``io.files.file_sha256``).

    Raises
    ------
    MeshError
        The file is missing, no regular file, or unreadable.
    """
    return file_sha256(path, MeshError, "mesh file")


# --------------------------------------------------------------------------
# cleaning


def _clean_arrays(
    vertices: np.ndarray, faces: np.ndarray, name: str, stacklevel: int
) -> trimesh.Trimesh:
    """The cleaning steps of ``clean_mesh`` on raw arrays; see the module docstring."""
    if faces.size == 0:
        raise MeshError(f"mesh {name} contains no triangles")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(f"mesh {name} faces must have shape (f, 3), got {faces.shape}")
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshError(f"mesh {name} vertices must have shape (v, 3), got {vertices.shape}")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"mesh {name} has a face index out of range")
    if not np.isfinite(vertices).all():
        raise MeshError(f"mesh {name} has a non-finite vertex coordinate (NaN or inf)")
    largest = float(np.abs(vertices[np.unique(faces)]).max())
    if largest > MAX_MESH_COORDINATE:
        raise MeshError(
            f"mesh {name} has coordinates up to {largest:.3g}: graspscan takes coordinates up to "
            f"{MAX_MESH_COORDINATE:g} in magnitude (its areas and volumes must fit in float64); rescale the mesh"
        )

    vertices, faces = _merge_vertices(vertices, faces)
    used = np.unique(faces)
    scale = float(np.linalg.norm(np.ptp(vertices[used], axis=0)))

    degenerate = degenerate_faces(vertices[faces], scale)
    faces = faces[~degenerate]
    # the same three vertices twice, in whatever order or winding: keep the first
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    keep = np.sort(first)
    duplicates = len(faces) - len(keep)
    faces = faces[keep]
    if len(faces) == 0:
        raise MeshError(f"mesh {name} has no non-degenerate triangles")
    vertices, faces = _drop_unreferenced(vertices, faces)

    faces, reoriented, open_edges = orient_shells(vertices, faces)
    if open_edges:
        warnings.warn(
            f"mesh {name} is not a closed, consistently wound surface ({open_edges} open, "
            "non-manifold or misoriented edges): inward normals may be wrong where the "
            "surface is open",
            MeshWarning,
            stacklevel=stacklevel,
        )
    shells = closed_shell_labels(faces)
    flat = zero_thickness_shells(vertices, faces, shells)
    if flat:
        warnings.warn(
            f"mesh {name} has {flat} closed shell{'s' if flat > 1 else ''} of zero thickness (enclosing no volume): "
            "inside and outside are not defined there, so contact normals on it may point either way",
            MeshWarning,
            stacklevel=stacklevel,
        )
    hidden = Bodies.from_arrays(vertices, faces, shells).hidden_surface()
    if hidden["faces_hidden"] or hidden["faces_partly_hidden"]:
        warnings.warn(
            f"mesh {name} is {hidden['bodies']} overlapping bodies: about {hidden['area_fraction']:.0%} of its "
            f"surface area ({hidden['faces_hidden']:,} faces wholly, {hidden['faces_partly_hidden']:,} partly) "
            "lies inside another body; contacts are sampled only on the outer surface",
            MeshWarning,
            stacklevel=stacklevel,
        )
    mesh = trimesh_module().Trimesh(vertices=vertices, faces=faces, process=False)
    mesh.metadata["graspscan"] = {
        "source": name,
        "degenerate_faces_dropped": int(degenerate.sum()),
        "duplicate_faces_dropped": int(duplicates),
        "faces_reoriented": int(reoriented),
        "closed": open_edges == 0,
        "bodies": hidden["bodies"],
        "faces_hidden": hidden["faces_hidden"],
        "faces_partly_hidden": hidden["faces_partly_hidden"],
        "hidden_area_fraction": hidden["area_fraction"],
    }
    return mesh


def _merge_vertices(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices with exactly equal coordinates, keeping first-seen order."""
    vertices = vertices + 0.0  # -0.0 becomes 0.0, so the two merge
    _, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)  # unique rows in the order they first appear
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return vertices[first[order]], rank[inverse.reshape(-1)][faces]


def _drop_unreferenced(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove vertices no face uses, keeping the order of the others."""
    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    index = np.cumsum(used) - 1
    return vertices[used], index[faces]
