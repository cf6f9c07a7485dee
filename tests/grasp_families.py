"""Families of four-finger grasps for soundness and agreement tests.

Each generator takes a numpy Generator and a count and returns
``points, normals`` of shape (count, 4, 3), normals unit and inward. The
regular families sample contacts on simple solids; the degenerate families
of design.md put exact zeros and ties into the filter's sign tests.
"""

from __future__ import annotations

import numpy as np
import trimesh

BOX_EXTENTS = np.array([1.0, 0.7, 0.5])  # half extents of a 2 x 1.4 x 1 box


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def box_contacts(rng, shape):
    """Points uniform on the faces of the box (face chosen uniformly), inward normals."""
    face = rng.integers(0, 6, shape)
    axis, sign = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
    points = rng.uniform(-1.0, 1.0, shape + (3,)) * BOX_EXTENTS
    np.put_along_axis(points, axis[..., None], (sign * BOX_EXTENTS[axis])[..., None], axis=-1)
    normals = np.zeros(shape + (3,))
    np.put_along_axis(normals, axis[..., None], -sign[..., None], axis=-1)
    return points, normals


def box(rng, count):
    return box_contacts(rng, (count, 4))


def box_grid(rng, count):
    """Box contacts on a coarse grid: many exactly repeated coordinates and ties."""
    points, normals = box_contacts(rng, (count, 4))
    on_face = np.abs(np.abs(points) - BOX_EXTENTS) < 1e-12
    grid = np.round(points * 4) / 4
    return np.where(on_face, points, np.clip(grid, -BOX_EXTENTS, BOX_EXTENTS)), normals


def sphere(rng, count):
    points = _unit(rng.normal(size=(count, 4, 3)))
    return points, -points


def cylinder(rng, count, radius=0.6, half_height=0.8):
    """Side (by area) and caps of a cylinder about z."""
    side_area, cap_area = 2 * np.pi * radius * 2 * half_height, np.pi * radius**2
    on_side = rng.random((count, 4)) < side_area / (side_area + 2 * cap_area)
    angle = rng.uniform(0, 2 * np.pi, (count, 4))
    side_points = np.stack([radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-half_height, half_height, (count, 4))], -1)
    side_normals = np.stack([-np.cos(angle), -np.sin(angle), np.zeros_like(angle)], -1)
    r = radius * np.sqrt(rng.random((count, 4)))
    top = np.where(rng.random((count, 4)) < 0.5, 1.0, -1.0)
    cap_points = np.stack([r * np.cos(angle), r * np.sin(angle), top * half_height], -1)
    cap_normals = np.stack([np.zeros_like(r), np.zeros_like(r), -top], -1)
    return np.where(on_side[..., None], side_points, cap_points), np.where(on_side[..., None], side_normals, cap_normals)


def convex_hull(rng, count, vertices=12, contacts=60):
    """Random convex polyhedra; contacts sampled by area on each, grasps among them."""
    points, normals = [], []
    per_hull = 200
    for _ in range(-(-count // per_hull)):
        hull = trimesh.convex.convex_hull(rng.normal(size=(vertices, 3)) * rng.uniform(0.3, 1.5, 3))
        surface, faces = trimesh.sample.sample_surface(hull, contacts, seed=int(rng.integers(2**31)))
        inward = -hull.face_normals[faces]
        pick = np.array([rng.choice(contacts, 4, replace=False) for _ in range(per_hull)])
        points.append(surface[pick])
        normals.append(inward[pick])
    return np.concatenate(points)[:count], np.concatenate(normals)[:count]


def coplanar(rng, count):
    """Four contacts on the box's side faces in the plane z = 0: in-plane normals."""
    points, normals = box_contacts(rng, (count, 4))
    side = rng.integers(0, 4, (count, 4))
    axis, sign = side // 2, np.where(side % 2 == 0, 1.0, -1.0)
    points = rng.uniform(-1.0, 1.0, (count, 4, 3)) * BOX_EXTENTS
    np.put_along_axis(points, axis[..., None], (sign * BOX_EXTENTS[axis])[..., None], axis=-1)
    points[..., 2] = 0.0
    normals = np.zeros((count, 4, 3))
    np.put_along_axis(normals, axis[..., None], -sign[..., None], axis=-1)
    return points, normals


def coplanar_random_normals(rng, count):
    """Contacts in one plane with arbitrary normals."""
    points = rng.normal(size=(count, 4, 3))
    points[..., 2] = 0.0
    return points, _unit(rng.normal(size=(count, 4, 3)))


def collinear(rng, count):
    """All four, or three of the four, contacts on one line; random normals."""
    direction = _unit(rng.normal(size=(count, 1, 3)))
    origin = rng.normal(size=(count, 1, 3))
    points = origin + rng.normal(size=(count, 4, 1)) * direction
    three = rng.random(count) < 0.5
    points[three, 3] = rng.normal(size=(three.sum(), 3))
    return points, _unit(rng.normal(size=(count, 4, 3)))


def parallel_normals(rng, count):
    """Every normal +-z, contacts anywhere (top and bottom of a slab, or one side)."""
    points = rng.normal(size=(count, 4, 3))
    sign = np.where(rng.random((count, 4)) < 0.5, 1.0, -1.0)
    same_side = rng.random(count) < 0.3
    sign[same_side] = 1.0
    points[..., 2] = -0.5 * sign
    normals = np.zeros((count, 4, 3))
    normals[..., 2] = sign
    return points, normals


def antipodal_pairs(rng, count):
    """Two antipodal pairs: on a sphere (p, -p) and on the box (same face coordinates)."""
    half = count // 2
    p = _unit(rng.normal(size=(half, 2, 3)))
    sphere_points = np.concatenate([p[:, :1], -p[:, :1], p[:, 1:], -p[:, 1:]], axis=1)
    box_points, box_normals = box_contacts(rng, (count - half, 2))
    mirrored = np.where(np.abs(box_normals) > 0, -box_points, box_points)
    points_b = np.stack([box_points[:, 0], mirrored[:, 0], box_points[:, 1], mirrored[:, 1]], axis=1)
    normals_b = np.stack([box_normals[:, 0], -box_normals[:, 0], box_normals[:, 1], -box_normals[:, 1]], axis=1)
    return np.concatenate([sphere_points, points_b]), np.concatenate([-sphere_points, normals_b])


def repeated_contact(rng, count):
    """One contact appears twice (box or sphere contacts)."""
    points, normals = box(rng, count)
    sphere_points, sphere_normals = sphere(rng, count)
    use_sphere = (rng.random(count) < 0.5)[:, None, None]
    points, normals = np.where(use_sphere, sphere_points, points), np.where(use_sphere, sphere_normals, normals)
    slot = rng.integers(1, 4, count)
    rows = np.arange(count)
    points[rows, slot], normals[rows, slot] = points[rows, 0], normals[rows, 0]
    return points, normals


def plane_torque_sets(rng, count, theta=np.radians(10.0)):
    """Relative positions inside (or exactly on) a friction cone: the torque set is a plane.

    Contact 1 sits on the line through contact 0 along contact 1's normal,
    tilted by up to 1.5 theta, so p1 - p0 lies inside, on or outside F_1.
    """
    points, normals = box(rng, count)
    tilt = rng.uniform(0, 1.5, count) * theta
    tilt[: count // 5] = theta  # exactly on the cone
    axis = _unit(np.cross(normals[:, 1], rng.normal(size=(count, 3))))
    direction = np.cos(tilt)[:, None] * normals[:, 1] + np.sin(tilt)[:, None] * axis
    points[:, 1] = points[:, 0] + rng.uniform(0.2, 1.5, (count, 1)) * direction
    return points, normals


REGULAR = {"box": box, "box_grid": box_grid, "sphere": sphere, "cylinder": cylinder, "convex_hull": convex_hull}
DEGENERATE = {
    "coplanar": coplanar,
    "coplanar_random_normals": coplanar_random_normals,
    "collinear": collinear,
    "parallel_normals": parallel_normals,
    "antipodal_pairs": antipodal_pairs,
    "repeated_contact": repeated_contact,
    "plane_torque_sets": plane_torque_sets,
}
ALL = {**REGULAR, **DEGENERATE}
