"""``reach_with_hand``: many grasps and one hand, on the worker pool, as the hand columns.

The library's entry point: contacts (K, 4, 3) in object units, a hand file,
optionally the object's mesh (for its collision shape) and the proofs'
forces (for ``hand_max_grip``). The hand model is built once here (so that a
bad hand file or a unit mismatch fails before any worker starts) and once in
each worker; each grasp is computed from itself alone (its starts seeded by
its contact ids), so the columns are the same for any number of workers.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..constants import HAND_BATCH, HAND_MAX_ITERATIONS, HAND_SEED, HAND_SIZE_RATIO, HAND_STARTS, tol_hand
from ..errors import HandError, InvalidInputError
from ..validation import check_grasps
from .handfile import HandFile, read_hand_file, unit_factor
from .model import build_hand_model
from .reach import STATUS_NAMES, HandReacher

__all__ = ["HAND_COLUMNS", "HandReach", "reach_with_hand"]

#: The columns ``graspscan hand`` adds, in order.
HAND_COLUMNS = (
    "hand_ok", "finger_of", "root_pos", "root_quat", "qpos", "hand_error", "hand_pad_angle", "hand_penetration",
    "hand_max_grip", "hand_starts", "hand_iters", "hand_status",
)


@dataclass(frozen=True)
class HandReach:
    """``reach_with_hand``'s answer: the columns by name ((K,) or (K, w) arrays) and what produced them."""

    columns: dict
    metadata: dict

    @property
    def statuses(self) -> dict:
        return self.metadata["statuses"]


class _HandWorker:
    """A worker's hand: the model built once, then ``HandReacher.reach`` of each grasp of a batch."""

    def __init__(self, hand: HandFile, pieces, scale: float, starts: int, max_iterations: int, seed: int):
        self.reacher = HandReacher(build_hand_model(hand, pieces, scale), starts=starts, max_iterations=max_iterations, seed=seed)

    def __call__(self, batch):
        ids, points, normals, forces = batch
        return [
            self.reacher.reach(ids[k], points[k], normals[k], None if forces is None else forces[k]) for k in range(len(ids))
        ]


def _columns(answers: list, joints: int) -> dict:
    count = len(answers)

    def stack(name, width, dtype):
        return np.array([getattr(a, name) for a in answers], dtype=dtype).reshape(count, width)

    return {
        "hand_ok": np.array([a.ok for a in answers], dtype=bool),
        "finger_of": stack("finger_of", 4, np.int8),
        "root_pos": stack("root_pos", 3, np.float64),
        "root_quat": stack("root_quat", 4, np.float64),
        "qpos": stack("qpos", joints, np.float64),
        "hand_error": np.array([a.error for a in answers], dtype=np.float64),
        "hand_pad_angle": np.array([a.pad_angle for a in answers], dtype=np.float64),
        "hand_penetration": np.array([a.penetration for a in answers], dtype=np.float64),
        "hand_max_grip": np.array([a.max_grip for a in answers], dtype=np.float64),
        "hand_starts": np.array([a.starts for a in answers], dtype=np.int32),
        "hand_iters": np.array([a.iterations for a in answers], dtype=np.int32),
        "hand_status": np.array([a.status for a in answers], dtype=np.int8),
    }


def _check_size(hand: HandFile, span: float, object_size: float, object_unit: str) -> None:
    """Refuse a hand more than ``HAND_SIZE_RATIO`` times the object, or less than its inverse: a unit mismatch."""
    if not object_size > 0:
        return
    ratio = span / object_size
    if ratio > HAND_SIZE_RATIO or ratio < 1.0 / HAND_SIZE_RATIO:
        size = f"{ratio:.3g} times" if ratio > 1 else f"1/{1 / ratio:.3g} of"
        raise HandError(
            f"the hand's span is {size} the object's size: are the model's unit (unit = {hand.unit!r} in "
            f"{hand.path.name}) and the object's (--object-unit {object_unit}) right?"
        )


def reach_with_hand(
    points,
    normals,
    hand: HandFile | str | os.PathLike,
    *,
    mesh=None,
    object_unit: str = "m",
    ids=None,
    forces=None,
    starts: int = HAND_STARTS,
    max_iterations: int = HAND_MAX_ITERATIONS,
    seed: int = HAND_SEED,
    workers: int = 1,
    on_progress: Callable[[int], None] | None = None,
) -> HandReach:
    """Which finger goes to which contact, the hand's pose there, and whether it holds, for K grasps.

    Parameters
    ----------
    points, normals : (K, 4, 3) float
        Contacts (object units) and unit inward normals.
    hand : HandFile or path
        A hand file (``hand.handfile``).
    mesh : trimesh.Trimesh, optional
        The object: its collision shape is what the hand may not sink into
        (none: no object collisions are checked).
    object_unit : str
        The object's length unit (m, cm, mm, in).
    ids : (K, 4) int, optional
        The grasps' contact ids, which seed their starts [default: row numbers].
    forces : (K, 12) float, optional
        Each grasp's proof (contact-frame forces, normal first): for
        ``hand_max_grip`` (NaN without).
    starts, max_iterations, seed
        Root starts per assignment, steps per start, the starts' seed.
    workers : int
        Worker processes.
    on_progress : callable, optional
        ``on_progress(done)`` after each batch.

    Returns
    -------
    HandReach
        ``HAND_COLUMNS`` and the metadata (the hand, its joints, tolerances, statuses).

    Raises
    ------
    HandError
        A bad hand file, or a hand far out of scale with the object.
    MissingExtraError
        MuJoCo is not installed.
    """
    _, n, _ = check_grasps(points, normals)  # its positions are rescaled by a power of two: the hand needs the given ones
    p = np.asarray(points, dtype=np.float64).reshape(n.shape)
    if not (isinstance(starts, int) and starts >= 1):
        raise InvalidInputError(f"--starts must be a whole number >= 1, got {starts}")
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise InvalidInputError(f"max_iterations must be a whole number >= 1, got {max_iterations}")
    if workers < 1:
        raise InvalidInputError(f"workers must be >= 1, got {workers}")
    hand = hand if isinstance(hand, HandFile) else read_hand_file(hand)
    scale = unit_factor(object_unit, "--object-unit") / hand.metres
    pieces, source = _collision_shape(mesh)
    hand_model = build_hand_model(hand, pieces, scale)
    reacher = HandReacher(hand_model, starts=starts, max_iterations=max_iterations, seed=seed)
    from .object import object_size

    _check_size(hand, reacher.bounds.span, object_size(mesh, p) * scale, object_unit)
    count = len(p)
    ids = np.arange(count * 4, dtype=np.int64).reshape(count, 4) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1, 4)
    forces = None if forces is None else np.asarray(forces, dtype=np.float64).reshape(-1, 12)
    batches = [
        (ids[a:a + HAND_BATCH], p[a:a + HAND_BATCH], n[a:a + HAND_BATCH], None if forces is None else forces[a:a + HAND_BATCH])
        for a in range(0, count, HAND_BATCH)
    ]
    from ..analysis.pool import BatchPool

    answers, done = [], 0
    arguments = (hand, pieces, scale, starts, max_iterations, seed)
    with BatchPool(_HandWorker, arguments, workers=max(1, min(workers, len(batches)))) as pool:
        for rows in pool.rate(batches):
            answers.extend(rows)
            done += len(rows)
            if on_progress:
                on_progress(done)
    structure = hand_model.structure
    columns = _columns(answers, len(structure.joint_names))
    statuses = {name: int(np.count_nonzero(columns["hand_status"] == code)) for code, name in STATUS_NAMES.items()}
    metadata = _metadata(hand, hand_model, reacher, object_unit, scale, source, len(pieces), starts, max_iterations, seed)
    metadata["statuses"] = statuses
    return HandReach(columns, metadata)


def _collision_shape(mesh) -> tuple[list, str]:
    """The object's convex pieces and their source (none without a mesh)."""
    if mesh is None:
        return [], "none (no mesh: object collisions not checked)"
    from .object import object_geoms_adapter

    return object_geoms_adapter(mesh)


def _metadata(hand: HandFile, hand_model, reacher, object_unit, scale, source, pieces, starts, max_iterations, seed) -> dict:
    from ..io.files import sha256_of_file

    structure = hand_model.structure
    return {
        "file": str(hand.path),
        "sha256": sha256_of_file(hand.path),
        "model": str(hand.model),
        "model_source": hand.source,
        "unit": hand.unit,
        "object_unit": object_unit,
        "scale": scale,
        "root": hand.root,
        "fingers": [finger.name for finger in hand.fingers],
        "finger_radii": [float(r) for r in structure.radii / scale],
        "thumb": hand.fingers[hand.thumb].name,
        "joints": list(structure.joint_names),
        "reach_lengths": [float(x) for x in reacher.bounds.lengths / scale],
        "span": reacher.bounds.span / scale,
        "collision_shape": {"source": source, "pieces": pieces},
        "starts": starts,
        "max_iterations": max_iterations,
        "seed": seed,
        "tolerances": {
            "centre_of_radius": tol_hand.centre,
            "pad_angle_deg": tol_hand.pad_angle_deg,
            "penetration_m": tol_hand.penetration_m,
            "pregrasp_m": tol_hand.pregrasp_m,
        },
        "status_names": {str(code): name for code, name in STATUS_NAMES.items()},
        "units": "root_pos, hand_error, hand_penetration in object units; root_quat (w, x, y, z); qpos radians "
                 "(model units for slides); hand_pad_angle degrees; hand_max_grip the model's force unit",
    }

