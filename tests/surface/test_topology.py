"""A mesh's topology: planar facets (strict, unlike trimesh's), connected components."""

from __future__ import annotations

import numpy as np
import trimesh

from graspscan.surface.topology import component_labels, planar_facet_labels, planar_facets


def box() -> trimesh.Trimesh:
    """A 2 x 1.4 x 1 box of 12 triangles: six facets of two."""
    return trimesh.creation.box(extents=(2.0, 1.4, 1.0))


def test_planar_facets_of_the_long_box():
    facets = planar_facets(box())
    assert len(facets) == 6 and all(len(f) == 2 for f in facets)
    labels = planar_facet_labels(box())
    assert sorted(np.bincount(labels).tolist()) == [2] * 6
    assert labels[0] == 0  # numbered by first face


def test_planar_facets_do_not_chain_around_a_fine_curved_surface():
    """trimesh's facets bend across a fine torus; ours are its planar quads only."""
    torus = trimesh.creation.torus(1.0, 0.4, major_sections=128, minor_sections=64)
    bent = max(len(f) for f in torus.facets)
    assert bent > 100  # trimesh joins hundreds of faces, degrees apart
    facets = planar_facets(torus)
    assert {len(f) for f in facets} == {2}
    for group in facets[:200]:
        normals = torus.face_normals[group]
        assert normals[0] @ normals[1] > 1 - 1e-12


def test_planar_facets_tolerate_float32_coordinates():
    """A tilted square cut into 200 triangles, stored as float32, is one facet."""
    u, v = np.meshgrid(np.linspace(0, 1, 11), np.linspace(0, 1, 11), indexing="ij")
    plane = np.column_stack((u.ravel(), v.ravel(), np.zeros(u.size)))
    turn = trimesh.transformations.rotation_matrix(0.9, [1.0, 2.0, 0.5])[:3, :3]
    vertices = (plane @ turn.T + [3.1, -2.7, 1.3]).astype(np.float32).astype(np.float64)
    index = np.arange(121).reshape(11, 11)
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
    faces = np.vstack((np.column_stack((a.ravel(), b.ravel(), c.ravel())),
                       np.column_stack((a.ravel(), c.ravel(), d.ravel()))))
    sheet = trimesh.Trimesh(vertices, faces, process=False)
    facets = planar_facets(sheet)
    assert len(facets) == 1 and len(facets[0]) == 200


def test_a_bent_sheet_is_two_facets():
    """Two coplanar-looking halves folded by a hundredth of a degree stay apart."""
    fold = np.radians(0.01)
    vertices = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
         [2, 0, np.sin(fold)], [2, 1, np.sin(fold)]], dtype=float
    )
    faces = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    facets = planar_facets(trimesh.Trimesh(vertices, faces, process=False))
    assert [f.tolist() for f in facets] == [[0, 1], [2, 3]]


def test_component_labels_match_a_union_find_oracle():
    rng = np.random.default_rng(4)
    for count, edge_count in ((1, 0), (10, 4), (200, 150), (500, 900)):
        edges = rng.integers(0, count, size=(edge_count, 2))
        parent = list(range(count))

        def root(i):
            while parent[i] != i:
                i = parent[i]
            return i

        for a, b in edges.tolist():
            parent[root(a)] = root(b)
        oracle = [min(j for j in range(count) if root(j) == root(i)) for i in range(count)]
        assert component_labels(edges, count).tolist() == oracle
