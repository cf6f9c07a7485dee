"""``reach_with_hand``: many grasps and one hand on the worker pool, and the hand columns they give.

The hand model is built once in the driver (``prepare_hand``: a bad hand file
or a hand out of scale with the object fails before any worker starts) and
once in each worker (``HandWorker``); each grasp is computed from itself
alone (its starts seeded by its contact ids), so the columns are the same
for any number of workers. ``graspscan hand`` (``files.run_hand``) streams a
run's rows through the same worker; ``reach_with_hand`` is the library's
entry point for contacts in memory.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from ..constants import HAND_BATCH, HAND_MAX_ITERATIONS, HAND_SEED, HAND_SIZE_RATIO, HAND_STARTS, LENGTH_UNITS_M, tol_hand
from ..errors import HandError, InvalidInputError
from ..validation import check_grasps
from .handfile import HandFile, read_hand_file
from .model import build_hand_model
from .reach import STATUS_NAMES, HandReacher

__all__ = ["HAND_COLUMNS", "HandReach", "HandWorker", "hand_arrays", "hand_metadata", "prepare_hand", "reach_with_hand"]

#: The columns ``graspscan hand`` adds and their Arrow types (``qpos``'s list size is the hand's joint count).
HAND_COLUMNS = {
    "hand_ok": pa.bool_(),
    "finger_of": pa.list_(pa.int8(), 4),  # the finger (hand file order) at contact i, j, k, l
    "root_pos": pa.list_(pa.float64(), 3),  # the root body's position, object frame and units
    "root_quat": pa.list_(pa.float64(), 4),  # its orientation (w, x, y, z)
    "qpos": pa.list_(pa.float64()),  # the hand's joints, in the order metadata hand.joints names
    "hand_error": pa.float64(),  # the largest fingertip centre miss, object units
    "hand_pad_angle": pa.float64(),  # the largest pad angle from its contact's normal, degrees
    "hand_penetration": pa.float64(),  # the deepest overlap, grasp and pre-grasp pose, object units
    "hand_max_grip": pa.float64(),  # the largest scale of the row's proof the actuators bear
    "hand_starts": pa.int32(),  # inverse-kinematics runs made
    "hand_iters": pa.int32(),  # their steps in all
    "hand_status": pa.string(),  # reached, beyond reach, fingertip inside the object, no solution found
}


def columns_of(joints: int) -> dict:
    """``HAND_COLUMNS`` with ``qpos`` a list of the hand's ``joints``."""
    return {**HAND_COLUMNS, "qpos": pa.list_(pa.float64(), joints)}


def _fixed(values: np.ndarray, size: int, kind) -> pa.Array:
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(values).reshape(-1), type=kind), size)


def hand_arrays(answers: list, joints: int) -> dict[str, pa.Array]:
    """The hand columns of some rows' answers (``reach.GraspReach``), as Arrow arrays."""
    count = len(answers)

    def stack(name, width, dtype):
        return np.array([getattr(a, name) for a in answers], dtype=dtype).reshape(count, width)

    def scalars(name, kind):
        return pa.array([getattr(a, name) for a in answers], type=kind)

    return {
        "hand_ok": pa.array([a.ok for a in answers], type=pa.bool_()),
        "finger_of": _fixed(stack("finger_of", 4, np.int8), 4, pa.int8()),
        "root_pos": _fixed(stack("root_pos", 3, np.float64), 3, pa.float64()),
        "root_quat": _fixed(stack("root_quat", 4, np.float64), 4, pa.float64()),
        "qpos": _fixed(stack("qpos", joints, np.float64), joints, pa.float64()),
        "hand_error": scalars("error", pa.float64()),
        "hand_pad_angle": scalars("pad_angle", pa.float64()),
        "hand_penetration": scalars("penetration", pa.float64()),
        "hand_max_grip": scalars("max_grip", pa.float64()),
        "hand_starts": scalars("starts", pa.int32()),
        "hand_iters": scalars("iterations", pa.int32()),
        "hand_status": pa.array([STATUS_NAMES[a.status] for a in answers], type=pa.string()),
    }


@dataclass(frozen=True)
class HandSetup:
    """What every worker builds its hand from (pickled to each once)."""

    hand: HandFile
    pieces: list
    scale: float
    starts: int
    max_iterations: int
    seed: int


class HandWorker:
    """A worker's hand: the model built once, then ``HandReacher.reach`` of each grasp of a batch.

    A batch is a list of (ids (4,), points (4, 3), normals (4, 3), proof (12,) or None).
    """

    def __init__(self, setup: HandSetup):
        model = build_hand_model(setup.hand, setup.pieces, setup.scale)
        self.reacher = HandReacher(model, starts=setup.starts, max_iterations=setup.max_iterations, seed=setup.seed)

    def __call__(self, batch: list) -> list:
        return [self.reacher.reach(ids, points, normals, proof) for ids, points, normals, proof in batch]


def _check_size(hand: HandFile, span: float, object_size: float, units: str) -> None:
    """Refuse a hand more than ``HAND_SIZE_RATIO`` times the object, or less than its inverse: a unit mismatch."""
    if not object_size > 0:
        return
    ratio = span / object_size
    if ratio > HAND_SIZE_RATIO or ratio < 1.0 / HAND_SIZE_RATIO:
        size = f"{ratio:.3g} times" if ratio > 1 else f"1/{1 / ratio:.3g} of"
        raise HandError(
            f"the hand's span is {size} the object's size: are the model's unit (unit = {hand.unit!r} in "
            f"{hand.path.name}) and the mesh's (--units {units}) right?"
        )


def prepare_hand(hand, hand_object, units: str, points, *, starts: int, max_iterations: int, seed: int):
    """The hand checked against the object and the setup of its workers, in the driver.

    Parameters
    ----------
    hand : HandFile or path
    hand_object : object.HandObject or None
    units : str
        The object's length unit.
    points : (K, 4, 3) float
        The contacts, object units (the object's size when there is no mesh).

    Returns
    -------
    setup : HandSetup
    reacher : HandReacher
        The driver's own (its bounds and structure, for the metadata).

    Raises
    ------
    HandError, InvalidInputError
    """
    from .object import object_size

    if not (isinstance(starts, int) and starts >= 1):
        raise InvalidInputError(f"--starts must be a whole number >= 1, got {starts}")
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise InvalidInputError(f"max_iterations must be a whole number >= 1, got {max_iterations}")
    if units not in LENGTH_UNITS_M:
        raise InvalidInputError(f"--units must be one of {', '.join(LENGTH_UNITS_M)}, got {units!r}")
    hand = hand if isinstance(hand, HandFile) else read_hand_file(hand)
    scale = LENGTH_UNITS_M[units] / hand.metres
    pieces = [] if hand_object is None else hand_object.pieces
    setup = HandSetup(hand, pieces, scale, starts, max_iterations, seed)
    reacher = HandReacher(build_hand_model(hand, pieces, scale), starts=starts, max_iterations=max_iterations, seed=seed)
    _check_size(hand, reacher.bounds.span, object_size(hand_object, points) * scale, units)
    return setup, reacher


def hand_metadata(setup: HandSetup, reacher, units: str, hand_object) -> dict:
    """The output's ``hand`` entry, less what only the end knows (the statuses)."""
    from ..io.files import file_sha256

    hand, structure, scale = setup.hand, reacher.structure, setup.scale
    return {
        "file": str(hand.path),
        "sha256": file_sha256(hand.path, HandError, "hand file"),
        "model": str(hand.model),
        "model_source": hand.source,
        "unit": hand.unit,
        "units": units,
        "scale": scale,
        "root": hand.root,
        "fingers": [finger.name for finger in hand.fingers],
        "finger_radii": [float(r) for r in structure.radii / scale],
        "thumb": hand.fingers[hand.thumb].name,
        "joints": list(structure.joint_names),
        "reach_lengths": [float(x) for x in reacher.bounds.lengths / scale],
        "span": reacher.bounds.span / scale,
        "collision": None if hand_object is None else hand_object.collision,
        "starts": setup.starts,
        "max_iterations": setup.max_iterations,
        "seed": setup.seed,
        "tolerances": {
            "centre_of_radius": tol_hand.centre,
            "pad_angle_deg": tol_hand.pad_angle_deg,
            "penetration_m": tol_hand.penetration_m,
            "pregrasp_m": tol_hand.pregrasp_m,
        },
    }


@dataclass(frozen=True)
class HandReach:
    """``reach_with_hand``'s answer: the columns by name (numpy arrays, (K,) or (K, w)) and their metadata."""

    columns: dict
    metadata: dict


def reach_with_hand(
    points,
    normals,
    hand: HandFile | str | os.PathLike,
    *,
    mesh=None,
    units: str = "m",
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
        The object, closed: its collision shape is what the hand may not
        sink into (none: only the hand's own geoms are checked).
    units : str
        The object's length unit (m, cm, mm).
    ids : (K, 4) int, optional
        The grasps' contact ids, which seed their starts [default: 0..4K-1].
    forces : (K, 12) float, optional
        Each grasp's proof (contact-frame forces, normal first; NaN rows for
        none): for ``hand_max_grip`` (NaN without).
    starts, max_iterations, seed
        Root starts per assignment, steps per start, the starts' seed.
    workers : int
        Worker processes.
    on_progress : callable, optional
        ``on_progress(done)`` after each batch.

    Returns
    -------
    HandReach
        ``HAND_COLUMNS`` (numpy) and their metadata (the hand, its joints, the tolerances, the statuses).

    Raises
    ------
    HandError
        A bad hand file, or a hand far out of scale with the object.
    MeshError
        The mesh is not closed.
    MissingExtraError
        MuJoCo is not installed.
    """
    from ..analysis.batch_pool import BatchPool
    from .object import mesh_object

    _, n, _ = check_grasps(points, normals)  # its positions are rescaled by a power of two: the hand needs the given ones
    p = np.asarray(points, dtype=np.float64).reshape(n.shape)
    if workers < 1:
        raise InvalidInputError(f"workers must be >= 1, got {workers}")
    hand_object = None if mesh is None else mesh_object(mesh)
    setup, reacher = prepare_hand(hand, hand_object, units, p, starts=starts, max_iterations=max_iterations, seed=seed)
    count = len(p)
    ids = np.arange(count * 4, dtype=np.int64).reshape(count, 4) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1, 4)
    proofs = [None] * count if forces is None else [None if np.isnan(f).any() else f for f in np.asarray(forces, dtype=np.float64).reshape(-1, 12)]
    tasks = [(ids[k], p[k], n[k], proofs[k]) for k in range(count)]
    batches = [tasks[a:a + HAND_BATCH] for a in range(0, count, HAND_BATCH)]
    answers, done = [], 0
    with BatchPool(HandWorker, (setup,), workers=max(1, min(workers, len(batches)))) as pool:
        for rows in pool.rate(batches):
            answers.extend(rows)
            done += len(rows)
            if on_progress:
                on_progress(done)
    joints = len(reacher.structure.joint_names)
    arrays = hand_arrays(answers, joints)
    columns = {name: _as_numpy(array) for name, array in arrays.items()}
    metadata = hand_metadata(setup, reacher, units, hand_object)
    metadata["statuses"] = {name: int(np.count_nonzero(columns["hand_status"] == name)) for name in STATUS_NAMES.values()}
    return HandReach(columns, metadata)


def _as_numpy(array: pa.Array) -> np.ndarray:
    if pa.types.is_fixed_size_list(array.type):
        return array.flatten().to_numpy(zero_copy_only=False).reshape(len(array), array.type.list_size)
    return array.to_numpy(zero_copy_only=False)
