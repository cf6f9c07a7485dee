"""The preload: the finger forces every row is squeezed with, by one rule.

The forces inside the friction cones with the least residual |G f| for a
largest finger force of ``--grip`` newtons (G the grasp matrix of the
normalised contacts, ``exact.grasp_matrix``, so the residual is a force):

- a force-closure row: its proof's internal forces (``G f = 0`` to the
  solver's precision, strictly inside the cones), from the run's ``forces``
  column or, when the run has none, from the exact stage (``exact.decide``);
- any other row: the least-residual forces, found by four small second-order
  cone programs (Clarabel): for each finger j, minimise |G f| over forces in
  the cones with every normal force at most 1 and finger j's equal to 1 (so
  the largest normal force is 1); the best of the four.

The forces are then scaled so that the largest finger force |f_i| is the
grip. A row whose residual exceeds ``SIM_PRELOAD_RESIDUAL`` of the grip has
no equilibrium preload: squeezed along such forces the object flies off by
its own preload, which says nothing about the grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exact.grasp_matrix import contact_frames, grasp_matrices, normalized_positions

__all__ = ["Preload", "least_residual_forces", "preload_of", "proof_forces"]


@dataclass(frozen=True)
class Preload:
    """A row's preload.

    local : (12,) float
        Forces in the contacts' frames (normal, u, v per contact,
        ``exact.grasp_matrix.contact_frames``), newtons.
    world : (4, 3) float
        The same forces on the object, in the mesh's frame, newtons.
    residual : float
        |G f| over the largest finger force (0 for a proof's forces).
    """

    local: np.ndarray
    world: np.ndarray
    residual: float


def _grasp_matrix(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(6, 12) G of one grasp's normalised contacts (points, normals (4, 3))."""
    return grasp_matrices(normalized_positions(points[None]), normals[None])[0]


def least_residual_forces(points, normals, mu: float) -> np.ndarray:
    """(12,) forces in the contacts' frames inside the cones, largest normal force 1, least |G f| (module docstring).

    Parameters
    ----------
    points, normals : (4, 3) float
    mu : float
    """
    import clarabel
    from scipy import sparse

    points, normals = np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64)
    g = _grasp_matrix(points, normals)
    # x = (f (12), s); minimise s subject to
    #   f_n,j = 1 (zero cone), f_n,i <= 1 (nonnegative), (s, G f) in SOC(7), (mu f_n,i, f_u,i, f_v,i) in SOC(3)
    best, best_value = np.zeros(12), np.inf
    for j in range(4):
        rows, b = [], []
        row = np.zeros(13)
        row[3 * j] = 1.0
        rows.append(row)
        b.append(1.0)
        for i in range(4):
            row = np.zeros(13)
            row[3 * i] = 1.0
            rows.append(row)
            b.append(1.0)
        epigraph = np.zeros((7, 13))
        epigraph[0, 12] = -1.0
        epigraph[1:, :12] = -g
        rows.extend(epigraph)
        b.extend([0.0] * 7)
        for i in range(4):
            cone = np.zeros((3, 13))
            cone[0, 3 * i] = -mu
            cone[1, 3 * i + 1] = -1.0
            cone[2, 3 * i + 2] = -1.0
            rows.extend(cone)
            b.extend([0.0] * 3)
        a = sparse.csc_matrix(np.array(rows))
        q = np.zeros(13)
        q[12] = 1.0
        cones = [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(4), clarabel.SecondOrderConeT(7)]
        cones += [clarabel.SecondOrderConeT(3)] * 4
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        solution = clarabel.DefaultSolver(sparse.csc_matrix((13, 13)), q, a, np.array(b), cones, settings).solve()
        forces = np.asarray(solution.x[:12])
        value = float(np.linalg.norm(g @ forces))
        if np.all(np.isfinite(forces)) and value < best_value:
            best, best_value = forces, value
    return best


def proof_forces(points, normals, mu: float) -> np.ndarray | None:
    """(12,) a force-closure proof's forces from the exact stage (``exact.decide``), or None when it proves none."""
    from ..codes import Verdict
    from ..exact import decide

    result = decide(np.asarray(points, dtype=np.float64)[None], np.asarray(normals, dtype=np.float64)[None], mu)
    if result.verdict[0] != Verdict.FORCE_CLOSURE:
        return None
    return np.asarray(result.forces[0], dtype=np.float64)


def preload_of(points, normals, mu: float, grip: float, forces=None) -> Preload:
    """The row's preload at ``grip`` newtons: its proof's ``forces`` (12,) when given, else the least-residual ones.

    Parameters
    ----------
    points, normals : (4, 3) float
        The row's contacts and inward normals (any units: G is normalised).
    mu : float
    grip : float
        The largest finger force, newtons.
    forces : (12,) float, optional
        Contact-frame forces of a proof (``forces`` column, ``proof_forces``).
    """
    points, normals = np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64)
    local = least_residual_forces(points, normals, mu) if forces is None else np.asarray(forces, dtype=np.float64)
    frames = contact_frames(normals)  # (4, 3 xyz, 3 axes)
    world = np.einsum("ixa,ia->ix", frames, local.reshape(4, 3))
    largest = float(np.linalg.norm(world, axis=1).max())
    if not largest > 0:
        return Preload(np.zeros(12), np.zeros((4, 3)), np.inf)
    residual = float(np.linalg.norm(_grasp_matrix(points, normals) @ local)) / largest
    factor = grip / largest
    return Preload(local * factor, world * factor, residual)
