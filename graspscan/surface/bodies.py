"""The outer surface of a mesh made of several overlapping solid bodies.

Collision meshes (a convex decomposition such as V-HACD's, the kind simulators
ship) are unions of closed bodies that overlap. Loaded as one mesh, the part of
each body's surface that lies inside another body is on no surface a finger
can touch. ``Bodies`` finds it:

- a point p on a face of body A is *covered* when the point one short step
  outward, p + s u (u the face's outward unit normal, s ``tol_surface.covered_step``
  times the mesh's bounding-box diagonal), lies inside a closed body other
  than A. The step settles the points that lie on another body's surface: on
  two bodies that touch face to face the step goes into the other body
  (covered), on two faces side by side in one plane it leaves both (not).
- "inside B" means B's generalized winding number at the point exceeds 1/2:
  the solid angle that B's outward triangles subtend there over 4 pi, 1
  inside a closed surface and 0 outside (van Oosterom and Strackee's formula
  per triangle). It needs no convexity and no ray tracing.

A surface that is not closed bounds nothing and covers no point; its own
points are tested against the closed bodies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import tol_surface

__all__ = ["Bodies", "winding_numbers"]

# winding_numbers works on at most about this many (point, triangle) pairs at once
_PAIR_CHUNK = 1 << 17

# The hidden-area estimate tests about this many fixed points of the surface
# (at least 4 per face; at most 256 per face on a mesh of few faces).
_ESTIMATE_POINTS = 4096


def _grid_weights(k: int) -> np.ndarray:
    """Barycentric weights (k*k, 3) of the centroids of the k*k triangles of a face's k-fold subdivision."""
    a, b = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    up = (a + b <= k - 1).reshape(-1)
    down = (a + b <= k - 2).reshape(-1)
    a, b = a.reshape(-1), b.reshape(-1)
    u = np.concatenate((a[up] + 1 / 3, a[down] + 2 / 3)) / k
    v = np.concatenate((b[up] + 1 / 3, b[down] + 2 / 3)) / k
    return np.column_stack((1.0 - u - v, u, v))


def winding_numbers(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The generalized winding number of a closed triangle surface at each point.

    Parameters
    ----------
    points : (p, 3) float
    triangles : (t, 3, 3) float
        The surface's triangles, wound counter-clockwise seen from outside.

    Returns
    -------
    winding : (p,) float64
        About 1 inside the surface, 0 outside, 1/2 on it.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    winding = np.zeros(len(points))
    step = max(1, _PAIR_CHUNK // max(len(triangles), 1))
    for start in range(0, len(points), step):
        relative = triangles[None] - points[start : start + step, None, None]  # (c, t, 3, 3)
        a, b, c = relative[:, :, 0], relative[:, :, 1], relative[:, :, 2]
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        triple = np.einsum("ctk,ctk->ct", a, np.cross(b, c))
        denominator = (
            la * lb * lc
            + np.einsum("ctk,ctk->ct", a, b) * lc
            + np.einsum("ctk,ctk->ct", b, c) * la
            + np.einsum("ctk,ctk->ct", c, a) * lb
        )
        # solid angle of each triangle: 2 atan2(triple, denominator); sum over 4 pi
        winding[start : start + step] = np.arctan2(triple, denominator).sum(axis=1) / (2.0 * np.pi)
    return winding


@dataclass(frozen=True)
class Bodies:
    """The closed bodies of a mesh, for telling covered surface points apart.

    Attributes
    ----------
    triangles : (f, 3, 3) float64
        The mesh's triangles, outward wound.
    labels : (f,) int64
        The closed body of each face (``topology.closed_shell_labels``), -1 for a
        face of an open surface.
    count : int
        How many closed bodies.
    lower, upper : (count, 3) float64
        Each body's bounding box.
    step : float
        The outward step, ``tol_surface.covered_step`` times the mesh's size.
    """

    triangles: np.ndarray
    labels: np.ndarray
    count: int
    lower: np.ndarray
    upper: np.ndarray
    step: float

    @classmethod
    def from_arrays(cls, vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> Bodies:
        """``vertices`` (v, 3), ``faces`` (f, 3), ``labels`` (f,) as ``closed_shell_labels`` gives them."""
        triangles = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
        labels = np.asarray(labels, dtype=np.int64)
        count = int(labels.max()) + 1 if labels.size else 0
        corners = triangles.reshape(-1, 3)
        scale = float(np.linalg.norm(np.ptp(corners, axis=0)))
        lower = np.full((count, 3), np.inf)
        upper = np.full((count, 3), -np.inf)
        corner_body = np.repeat(labels, 3)
        closed = corner_body >= 0
        for axis in range(3):
            np.minimum.at(lower[:, axis], corner_body[closed], corners[closed, axis])
            np.maximum.at(upper[:, axis], corner_body[closed], corners[closed, axis])
        return cls(triangles, labels, count, lower, upper, tol_surface.covered_step * scale)

    @property
    def may_overlap(self) -> bool:
        """Whether any two closed bodies' bounding boxes meet (else no point is covered)."""
        if self.count < 2:
            return False
        low, high = self.lower - self.step, self.upper + self.step
        meet = (low[:, None] <= high[None]).all(axis=2) & (low[None] <= high[:, None]).all(axis=2)
        return bool(np.triu(meet, k=1).any())

    def covered(self, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """Which surface points lie inside a body other than their own (see the module docstring).

        Parameters
        ----------
        points : (k, 3) float
            Points on the mesh's surface.
        faces : (k,) int
            The face each point lies on.

        Returns
        -------
        covered : (k,) bool
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1)
        covered = np.zeros(len(points), dtype=bool)
        if not self.may_overlap:
            return covered
        triangles = self.triangles[faces]
        outward = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        outward /= np.linalg.norm(outward, axis=1, keepdims=True)
        stepped = points + self.step * outward
        own = self.labels[faces]
        for body in range(self.count):
            near = (
                ~covered
                & (own != body)
                & (stepped >= self.lower[body] - self.step).all(axis=1)
                & (stepped <= self.upper[body] + self.step).all(axis=1)
            )
            if near.any():
                which = np.flatnonzero(near)
                covered[which] = winding_numbers(stepped[which], self.triangles[self.labels == body]) > 0.5
        return covered

    def hidden_surface(self) -> dict:
        """How much of the surface lies inside another body, estimated at fixed points of each face.

        Each face is cut into k x k similar triangles (k = 2 to 16, about
        ``_ESTIMATE_POINTS`` points in all) and their centroids are tested.

        Returns
        -------
        hidden : dict
            ``bodies`` (closed bodies), ``faces_hidden`` (faces whose
            points are all covered), ``faces_partly_hidden`` (some but not
            all) and ``area_fraction`` (the covered share of the surface
            area, each face weighted by its area and its covered points).
        """
        count = len(self.triangles)
        grid = _grid_weights(int(np.clip(np.ceil(np.sqrt(_ESTIMATE_POINTS / max(count, 1))), 2, 16)))
        if not self.may_overlap:
            share = np.zeros(count)
        else:
            faces = np.repeat(np.arange(count), len(grid))
            points = np.einsum("ki,kij->kj", np.tile(grid, (count, 1)), self.triangles[faces])
            share = self.covered(points, faces).reshape(count, len(grid)).mean(axis=1)
        cross = np.cross(self.triangles[:, 1] - self.triangles[:, 0], self.triangles[:, 2] - self.triangles[:, 0])
        area = np.linalg.norm(cross, axis=1)
        return {
            "bodies": self.count,
            "faces_hidden": int((share == 1.0).sum()),
            "faces_partly_hidden": int(((share > 0.0) & (share < 1.0)).sum()),
            "area_fraction": float((share * area).sum() / area.sum()),
        }
