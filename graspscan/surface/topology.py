"""A triangle mesh's topology: connected pieces, consistent winding, closed shells, planar facets.

``orient_shells`` makes the winding consistent within each connected shell
and turns every closed shell outward (by its signed volume);
``closed_shell_labels`` numbers the closed shells (the solid bodies), and
``zero_thickness_shells`` counts those that enclose no volume.
``planar_facet_labels`` groups adjacent coplanar faces into the planar
facets that the paper's sampler (§7.2) draws from; ``degenerate_faces``
flags the triangles too flat to be in any.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..constants import tol_surface

if TYPE_CHECKING:
    import trimesh

__all__ = [
    "closed_shell_labels",
    "component_labels",
    "degenerate_faces",
    "orient_shells",
    "planar_facet_labels",
    "planar_facets",
    "zero_thickness_shells",
]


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


def orient_shells(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int, int]:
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


def zero_thickness_shells(vertices: np.ndarray, faces: np.ndarray, shells: np.ndarray) -> int:
    """How many closed shells enclose no volume (``tol_surface.zero_thickness`` of their diagonal cubed).

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (f, 3) int64
        Consistently wound within each shell.
    shells : (f,) int64
        ``closed_shell_labels(faces)``.
    """
    closed = shells >= 0
    if not closed.any():
        return 0
    count = int(shells.max()) + 1
    label, mine = shells[closed], faces[closed]
    corners = vertices[mine]  # (m, 3, 3)
    low = np.full((count, 3), np.inf)
    high = np.full((count, 3), -np.inf)
    np.minimum.at(low, label, corners.min(axis=1))
    np.maximum.at(high, label, corners.max(axis=1))
    centre = 0.5 * (low + high)
    tri = corners - centre[label][:, None, :]  # about each shell's own centre, for accuracy
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    volume = np.abs(np.bincount(label, weights=signed, minlength=count))
    diagonal = np.linalg.norm(high - low, axis=1)
    return int(np.count_nonzero(volume <= tol_surface.zero_thickness * diagonal**3))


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
