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

``planar_facet_labels`` groups adjacent coplanar faces into the planar facets
that the paper's sampler (§7.2) draws from.
"""

from __future__ import annotations

import codecs
import os
import warnings
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from .bodies import Bodies
from ..constants import MAX_MESH_COORDINATE, tol_surface
from ..errors import MeshError, MeshWarning
from ..io.files import sha256_of_file

if TYPE_CHECKING:  # imported where a mesh is read or built: a run from a contacts file, check and info need none
    import trimesh

__all__ = [
    "MESH_FORMATS",
    "MeshWarning",
    "clean_mesh",
    "closed_shell_labels",
    "component_labels",
    "degenerate_faces",
    "load_mesh",
    "mesh_sha256",
    "planar_facet_labels",
    "planar_facets",
]

#: File extensions ``load_mesh`` reads (lower case, without the dot).
MESH_FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf")

# Loaders that would otherwise read materials and textures: geometry is all
# graspscan needs, and texture images would want Pillow.
_SKIP_MATERIALS = frozenset({"obj", "glb", "gltf"})

# An exception's text is cut to this many characters in a one-line message.
_MESSAGE_CHARS = 200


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
    _check_readable_file(path)
    file_type = path.suffix.lower().lstrip(".")
    if file_type not in MESH_FORMATS:
        raise MeshError(
            f"cannot read mesh {path}: unsupported file type {path.suffix or '(none)'!r} "
            f"(supported: {', '.join('.' + f for f in MESH_FORMATS)})"
        )
    options = {"skip_materials": True} if file_type in _SKIP_MATERIALS else {}
    if file_type == "stl":
        _check_stl(path)
    try:
        # numpy may complain while a loader chews on a corrupt file; the file
        # is judged by what comes out of it, below
        with np.errstate(all="ignore"):
            import trimesh

            scene = trimesh.load_scene(str(path), file_type=file_type, process=False, **options)
    except ModuleNotFoundError as exc:
        # trimesh reaches for an optional package when a file is not what its
        # type says (e.g. to guess the text encoding of a corrupt STL)
        raise MeshError(f"cannot read mesh {path}: not a valid .{file_type} file (corrupt or truncated)") from exc
    except Exception as exc:  # trimesh raises anything from a corrupt file
        raise MeshError(f"cannot read mesh {path}: {_describe(exc)}") from exc
    vertices, faces = _scene_triangles(scene, path)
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


def mesh_sha256(path: str | os.PathLike) -> str:
    """Return the SHA-256 hex digest of a mesh file's bytes (for run metadata).

    Raises
    ------
    MeshError
        The file is missing or unreadable.
    """
    path = Path(path)
    _check_readable_file(path, allow_empty=True)
    try:
        return sha256_of_file(path)
    except OSError as exc:
        raise MeshError(f"cannot read mesh {path}: {exc.strerror or exc}") from exc


def degenerate_faces(triangles: np.ndarray, scale: float) -> np.ndarray:
    """Flag triangles too flat to have an area or a normal.

    Parameters
    ----------
    triangles : (m, 3, 3) float
        Vertex positions of each triangle.
    scale : float
        The mesh's size (its bounding-box diagonal).

    Returns
    -------
    degenerate : (m,) bool
        True where the triangle's height over its longest edge is at most
        ``tol_surface.degenerate_face * scale`` (or its longest edge is zero).
    """
    triangles = np.asarray(triangles, dtype=np.float64)
    edges = triangles[:, [1, 2, 0]] - triangles
    longest = np.linalg.norm(edges, axis=2).max(axis=1)
    twice_area = np.linalg.norm(np.cross(edges[:, 0], -edges[:, 2]), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        height = np.where(longest > 0.0, twice_area / longest, 0.0)
    return (longest == 0.0) | (height <= tol_surface.degenerate_face * scale)


def planar_facet_labels(mesh: trimesh.Trimesh) -> np.ndarray:
    """The planar facet each face belongs to.

    A facet is a maximal group of adjacent faces in one plane; a face in no
    such group is a facet by itself. Like trimesh's ``mesh.facets`` but
    strict: trimesh joins adjacent faces less than about a degree apart, and
    the joins chain, so on a finely tessellated curved surface its "facets"
    bend by tens of degrees. Here two adjacent faces join only when each one's
    far vertex lies within ``tol_surface.coplanar`` of the mesh's size from the other's
    plane, and a group whose vertices stray further than that from its mean
    plane falls apart into single faces.

    Parameters
    ----------
    mesh : trimesh.Trimesh

    Returns
    -------
    labels : (f,) int64
        The facet of each face, facets numbered 0, 1, ... in the order of
        their first face; -1 for a degenerate face, which is in no facet.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    count = len(faces)
    if count == 0:
        return np.zeros(0, dtype=np.int64)
    triangles = vertices[faces]
    cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    twice_area = np.linalg.norm(cross, axis=1)
    scale = float(np.linalg.norm(np.ptp(triangles.reshape(-1, 3), axis=0)))
    usable = ~degenerate_faces(triangles, scale)
    normals = np.zeros_like(cross)
    normals[usable] = cross[usable] / twice_area[usable, None]
    limit = tol_surface.coplanar * scale

    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    far = np.asarray(mesh.face_adjacency_unshared, dtype=np.int64).reshape(-1, 2)
    a, b = pairs[:, 0], pairs[:, 1]
    # distance of each face's far vertex from the other face's plane
    from_a = np.einsum("ij,ij->i", vertices[far[:, 1]] - triangles[a, 0], normals[a])
    from_b = np.einsum("ij,ij->i", vertices[far[:, 0]] - triangles[b, 0], normals[b])
    joined = (
        usable[a]
        & usable[b]
        & (np.einsum("ij,ij->i", normals[a], normals[b]) > 0.0)
        & (np.abs(from_a) <= limit)
        & (np.abs(from_b) <= limit)
    )
    labels = component_labels(pairs[joined], count)

    # the chain of joins must not have bent: every vertex near the mean plane
    mean = np.zeros((count, 3))
    np.add.at(mean, labels, normals * twice_area[:, None])
    length = np.linalg.norm(mean, axis=1, keepdims=True)
    mean = np.divide(mean, length, out=np.zeros_like(mean), where=length > 0.0)
    offsets = np.einsum("fvk,fk->fv", triangles, mean[labels])
    low = np.full(count, np.inf)
    high = np.full(count, -np.inf)
    np.minimum.at(low, labels, offsets.min(axis=1))
    np.maximum.at(high, labels, offsets.max(axis=1))
    bent = (high - low)[labels] > 2.0 * limit
    labels = np.where(bent, np.arange(count), labels)

    # number the facets by their first face
    labels = np.where(usable, labels, -1)
    _, first, inverse = np.unique(labels[usable], return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    labels[usable] = rank[inverse.reshape(-1)]
    return labels.astype(np.int64)


def planar_facets(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Groups of two or more adjacent faces in one plane (see ``planar_facet_labels``).

    Returns
    -------
    facets : list of (k,) int64
        Sorted face indices of each group of k >= 2 faces, in the order of
        their first face. Faces in no group are facets by themselves.
    """
    labels = planar_facet_labels(mesh)
    faces = np.flatnonzero(labels >= 0)
    faces = faces[np.argsort(labels[faces], kind="stable")]
    counts = np.bincount(labels[faces]) if len(faces) else np.zeros(0, dtype=np.int64)
    groups = np.split(faces, np.cumsum(counts)[:-1])
    return [group for group in groups if len(group) >= 2]


def component_labels(edges: np.ndarray, count: int) -> np.ndarray:
    """Connected components of a graph on ``count`` nodes.

    Hooking and pointer jumping in numpy: each round, every root with an edge
    to a smaller root hangs under the smallest such root, then every node
    jumps to its root; the label of a component is its smallest node.

    Parameters
    ----------
    edges : (e, 2) int
    count : int

    Returns
    -------
    labels : (count,) int64, the smallest node of each node's component
    """
    parent = np.arange(count, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    while True:
        while True:  # jump to the roots
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
        u, v = parent[edges[:, 0]], parent[edges[:, 1]]
        differ = u != v
        if not differ.any():
            return parent
        np.minimum.at(parent, np.maximum(u[differ], v[differ]), np.minimum(u[differ], v[differ]))


# --------------------------------------------------------------------------
# reading


def _check_readable_file(path: Path, allow_empty: bool = False) -> None:
    """Raise MeshError unless ``path`` is an existing, readable, non-empty file."""
    try:
        exists, is_dir = path.exists(), path.is_dir()
    except OSError as exc:  # a name too long, a folder on the way that cannot be entered
        raise MeshError(f"cannot read mesh {path}: {exc.strerror or exc}") from exc
    if not exists:
        raise MeshError(f"mesh file not found: {path}")
    if is_dir:
        raise MeshError(f"mesh path is a directory, not a file: {path}")
    try:
        with open(path, "rb"):
            pass
        size = path.stat().st_size
    except OSError as exc:
        raise MeshError(f"cannot read mesh {path}: {exc.strerror or exc}") from exc
    if size == 0 and not allow_empty:
        raise MeshError(f"mesh file is empty: {path}")


_STL_HEADER = 84  # 80 bytes of header, then the uint32 triangle count
_STL_TRIANGLE = 50  # normal, three vertices (12 float32) and a uint16


def _check_stl(path: Path) -> None:
    """Raise one clear MeshError for an STL that is neither binary STL of its stated length nor ASCII STL.

    trimesh, handed such a file, guesses at text encodings (and asks for an
    optional package to do it); the file's own structure says more.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            head = handle.read(_STL_HEADER)
            if size >= _STL_HEADER and size == _STL_HEADER + _STL_TRIANGLE * int.from_bytes(head[80:84], "little"):
                return  # binary STL of exactly the length its count says
            text = head + handle.read(min(size, 1 << 20))
    except OSError as exc:
        raise MeshError(f"cannot read mesh {path}: {exc.strerror or exc}") from exc
    if text.lstrip().lower().startswith(b"solid"):
        try:  # text (a name may be UTF-8; the read may end inside a character)
            codecs.getincrementaldecoder("utf-8")().decode(text, final=False)
            return  # ASCII STL: trimesh parses it, or says what is wrong
        except UnicodeDecodeError:
            pass
    if size >= _STL_HEADER:
        count = int.from_bytes(text[80:84], "little")
        detail = (
            f"its header counts {count:,} triangles ({_STL_HEADER + _STL_TRIANGLE * count:,} bytes) but it has "
            f"{size:,} bytes, and it is not ASCII STL text"
        )
    else:
        detail = f"{size} bytes is shorter than a binary STL header, and it is not ASCII STL text"
    raise MeshError(f"cannot read mesh {path}: not a valid STL file, truncated or corrupt ({detail})")


def _describe(exc: BaseException) -> str:
    """One line saying what went wrong, from any exception."""
    text = " ".join(str(exc).split())
    if len(text) > _MESSAGE_CHARS:
        text = text[: _MESSAGE_CHARS - 3] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _scene_triangles(scene: trimesh.Scene, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate every triangle mesh instance of a scene, transforms applied.

    Returns
    -------
    vertices : (v, 3) float64
    faces : (f, 3) int64
    """
    vertices, faces = [], []
    offset = 0
    for node in scene.graph.nodes_geometry:
        transform, geometry_name = scene.graph[node]
        geometry = scene.geometry.get(geometry_name)
        if not isinstance(geometry, _trimesh().Trimesh) or len(geometry.faces) == 0:
            continue  # a point cloud, a path or an empty mesh: nothing to touch
        v = np.asarray(geometry.vertices, dtype=np.float64)
        f = np.asarray(geometry.faces, dtype=np.int64)
        if f.ndim != 2 or f.shape[1] != 3 or f.min() < 0 or f.max() >= len(v):
            raise MeshError(f"cannot read mesh {path}: a face refers to a vertex that is not there")
        transform = np.asarray(transform, dtype=np.float64)
        rotation = transform[:3, :3]
        with np.errstate(all="ignore"):
            v = v @ rotation.T + transform[:3, 3]
            mirrored = np.linalg.det(rotation) < 0.0
        if mirrored:  # a mirroring transform turns the surface inside out
            f = f[:, ::-1]
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    if not faces:
        raise MeshError(f"mesh {path} contains no triangles")
    return np.concatenate(vertices), np.concatenate(faces)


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

    faces, reoriented, open_edges = _orient(vertices, faces)
    if open_edges:
        warnings.warn(
            f"mesh {name} is not a closed, consistently wound surface ({open_edges} open, "
            "non-manifold or misoriented edges): inward normals may be wrong where the "
            "surface is open",
            MeshWarning,
            stacklevel=stacklevel,
        )
    hidden = Bodies.from_arrays(vertices, faces, closed_shell_labels(faces)).hidden_surface()
    if hidden["faces_hidden"] or hidden["faces_partly_hidden"]:
        warnings.warn(
            f"mesh {name} is {hidden['bodies']} overlapping bodies: about {hidden['area_fraction']:.0%} of its "
            f"surface area ({hidden['faces_hidden']:,} faces wholly, {hidden['faces_partly_hidden']:,} partly) "
            "lies inside another body; contacts are sampled only on the outer surface",
            MeshWarning,
            stacklevel=stacklevel,
        )
    mesh = _trimesh().Trimesh(vertices=vertices, faces=faces, process=False)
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


def _edge_pairs(faces: np.ndarray):
    """Group the directed edges of ``faces`` by the undirected edge they lie on.

    Returns
    -------
    bad_edges : int
        Undirected edges not shared by exactly two faces (open or non-manifold).
    pair_faces : (e, 2) int64
        For each edge shared by exactly two faces, those faces.
    same_direction : (e,) bool
        True where both faces run along that edge the same way (inconsistent
        winding: one of the two must flip).
    """
    start = faces.reshape(-1)
    end = faces[:, [1, 2, 0]].reshape(-1)
    face_of_edge = np.repeat(np.arange(len(faces)), 3)
    low, high = np.minimum(start, end), np.maximum(start, end)
    key = low * (int(faces.max()) + 1) + high
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    boundaries = np.flatnonzero(np.diff(key_sorted)) + 1
    group_start = np.concatenate(([0], boundaries))
    counts = np.diff(np.concatenate((group_start, [len(key_sorted)])))
    two = group_start[counts == 2]
    first, second = order[two], order[two + 1]
    pair_faces = np.column_stack((face_of_edge[first], face_of_edge[second]))
    same_direction = start[first] == start[second]
    return int((counts != 2).sum()), pair_faces, same_direction


def _orient(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Make winding consistent within each shell and turn closed shells outward.

    Returns
    -------
    faces : (f, 3) int64
        Faces, some with their winding reversed.
    reoriented : int
        How many faces were reversed.
    open_edges : int
        Edges that are open, non-manifold or still inconsistently wound.
    """
    bad_edges, pair_faces, same_direction = _edge_pairs(faces)
    flip, _ = _winding_flips(len(faces), pair_faces, same_direction)

    # a shell is closed when every edge of it is shared by exactly two faces,
    # wound in opposite directions once the flips are applied
    oriented = faces.copy()
    oriented[flip] = oriented[flip][:, ::-1]
    shell, open_edges = _closed_shells(oriented)

    # signed volume of each shell (divergence theorem), about the mesh's centre
    # for accuracy; for a closed shell the choice of centre does not matter
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    tri = vertices[oriented] - centre
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    closed = shell >= 0
    volume = np.bincount(shell[closed], weights=signed[closed], minlength=len(faces))
    flip ^= closed & (volume[np.maximum(shell, 0)] < 0.0)

    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces, int(flip.sum()), open_edges


def closed_shell_labels(faces: np.ndarray) -> np.ndarray:
    """The closed shell (solid body) each face belongs to.

    Parameters
    ----------
    faces : (f, 3) int
        Triangles, consistently wound within each shell (as ``load_mesh``
        leaves them).

    Returns
    -------
    labels : (f,) int64
        The shell of each face, shells numbered 0, 1, ... in the order of
        their first face; -1 for a face of a shell that is not closed (an edge
        not shared by exactly two faces, or two faces wound the same way along
        an edge): such a shell bounds no solid.
    """
    faces = np.asarray(faces, dtype=np.int64)
    shell, _ = _closed_shells(faces)
    closed = shell >= 0
    _, number = np.unique(shell[closed], return_inverse=True)  # shells' labels are their first faces
    labels = np.full(len(faces), -1, dtype=np.int64)
    labels[closed] = number.reshape(-1)
    return labels


def _closed_shells(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Each face's shell (its smallest face index), -1 if the shell is open; and the bad edges.

    Returns
    -------
    shell : (f,) int64
    open_edges : int
        Edges that are open, non-manifold or inconsistently wound.
    """
    bad_edges, pair_faces, same_direction = _edge_pairs(faces)
    shell = component_labels(pair_faces, len(faces))
    open_shell = np.zeros(len(faces), dtype=bool)  # indexed by a shell's label
    if bad_edges:
        # shells holding an edge not shared by exactly two faces
        start = faces.reshape(-1)
        end = faces[:, [1, 2, 0]].reshape(-1)
        low, high = np.minimum(start, end), np.maximum(start, end)
        key = low * (int(faces.max()) + 1) + high
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        edge_bad = counts[inverse.reshape(-1)] != 2
        open_shell[shell[np.repeat(np.arange(len(faces)), 3)[edge_bad]]] = True
    open_shell[shell[pair_faces[same_direction, 0]]] = True
    return np.where(open_shell[shell], -1, shell), bad_edges + int(same_direction.sum())


def _winding_flips(face_count: int, pair_faces: np.ndarray, same_direction: np.ndarray):
    """Which faces to reverse so that adjacent faces agree, and each face's shell.

    Walks each connected shell from its first face (only when some pair of
    faces disagrees; otherwise no face flips), then keeps the orientation most
    of the shell's faces had in the file.

    Returns
    -------
    flip : (f,) bool
    shell : (f,) int64, the label of each face's connected shell
    """
    if not same_direction.any():
        return np.zeros(face_count, dtype=bool), component_labels(pair_faces, face_count)

    # adjacency lists: neighbour and whether crossing to it changes orientation
    a = np.concatenate((pair_faces[:, 0], pair_faces[:, 1]))
    b = np.concatenate((pair_faces[:, 1], pair_faces[:, 0]))
    parity = np.concatenate((same_direction, same_direction))
    order = np.argsort(a, kind="stable")
    indptr = np.searchsorted(a[order], np.arange(face_count + 1)).tolist()
    neighbour = b[order].tolist()
    changes = parity[order].tolist()

    flip_list = [-1] * face_count
    shell_list = [-1] * face_count
    label = 0
    for root in range(face_count):
        if flip_list[root] >= 0:
            continue
        flip_list[root] = 0
        shell_list[root] = label
        stack = [root]
        while stack:
            face = stack.pop()
            for k in range(indptr[face], indptr[face + 1]):
                other = neighbour[k]
                if flip_list[other] < 0:
                    flip_list[other] = flip_list[face] ^ changes[k]
                    shell_list[other] = label
                    stack.append(other)
        label += 1
    flip = np.array(flip_list, dtype=bool)
    shell = np.array(shell_list, dtype=np.int64)
    # keep the majority's orientation: then an open surface stays as the file had it
    flipped = np.bincount(shell, weights=flip, minlength=label)
    size = np.bincount(shell, minlength=label)
    flip ^= (flipped > size / 2.0)[shell]
    return flip, shell


def _trimesh():
    """The trimesh module, imported on first use (about 0.6 s: networkx, PIL, scipy)."""
    import trimesh

    return trimesh
