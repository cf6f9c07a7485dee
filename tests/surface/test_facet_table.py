"""The facet sampler's geometry: each facet's minimum-area bounding rectangle, the 2D convex hull."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspscan.surface.facet_table import convex_hull_2d, rows_rectangle_coordinates, unit_square_coordinates


def brute_force_rectangle_area(points: np.ndarray) -> float:
    """Smallest bounding-rectangle area over a fine sweep of orientations.

    An upper bound on the true minimum, and close to it.
    """
    angles = np.linspace(0.0, np.pi / 2, 20001)
    along = np.column_stack((np.cos(angles), np.sin(angles)))
    across = np.column_stack((-along[:, 1], along[:, 0]))
    u, v = along @ points.T, across @ points.T
    return float((np.ptp(u, axis=1) * np.ptp(v, axis=1)).min())


def side_lengths(points: np.ndarray, square: np.ndarray) -> np.ndarray:
    """The rectangle's two sides, from points and their unit-square coordinates.

    The square maps back onto the rectangle by scaling its axes and an
    isometry, so |p_i - p_j|^2 = a^2 du^2 + b^2 dv^2: least squares for a, b.
    """
    i, j = np.triu_indices(len(points), k=1)
    du, dv = square[i, 0] - square[j, 0], square[i, 1] - square[j, 1]
    d2 = ((points[i] - points[j]) ** 2).sum(axis=1)
    sides2, *_ = np.linalg.lstsq(np.column_stack((du**2, dv**2)), d2, rcond=None)
    return np.sqrt(sides2)


def rectangle_area(points: np.ndarray, directions: np.ndarray) -> float:
    """Area of the rectangle ``unit_square_coordinates`` picks, in the points' units."""
    square = unit_square_coordinates(points[None], directions[None])[0]
    assert square.min() == 0.0 and square.max() == 1.0
    return float(side_lengths(points, square).prod())


@pytest.mark.parametrize("seed", range(8))
def test_all_pairs_and_hull_edges_find_the_minimum_rectangle(seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(9, 2)) * [3.0, 1.0]
    points = points @ np.array([[np.cos(seed), -np.sin(seed)], [np.sin(seed), np.cos(seed)]])
    i, j = np.triu_indices(len(points), k=1)
    by_pairs = rectangle_area(points, points[j] - points[i])
    hull = points[convex_hull_2d(points)]
    by_hull = rectangle_area(points, np.roll(hull, -1, axis=0) - hull)
    brute = brute_force_rectangle_area(points)
    assert by_pairs == pytest.approx(by_hull, rel=1e-9)
    assert brute * (1 - 1e-3) <= by_pairs <= brute * (1 + 1e-9)


def test_rectangle_of_a_rotated_rectangle_is_itself():
    corners = np.array([[0, 0], [3, 0], [3, 1], [0, 1]], dtype=float)
    turn = np.radians(30.0)
    corners = corners @ np.array([[np.cos(turn), np.sin(turn)], [-np.sin(turn), np.cos(turn)]])
    i, j = np.triu_indices(4, k=1)
    assert rectangle_area(corners, corners[j] - corners[i]) == pytest.approx(3.0, rel=1e-12)


def test_rectangles_of_single_triangles_are_minimal():
    """Each lone triangle gets its minimum-area bounding rectangle."""
    rng = np.random.default_rng(0)
    triangles = rng.normal(size=(50, 3, 3))
    vertices = triangles.reshape(-1, 3)
    faces = np.arange(150).reshape(50, 3)
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    square = rows_rectangle_coordinates(
        vertices, faces, np.arange(50), np.ones(50, dtype=np.int64), normals
    )
    twice_area = np.linalg.norm(
        np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1
    )
    for k in range(50):
        # the triangle in 2D coordinates of its own plane
        planar = triangles[k] @ np.linalg.svd(triangles[k] - triangles[k].mean(axis=0))[2][:2].T
        area = side_lengths(triangles[k], square[k]).prod()
        brute = brute_force_rectangle_area(planar)
        assert brute * (1 - 1e-3) <= area <= brute * (1 + 1e-9)
        # the smallest rectangle around a triangle has at most twice its area
        assert area <= twice_area[k] * (1 + 1e-9)


def test_a_facet_of_many_vertices_finds_its_rectangle_through_its_hull():
    """A fan of 40 triangles around a tilted 41-gon: the hull path gives the minimum."""
    rng = np.random.default_rng(1)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 40))
    rim = np.column_stack((3 * np.cos(angles), np.sin(angles), np.zeros(40)))
    points = np.vstack(([[0.0, 0.0, 0.0]], rim))
    turn = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])[:3, :3]
    vertices = points @ turn.T
    faces = np.array([[0, 1 + i, 1 + (i + 1) % 40] for i in range(40)])
    normal = turn @ [0.0, 0.0, 1.0]
    square = rows_rectangle_coordinates(
        vertices, faces, np.array([0]), np.array([40]), normal[None]
    )
    corners = square.reshape(-1, 2)
    assert corners.min() == 0.0 and corners.max() == 1.0
    area = side_lengths(vertices[faces].reshape(-1, 3), corners).prod()
    brute = brute_force_rectangle_area(points[:, :2])
    assert brute * (1 - 1e-3) <= area <= brute * (1 + 1e-9)


def test_convex_hull_2d():
    # the unit square's corners, its centre, a point on an edge, another inside
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0], [0.2, 0.7]], float)
    hull = convex_hull_2d(square)
    assert sorted(hull.tolist()) == [0, 1, 2, 3]
    ring = square[hull]
    x, y = ring[:, 0], ring[:, 1]
    signed_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert signed_area == pytest.approx(1.0)  # counter-clockwise
