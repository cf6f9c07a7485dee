"""Closest points on a triangle mesh for points moved a little from points on it, compiled.

``closest_on_mesh`` serves ``analysis.robust``: copy s of contact c is the
contact's point moved by a small step, and its closest surface point is
wanted, with its face. Two facts keep the search small and exact:

- the contact lies on the surface, so the copy's closest surface point is
  within twice the step of the contact: only faces that near the contact
  (``candidates``, found by the caller with a k-d tree of face centroids)
  can hold it;
- the face the contact lies on gives a distance u; a face whose bounding
  sphere (centroid, radius) is farther than u from the copy cannot be nearer
  and is never evaluated.

The closest point on one triangle is Ericson's (Real-Time Collision
Detection, 2005, §5.1.5): by the Voronoi region of the point. The package
build compiles it into graspscan's extension module (``compiled``); run in
the interpreter it is the same code.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.marks import kernel

__all__ = ["closest_on_mesh", "closest_on_triangle"]


@kernel
def closest_on_triangle(triangle, x, out) -> float:
    """Write the closest point of ``triangle`` (3, 3) to ``x`` (3,) into ``out``; return the squared distance."""
    a, b, c = triangle[0], triangle[1], triangle[2]
    d1 = d2 = d3 = d4 = d5 = d6 = 0.0
    for k in range(3):
        ab, ac = b[k] - a[k], c[k] - a[k]
        d1 += ab * (x[k] - a[k])
        d2 += ac * (x[k] - a[k])
        d3 += ab * (x[k] - b[k])
        d4 += ac * (x[k] - b[k])
        d5 += ab * (x[k] - c[k])
        d6 += ac * (x[k] - c[k])
    vc, vb, va = d1 * d4 - d3 * d2, d5 * d2 - d1 * d6, d3 * d6 - d5 * d4
    if d1 <= 0.0 and d2 <= 0.0:  # vertex a
        v, w = 0.0, 0.0
    elif d3 >= 0.0 and d4 <= d3:  # vertex b
        v, w = 1.0, 0.0
    elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:  # edge ab
        v, w = d1 / (d1 - d3), 0.0
    elif d6 >= 0.0 and d5 <= d6:  # vertex c
        v, w = 0.0, 1.0
    elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:  # edge ac
        v, w = 0.0, d2 / (d2 - d6)
    elif va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:  # edge bc
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        v, w = 1.0 - t, t
    else:  # inside the face
        total = va + vb + vc
        v, w = vb / total, vc / total
    squared = 0.0
    for k in range(3):
        out[k] = a[k] + v * (b[k] - a[k]) + w * (c[k] - a[k])
        squared += (out[k] - x[k]) ** 2
    return squared if math.isfinite(squared) else np.inf  # a degenerate face: never the nearest


@kernel
def check_mesh_arrays(triangles, centroids, radii, centres, moved, starts, candidates, on, faces) -> None:
    """Raise ValueError unless ``closest_on_mesh``'s arrays agree in shape and every candidate is a face."""
    count, copies, faces_count = moved.shape[0], moved.shape[1], triangles.shape[0]
    if triangles.shape[1] != 3 or triangles.shape[2] != 3 or centroids.shape[0] != faces_count or radii.shape[0] != faces_count:
        raise ValueError("triangles, centroids and radii must describe the same faces")
    if centres.shape[0] != count or starts.shape[0] != count + 1 or moved.shape[2] != 3:
        raise ValueError("moved, centres and starts must describe the same contacts")
    if on.shape[0] != count or on.shape[1] != copies or on.shape[2] != 3 or faces.shape[0] != count or faces.shape[1] != copies:
        raise ValueError("on and faces must have the shape of moved")
    for index in range(candidates.shape[0]):
        if candidates[index] < 0 or candidates[index] >= faces_count:
            raise ValueError("a candidate is not a face")
    for c in range(count):
        if starts[c] < 0 or starts[c] > starts[c + 1] or starts[c + 1] > candidates.shape[0]:
            raise ValueError("starts must index candidates in order")


@kernel
def closest_on_mesh(triangles, centroids, radii, centres, moved, starts, candidates, on, faces) -> None:
    """Closest surface points (and their faces) of ``moved`` (C, S, 3), copies of ``centres`` (C, 3).

    ``candidates[starts[c]:starts[c + 1]]`` are the faces that may lie
    within twice the largest step of contact c (a superset is fine; an
    empty list means every face). Writes ``on`` (C, S, 3) and ``faces``
    (C, S) int64; ties go to the lower face index.
    """
    count, copies = moved.shape[0], moved.shape[1]
    check_mesh_arrays(triangles, centroids, radii, centres, moved, starts, candidates, on, faces)
    point = np.empty(3)
    every = np.arange(triangles.shape[0])
    for c in range(count):
        mine = candidates[starts[c]:starts[c + 1]] if starts[c + 1] > starts[c] else every
        reach = 0.0
        for s in range(copies):
            step = 0.0
            for k in range(3):
                step += (moved[c, s, k] - centres[c, k]) ** 2
            reach = max(reach, 4.0 * step)  # (twice the step) squared
        reach = reach * (1.0 + 1e-9) + 1e-24
        home, home_gap = -1, np.inf
        kept = np.empty(len(mine), dtype=np.int64)
        used = 0
        for f in mine:
            gap = closest_on_triangle(triangles[f], centres[c], point)
            if gap < home_gap or (gap == home_gap and f < home):
                home, home_gap = f, gap
            if gap <= reach:
                kept[used] = f
                used += 1
        for s in range(copies):
            x = moved[c, s]
            best = closest_on_triangle(triangles[home], x, on[c, s])
            best_face = home
            for index in range(used):
                f = kept[index]
                if f == home:
                    continue
                centre_gap = 0.0
                for k in range(3):
                    centre_gap += (x[k] - centroids[f, k]) ** 2
                lower = math.sqrt(centre_gap) - radii[f]
                if lower > 0.0 and lower * lower > best * (1.0 + 1e-9):
                    continue  # its bounding sphere is farther than the best face
                squared = closest_on_triangle(triangles[f], x, point)
                if squared < best or (squared == best and f < best_face):
                    best, best_face = squared, f
                    for k in range(3):
                        on[c, s, k] = point[k]
            faces[c, s] = best_face
