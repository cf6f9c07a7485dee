"""Families of four-finger grasps for soundness and agreement tests.

Each generator takes a numpy Generator and a count and returns
``points, normals`` of shape (count, 4, 3), normals unit and inward. The
regular families sample contacts on simple solids; the degenerate families
put exact zeros and ties into the filter's sign tests. Every family's
samples hold force-closure grasps, and the soundness checks assert that
they do, so they can fail.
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
    """All four, or three of the four, contacts on one line.

    Four contacts on a line are never force closure (no contact force turns
    the object about the line); they get random normals. Of the grasps with
    contacts 0 to 2 on the line and contact 3 off it, half get random normals
    and half are force closure by construction: contacts 0 and 1 pinch along
    the line (normals along it, towards each other) and contacts 2 and 3
    pinch across it (contact 3 off the line, normals along 3 - 2). The normal
    forces balance, and contact 3's friction turns the object about the line,
    so the grasp is force closure for any mu > 0.
    """
    direction = _unit(rng.normal(size=(count, 1, 3)))
    origin = rng.normal(size=(count, 1, 3))
    points = origin + rng.normal(size=(count, 4, 1)) * direction
    normals = _unit(rng.normal(size=(count, 4, 3)))
    kind = rng.integers(0, 4, count)  # 0, 1: four on the line; 2: three, random normals; 3: three, two pinches
    three = kind >= 2
    points[three, 3] = rng.normal(size=(int(three.sum()), 3))
    pinch = np.flatnonzero(kind == 3)
    d = direction[pinch, 0]
    across = _unit(np.cross(d, rng.normal(size=(pinch.size, 3))))  # a unit vector normal to the line
    centre = origin[pinch, 0] + rng.normal(size=(pinch.size, 1)) * d
    reach = rng.uniform(0.2, 1.5, (pinch.size, 3, 1))
    points[pinch, 0], normals[pinch, 0] = centre - reach[:, 0] * d, d
    points[pinch, 1], normals[pinch, 1] = centre + reach[:, 1] * d, -d
    points[pinch, 2], normals[pinch, 2] = centre + rng.uniform(-1.0, 1.0, (pinch.size, 1)) * reach[:, 0] * d, across
    points[pinch, 3], normals[pinch, 3] = points[pinch, 2] + reach[:, 2] * across, -across
    return points, normals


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


# --------------------------------------------------------------------------
# ill-conditioned families: nearly degenerate, not exactly


def _log_uniform(rng, low, high, shape):
    return 10.0 ** rng.uniform(np.log10(low), np.log10(high), shape)


def _random_base(rng, count):
    """Box, sphere or cylinder contacts, a third each (grasp by grasp)."""
    points, normals = box(rng, count)
    for family, share in ((sphere, 1 / 3), (cylinder, 1 / 2)):
        other_p, other_n = family(rng, count)
        use = (rng.random(count) < share)[:, None, None]
        points, normals = np.where(use, other_p, points), np.where(use, other_n, normals)
    return points, normals


def near_coincident_pairs(rng, count):
    """One or two pairs of contacts 1e-12 to 1e-4 apart (relative to unit size).

    The partner's normal is the same (a finger pair on one face), the
    opposite (a pinch through a thin sheet, a false force closure for Clarabel
    alone) or
    the same perturbed by up to 1e-9.
    """
    points, normals = _random_base(rng, count)
    separation = _log_uniform(rng, 1e-12, 1e-4, (count, 2, 1))
    offset = separation * _unit(rng.normal(size=(count, 2, 3)))
    kind = rng.integers(0, 3, (count, 2, 1))
    partner_n = np.where(kind == 1, -normals[:, 0::2], normals[:, 0::2])
    partner_n = np.where(kind == 2, _unit(partner_n + 1e-9 * rng.normal(size=(count, 2, 3))), partner_n)
    points[:, 1::2] = points[:, 0::2] + offset
    normals[:, 1::2] = partner_n
    one_pair = rng.random(count) < 0.5  # then contacts 2, 3 keep their own places
    own_p, own_n = _random_base(rng, int(one_pair.sum()))
    points[one_pair, 3], normals[one_pair, 3] = own_p[:, 3], own_n[:, 3]
    return points, normals


def nearly_collinear(rng, count):
    """Three or four contacts within 1e-12 to 1e-6 of a line; random or in-line-plane normals."""
    direction = _unit(rng.normal(size=(count, 1, 3)))
    origin = rng.normal(size=(count, 1, 3))
    points = origin + rng.normal(size=(count, 4, 1)) * direction
    points += _log_uniform(rng, 1e-12, 1e-6, (count, 1, 1)) * rng.normal(size=(count, 4, 3))
    three = rng.random(count) < 0.5
    points[three, 3] = rng.normal(size=(int(three.sum()), 3))
    normals = _unit(rng.normal(size=(count, 4, 3)))
    axis_normal = rng.random(count) < 0.3  # normals perpendicular to the line
    perpendicular = _unit(normals - (normals * direction).sum(-1, keepdims=True) * direction)
    normals[axis_normal] = perpendicular[axis_normal]
    return points, normals


def nearly_coplanar(rng, count):
    """Contacts and normals within 1e-12 to 1e-8 of one plane (like the five-degree grasp of test_ill_conditioned).

    Half on the box's side faces at z = 0 (in-plane axis normals), half with
    random in-plane positions and normals; then every z is perturbed.
    """
    box_p, box_n = coplanar(rng, count)
    free_p, free_n = coplanar_random_normals(rng, count)
    free_n[..., 2] = 0.0
    free_n = _unit(free_n)
    use_box = (rng.random(count) < 0.5)[:, None, None]
    points, normals = np.where(use_box, box_p, free_p), np.where(use_box, box_n, free_n)
    points[..., 2] += _log_uniform(rng, 1e-12, 1e-8, (count, 1)) * rng.normal(size=(count, 4))
    normals[..., 2] += _log_uniform(rng, 1e-12, 1e-8, (count, 1)) * rng.normal(size=(count, 4))
    return points, _unit(normals)


def perturbed_normals(rng, count):
    """The exactly degenerate families with every normal perturbed by about 1e-9."""
    names = ("box", "box_grid", "coplanar", "parallel_normals", "antipodal_pairs", "repeated_contact")
    pick = rng.integers(0, len(names), count)
    points, normals = np.empty((count, 4, 3)), np.empty((count, 4, 3))
    for index, name in enumerate(names):
        rows = np.flatnonzero(pick == index)
        if rows.size:
            points[rows], normals[rows] = ALL[name](rng, rows.size)
    normals = _unit(normals + _log_uniform(rng, 1e-10, 1e-8, (count, 4, 1)) * rng.normal(size=(count, 4, 3)))
    return points, normals


ILL_CONDITIONED = {
    "near_coincident_pairs": near_coincident_pairs,
    "nearly_collinear": nearly_collinear,
    "nearly_coplanar": nearly_coplanar,
    "perturbed_normals": perturbed_normals,
}
