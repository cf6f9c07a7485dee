"""One row simulated: preload, squeeze, disturbances, verdict (``RowResult``), and the worker that does batches of them.

The statuses are checked in ``columns.STATUSES``'s order: fingertips that
would overlap, a contact off the collision shape (found by the driver,
``physics.distance``), no equilibrium preload (``preload``), then the
squeeze's (``squeeze``); a row with any of them has no verdict. A row that passes is disturbed and graded (``disturb``).
"""

from __future__ import annotations

import numpy as np

from .. import constants as c
from ..constants import tol_surface
from ..exact.grasp_matrix import contact_frames
from .columns import RowResult
from .disturb import grade
from .preload import preload_of
from .scene import Scene
from .squeeze import squeeze

__all__ = ["RowTask", "make_row_worker", "simulate_row"]

#: A row's task: (points (4, 3) mesh units, inward normals (4, 3), proof forces (12,) or None, off the collision shape).
RowTask = tuple


def _local(world: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(4, 3) world-frame forces -> (12,) in the contacts' frames."""
    return np.einsum("ixa,ix->ia", contact_frames(normals), world).reshape(12)


def fingertips_overlap(points: np.ndarray, normals: np.ndarray, radius: float) -> bool:
    """Whether two of the fingertip spheres tangent at the contacts (centres p - R n; (4, 3) metres) overlap.

    No hand puts two fingertips there; the simulation's fingertips pass through each other, so such a row
    would be simulated as a grasp no hand makes.
    """
    centres = points - radius * np.asarray(normals, dtype=np.float64)
    gaps = np.linalg.norm(centres[:, None] - centres[None], axis=-1)[np.triu_indices(4, 1)]
    return bool((gaps < 2 * radius * (1 - tol_surface.reach_touch)).any())


def simulate_row(scene: Scene, task: RowTask) -> RowResult:
    """Simulate one row (module docstring)."""
    points, normals, proof, off_shape = task
    settings = scene.settings
    result = RowResult()
    if fingertips_overlap(np.asarray(points, dtype=np.float64) * scene.object.scale, normals, settings.finger_radius):
        result.status = "fingertips overlap"
        return result
    if off_shape:
        result.status = "contact off the collision shape"
        return result
    preload = preload_of(points, normals, settings.mu, settings.grip, proof)
    result.residual = preload.residual
    result.preload = preload.local
    if not preload.residual <= c.SIM_PRELOAD_RESIDUAL:
        result.status = "no equilibrium preload"
        return result
    metres = np.asarray(points, dtype=np.float64) * scene.object.scale
    squeezed = squeeze(scene, metres, normals, preload.world, settings)
    result.penetration, result.force_err = squeezed.penetration, squeezed.force_err
    local = _local(squeezed.forces, normals).reshape(4, 3)
    result.forces = local.reshape(12)
    result.cone_slack = settings.mu * local[:, 0] - np.linalg.norm(local[:, 1:], axis=1)
    if squeezed.status:
        result.status = squeezed.status
        return result
    graded = grade(scene, squeezed, settings, metres)
    result.penetration = max(squeezed.penetration, graded.penetration)
    if settings.squeeze_checks and result.penetration > settings.penetration_limit:
        result.status = "penetration too deep"
        return result
    result.held, result.max_load = graded.held, graded.max_load
    result.shift, result.turn, result.worst = graded.shift, graded.turn, graded.worst
    return result


def make_row_worker(model, settings):
    """A worker's function (``analysis.batch_pool``): a batch of ``RowTask`` -> their ``RowResult``, on one scene."""
    scene = Scene(model, settings)
    return lambda batch: [simulate_row(scene, task) for task in batch]
