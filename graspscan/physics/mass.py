"""The mass properties of the object itself (its mesh, not its collision hulls, which fill concavities).

``mass_properties`` gives the volume, the centre of mass and the inertia
tensor about it, at unit density, of the solid a closed mesh bounds:

- bodies that do not overlap: the exact integrals over the closed surface
  (divergence theorem, ``trimesh``'s ``mass_properties``), summed;
- overlapping bodies (a convex decomposition shipped as one file): the
  union's, integrated at the centres of a grid of ``UNION_MASS_GRID_CELLS``
  cells along the bounding box's longest side (a point is inside a convex body
  when it is behind all its face planes, inside any other body when its
  winding number exceeds 1/2, ``surface.bodies``); summing the bodies' own
  integrals would count their overlaps twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import UNION_MASS_GRID_CELLS
from ..errors import MeshError

__all__ = ["MassProperties", "mass_properties"]

#: Grid points tested against a body at a time.
_POINT_CHUNK = 1 << 15


@dataclass(frozen=True)
class MassProperties:
    """A solid's volume, centre of mass (3,) and inertia tensor (3, 3) about it, at unit density, in its units.

    ``method`` says how: ``"surface"`` (exact) or ``"grid"`` (the union of overlapping bodies).
    """

    volume: float
    centre: np.ndarray
    inertia: np.ndarray
    method: str


def mass_properties(mesh) -> MassProperties:
    """The mass properties of the solid a closed mesh bounds (module docstring).

    Raises
    ------
    MeshError
        The mesh is not closed, or bounds no volume.
    """
    from ..surface.bodies import Bodies
    from .collision import body_meshes

    bodies = body_meshes(mesh)
    labels = np.concatenate([np.full(len(b.faces), i) for i, b in enumerate(bodies)])
    faces = np.concatenate([b.faces for b in bodies])
    overlapping = Bodies.from_arrays(np.asarray(mesh.vertices), faces, labels).may_overlap
    if overlapping:
        result = _union_on_grid(bodies)
    else:
        result = _surface_integrals(bodies)
    if not (np.isfinite(result.volume) and result.volume > 0):
        raise MeshError("the mesh bounds no volume: a simulated object needs a solid")
    return result


def _surface_integrals(bodies) -> MassProperties:
    """Exact volume, centre and inertia of non-overlapping closed bodies (their integrals summed)."""
    volume, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for body in bodies:
        properties = body.mass_properties  # at density 1: mass = volume
        v, c = float(properties["mass"]), np.asarray(properties["center_mass"], dtype=np.float64)
        inertia = np.asarray(properties["inertia"], dtype=np.float64)  # about c
        volume += v
        first += v * c
        # the second moment integral of x x^T about the origin, from the inertia about c
        covariance = 0.5 * np.trace(inertia) * np.eye(3) - inertia
        second += covariance + v * np.outer(c, c)
    return _from_moments(volume, first, second, "surface")


def _from_moments(volume: float, first: np.ndarray, second: np.ndarray, method: str) -> MassProperties:
    """Mass properties from the volume, the first moment (3,) and the second moment integral of x x^T (3, 3)."""
    if volume <= 0:
        return MassProperties(volume, np.zeros(3), np.zeros((3, 3)), method)
    centre = first / volume
    about_centre = second - volume * np.outer(centre, centre)
    inertia = np.trace(about_centre) * np.eye(3) - about_centre
    return MassProperties(volume, centre, 0.5 * (inertia + inertia.T), method)


def _inside_body(points: np.ndarray, body, convex: bool) -> np.ndarray:
    """Which points lie inside one closed body."""
    from ..surface.bodies import winding_numbers

    if convex:
        normals = np.asarray(body.face_normals, dtype=np.float64)
        offsets = (normals * np.asarray(body.triangles[:, 0])).sum(-1)
        return (points @ normals.T - offsets <= 0).all(axis=1)
    return winding_numbers(points, np.asarray(body.triangles)) > 0.5


def _union_on_grid(bodies) -> MassProperties:
    """Volume, centre and inertia of the union of overlapping bodies, on a grid of cell centres."""
    from .collision import is_convex_body

    corners = np.concatenate([b.vertices for b in bodies])
    low, high = corners.min(axis=0), corners.max(axis=0)
    cell = float((high - low).max()) / UNION_MASS_GRID_CELLS
    counts = np.maximum(np.ceil((high - low) / cell).astype(int), 1)
    axes = [low[k] + cell * (np.arange(counts[k]) + 0.5) for k in range(3)]
    convex = [is_convex_body(b) for b in bodies]
    volume, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    plane = np.stack(np.meshgrid(axes[1], axes[2], indexing="ij"), axis=-1).reshape(-1, 2)
    for x in axes[0]:  # one slab of cells at a time: bounded memory
        points = np.column_stack([np.full(len(plane), x), plane])
        inside = np.zeros(len(points), dtype=bool)
        for body, is_convex in zip(bodies, convex):
            box = (points >= body.vertices.min(axis=0)).all(axis=1) & (points <= body.vertices.max(axis=0)).all(axis=1)
            candidates = np.flatnonzero(box & ~inside)
            for start in range(0, len(candidates), _POINT_CHUNK):
                which = candidates[start : start + _POINT_CHUNK]
                inside[which] = _inside_body(points[which], body, is_convex)
        chosen = points[inside]
        volume += len(chosen)
        first += chosen.sum(axis=0)
        second += chosen.T @ chosen
    element = cell**3
    # each cell's own second moment about its centre (a cube's: h^2 / 12 on the diagonal)
    second = second * element + volume * element * cell**2 / 12 * np.eye(3)
    return _from_moments(volume * element, first * element, second, "grid")
