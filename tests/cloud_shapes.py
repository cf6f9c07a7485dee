"""Point clouds sampled from known surfaces, with their true inward normals.

Each function returns ``points (N, 3)`` and ``inward (N, 3)`` unit normals,
and, where the surface has sharp edges, ``near_edge (N,)``: points within
``edge_band`` of an edge, whose normal is not defined by the neighbourhood.
"""

from __future__ import annotations

import numpy as np
import trimesh


def sphere(n: int, rng, radius: float = 1.0):
    """Uniform on a sphere."""
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return radius * p, -p


def torus(n: int, rng, major: float = 1.0, minor: float = 0.35):
    """Uniform on a torus about z (area density ~ major + minor cos v)."""
    u, v = np.empty(0), np.empty(0)
    while len(u) < n:
        cu = rng.uniform(0, 2 * np.pi, 2 * n)
        cv = rng.uniform(0, 2 * np.pi, 2 * n)
        keep = rng.uniform(0, major + minor, 2 * n) < major + minor * np.cos(cv)
        u, v = np.concatenate((u, cu[keep])), np.concatenate((v, cv[keep]))
    u, v = u[:n], v[:n]
    outward = np.column_stack((np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)))
    centre = np.column_stack((major * np.cos(u), major * np.sin(u), np.zeros(n)))
    return centre + minor * outward, -outward


def rounded_box(n: int, rng, half=(1.0, 0.7, 0.5), rounding: float = 0.2):
    """A box with rounded edges and corners (the inner box grown by a ball), roughly uniform."""
    inner = np.asarray(half) - rounding
    points, normals = [], []
    total = 0
    while total < n:
        x = rng.uniform(-1.0, 1.0, size=(4 * n, 3)) * (inner + rounding)
        closest = np.clip(x, -inner, inner)
        offset = x - closest
        distance = np.linalg.norm(offset, axis=1)
        keep = distance > 1e-9
        d = offset[keep] / distance[keep, None]
        points.append(closest[keep] + rounding * d)
        normals.append(d)
        total += int(keep.sum())
    return np.concatenate(points)[:n], -np.concatenate(normals)[:n]


def mesh_cloud(mesh: trimesh.Trimesh, n: int, rng, edge_band: float):
    """Uniform on a mesh's surface; normals of the faces; points near sharp edges flagged."""
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    inward = -np.asarray(mesh.face_normals)[faces]
    sharp = np.asarray(mesh.face_adjacency_angles) > np.radians(20.0)
    edges = np.asarray(mesh.vertices)[np.asarray(mesh.face_adjacency_edges)[sharp]]  # (e, 2, 3)
    near = np.zeros(len(points), dtype=bool)
    if len(edges):
        a, b = edges[:, 0], edges[:, 1]
        for start in range(0, len(points), 4096):
            p = points[start : start + 4096, None, :]
            ab = b - a
            t = np.clip(np.einsum("pei,ei->pe", p - a, ab) / np.einsum("ei,ei->e", ab, ab), 0.0, 1.0)
            distance = np.linalg.norm(p - (a + t[..., None] * ab), axis=2).min(axis=1)
            near[start : start + 4096] = distance < edge_band
    return points, inward, near


def flat_box(n: int, rng, width: float = 1.0, thickness: float = 0.01):
    """Uniform on a box width x width x thickness; flags points within 2 thickness of its rim."""
    mesh = trimesh.creation.box(extents=(width, width, thickness))
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    inward = -np.asarray(mesh.face_normals)[faces]
    near = (np.abs(points[:, :2]).max(axis=1) > width / 2 - 2 * thickness)
    return points, inward, near


def angles_deg(estimated, truth):
    """(N,) angle between two sets of unit vectors, in degrees."""
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", estimated, truth), -1.0, 1.0)))
