"""Robust force closure: the share of perturbed copies of a grasp that are force closure, ``p_fc``.

A perturbed copy moves each of the four contacts as a finger that lands a
little off would (the robustness labels of Dex-Net 2.0, Mahler et al. 2017):

1. position: an isotropic Gaussian step of standard deviation D, then back
   onto the object: on a mesh the closest surface point, with the normal the
   run's normal model gives it there (``surface.normals_at``: its face's
   inward normal for a face-normal run, so a contact near an edge sometimes
   lands on the other face; the interpolated normal at that point for a
   ``--normals smooth`` run); on a point cloud the perturbed point projected
   onto the tangent plane of its nearest cloud point (``scipy.spatial.cKDTree``), with that
   point's inward normal (``surface.cloud.normals``);
2. normal: tilted by a Gaussian angle of standard deviation DEG about a
   random axis perpendicular to it;
3. friction: mu times exp(F z), z standard normal (a lognormal factor).

Each copy is decided by the exact stage in verdict mode, each at its own mu
(``exact.each_mu.verdicts_each_mu``: the compiled kernel, then Clarabel for
what it leaves). ``p_fc = k / S`` for k copies proved force closure; a copy
neither proved nor refuted (``Verdict.UNDECIDED``) counts as not force
closure, and ``p_fc_undecided`` records how many there were. ``p_fc_lo``,
``p_fc_hi`` are the 95% Wilson score interval of k successes in S trials.

Reproducible: each grasp's random stream is ``SeedSequence([seed, i, j, k,
l])`` of its contact ids, so a grasp's copies (and its p_fc) are the same
whatever the order, the batches or the number of worker processes.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from ..codes import Verdict
from ..constants import (
    MAX_FRICTION_NOISE, MAX_LENGTH_SHARE_OF_SIZE, MAX_MU, MAX_NORMAL_NOISE_DEG, ROBUST_BLOCK_COPIES, ROBUST_TIMED_COPIES,
    ROBUST_Z,
)
from ..errors import InvalidInputError
from ..exact.each_mu import verdicts_each_mu
from ..validation import check_grasps
from ..workers import worker_pool

__all__ = [
    "ROBUST_COLUMNS",
    "CloudSurface",
    "CopyBlock",
    "MeshSurface",
    "RobustNoise",
    "block_count",
    "copy_blocks",
    "draw_copies",
    "estimate_seconds",
    "grasp_stream",
    "object_size",
    "perturbed_copies",
    "robust_columns",
    "wilson_interval",
]

#: The columns ``graspscan quality --robust`` adds, in order.
ROBUST_COLUMNS = ("p_fc", "p_fc_lo", "p_fc_hi", "p_fc_undecided")


@dataclass(frozen=True)
class RobustNoise:
    """The perturbation: ``samples`` copies; position std (object units), normal std (degrees), friction spread."""

    samples: int
    position: float
    normal_deg: float
    friction: float
    seed: int

    def __post_init__(self):
        if not (isinstance(self.samples, int) and self.samples >= 1):
            raise InvalidInputError(f"--robust must be a whole number of copies >= 1, got {self.samples}")
        for name, value in (("--position-noise", self.position), ("--normal-noise", self.normal_deg), ("--friction-noise", self.friction)):
            if not (math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be a finite number >= 0, got {value}")
        if self.normal_deg > MAX_NORMAL_NOISE_DEG:
            raise InvalidInputError(f"--normal-noise must be at most {MAX_NORMAL_NOISE_DEG:g} degrees, got {self.normal_deg:g}")
        if self.friction > MAX_FRICTION_NOISE:
            raise InvalidInputError(f"--friction-noise must be at most {MAX_FRICTION_NOISE:.3g}, got {self.friction:g}")
        if not 0 <= self.seed < 2**63:
            raise InvalidInputError(f"--seed must be in 0..2**63 - 1, got {self.seed}")


def wilson_interval(successes, trials: int, z: float = ROBUST_Z) -> tuple[np.ndarray, np.ndarray]:
    """The Wilson score interval of ``successes`` in ``trials`` (95% with the default z), each end in [0, 1]."""
    k = np.asarray(successes, dtype=np.float64)
    p, z2 = k / trials, z * z
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = z / (1 + z2 / trials) * np.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials))
    low = np.where(k == 0, 0.0, np.clip(centre - half, 0.0, 1.0))  # exact ends: no rounding past 0 or 1
    high = np.where(k == trials, 1.0, np.clip(centre + half, 0.0, 1.0))
    return low, high


def object_size(points: np.ndarray) -> float:
    """The largest distance between two of ``points`` (a mesh's vertices, a cloud's points): over their hull's."""
    points = np.asarray(points, dtype=np.float64)
    try:
        points = points[ConvexHull(points).vertices]
    except (QhullError, ValueError):  # flat or too few: every point
        pass
    best = 0.0
    for start in range(0, len(points), 1024):  # bounded memory for a large hull
        block = points[start:start + 1024]
        best = max(best, float(np.sqrt(((block[:, None, :] - points[None, :, :]) ** 2).sum(-1)).max()))
    return best


class MeshSurface:
    """Closest points on a mesh, with the inward normal the run's normal model (``"face"`` or ``"smooth"``) gives them
    (``sha256``: its file's, when read from one)."""

    sha256: str | None = None

    def __init__(self, mesh, normals: str = "face"):
        from ..surface.normals_at import MeshNormals

        self.triangles = np.asarray(mesh.triangles, dtype=np.float64)
        self.normals = MeshNormals(mesh, normals)
        self.normal_model = normals
        self.centroids = self.triangles.mean(axis=1)
        self.radii = np.sqrt(((self.triangles - self.centroids[:, None, :]) ** 2).sum(-1)).max(axis=1)
        self.tree = cKDTree(self.centroids)
        self.size = object_size(np.asarray(mesh.vertices))

    def project(self, centres: np.ndarray, moved: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points of ``moved`` (C, S, 3), copies of ``centres`` (C, 3), and the inward normals there.

        Exact (``surface.closest``): a copy's closest surface point is within
        twice its step of its contact, so only faces that near the contact
        are candidates.
        """
        from ..compiled.loader import compiled_kernels  # surface.closest's kernel

        moved = np.ascontiguousarray(moved, dtype=np.float64)
        centres = np.ascontiguousarray(centres, dtype=np.float64)
        reach = 2 * np.sqrt(((moved - centres[:, None, :]) ** 2).sum(-1)).max(axis=1) * (1 + 1e-9) + 1e-12
        near = self.tree.query_ball_point(centres, reach + self.radii.max())
        starts = np.concatenate([[0], np.cumsum([len(faces) for faces in near])]).astype(np.int64)
        candidates = np.fromiter((f for faces in near for f in faces), dtype=np.int64, count=int(starts[-1]))
        on, faces = np.empty_like(moved), np.empty(moved.shape[:2], dtype=np.int64)
        compiled_kernels().closest_on_mesh(self.triangles, self.centroids, self.radii, centres, moved, starts, candidates, on, faces)
        return on, self.normals.at(faces, on).reshape(moved.shape)


class CloudSurface:
    """The tangent plane of the nearest cloud point, with that point's inward normal (``sha256``: its file's)."""

    sha256: str | None = None

    normal_model = "cloud"

    def __init__(self, points: np.ndarray, normals: np.ndarray):
        self.points = np.asarray(points, dtype=np.float64)
        self.normals = np.asarray(normals, dtype=np.float64)
        self.tree = cKDTree(self.points)
        self.size = object_size(self.points)

    def project(self, centres: np.ndarray, moved: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, nearest = self.tree.query(moved.reshape(-1, 3))
        base, normal = self.points[nearest], self.normals[nearest]
        flat = moved.reshape(-1, 3)
        on = flat - ((flat - base) * normal).sum(-1, keepdims=True) * normal
        return on.reshape(moved.shape), normal.reshape(moved.shape)


def grasp_stream(ids, noise: RobustNoise) -> np.random.Generator:
    """A grasp's own random stream, ``SeedSequence([seed, i, j, k, l])``: its copies whatever the batches or workers."""
    return np.random.default_rng(np.random.SeedSequence([noise.seed, *(int(c) for c in ids)]))


def draw_copies(stream: np.random.Generator, count: int, noise: RobustNoise) -> tuple[np.ndarray, ...]:
    """The random numbers of a grasp's next ``count`` copies, drawn from its ``stream`` (``grasp_stream``).

    29 standard normals a copy, in order (12 step, 4 angle, 12 direction, 1
    friction): the stream drawn in blocks gives the numbers it gives drawn
    at once, so a grasp's copies do not depend on the block size.

    Returns
    -------
    steps : (count, 4, 3) float64
        Position steps (object units).
    angles : (count, 4) float64
        Normal tilts (radians).
    directions : (count, 4, 3) float64
        Tilt directions (not yet perpendicular to the normals).
    factors : (count,) float64
        Friction factors exp(F z).
    """
    z = stream.standard_normal((count, 29))
    steps = z[:, :12].reshape(count, 4, 3) * noise.position
    angles = z[:, 12:16] * math.radians(noise.normal_deg)
    directions = z[:, 16:28].reshape(count, 4, 3)
    with np.errstate(over="ignore"):  # a factor past MAX_MU / mu is cut to it in perturbed_copies
        factors = np.exp(z[:, 28] * noise.friction)
    return steps, angles, directions, factors


def perturbed_copies(ids, points, normals, mu: float, surface, noise: RobustNoise, draws=None):
    """Perturbed copies of G grasps: points, unit inward normals (G, C, 4, 3) and mu (G, C).

    ``ids`` (G, 4) are the grasps' contact ids (their random streams),
    ``points``, ``normals`` (G, 4, 3) their contacts. ``draws`` are the C
    copies' random numbers of each grasp, ``draw_copies``' four arrays
    stacked over the grasps ((G, C, ...) each); by default all S copies,
    from each grasp's stream. This is the one place a copy is made from its
    random numbers.
    """
    ids = np.asarray(ids).reshape(-1, 4)
    grasps = len(ids)
    if draws is None:
        made = [draw_copies(grasp_stream(row, noise), noise.samples, noise) for row in ids]
        draws = tuple(np.stack([d[part] for d in made]) for part in range(4))
    steps, angles, directions, factors = draws
    s = steps.shape[1]
    angles = angles[..., None]
    # a copy's friction stays within what the exact stage decides (mu <= MAX_MU):
    # a huge spread gives copies at MAX_MU (or 0, no friction at all), not inf
    mus = np.minimum(mu * factors, MAX_MU)
    centres = np.asarray(points, dtype=np.float64).reshape(grasps * 4, 3)
    moved = (np.asarray(points, dtype=np.float64)[:, None] + steps).transpose(0, 2, 1, 3).reshape(grasps * 4, s, 3)
    if noise.position > 0:
        on, inward = surface.project(centres, moved)
        on = on.reshape(grasps, 4, s, 3).transpose(0, 2, 1, 3)
        inward = inward.reshape(grasps, 4, s, 3).transpose(0, 2, 1, 3)
    else:  # no step: the contacts as they are
        on = np.broadcast_to(np.asarray(points, dtype=np.float64)[:, None], steps.shape).copy()
        inward = np.broadcast_to(np.asarray(normals, dtype=np.float64)[:, None], steps.shape).copy()
    inward = inward / np.linalg.norm(inward, axis=-1, keepdims=True)
    across = directions - (directions * inward).sum(-1, keepdims=True) * inward  # a direction perpendicular to n
    length = np.linalg.norm(across, axis=-1, keepdims=True)
    across = np.where(length > 0, across / np.where(length > 0, length, 1.0), 0.0)
    tilted = np.cos(angles) * inward + np.sin(angles) * across
    return on, tilted, mus


@dataclass(frozen=True)
class CopyBlock:
    """At most ``ROBUST_BLOCK_COPIES`` copies to decide at once: C copies of each of G grasps.

    ``rows`` (G,) are the grasps' places in the request; ``ids``,
    ``points``, ``normals`` theirs; ``draws`` the copies' random numbers
    (``perturbed_copies``). Either whole grasps (C = S, several to a block
    when S is small) or C consecutive copies of one grasp.
    """

    rows: np.ndarray
    ids: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    draws: tuple[np.ndarray, ...]

    @property
    def copies(self) -> int:
        return int(self.draws[0].shape[0] * self.draws[0].shape[1])


def copy_blocks(ids, points, normals, noise: RobustNoise, block: int = ROBUST_BLOCK_COPIES) -> Iterator[CopyBlock]:
    """Every grasp's S copies, in blocks of at most ``block`` copies, drawn as they are needed (bounded memory).

    Parameters
    ----------
    ids : (G, 4) int
    points, normals : (G, 4, 3) float
    noise : RobustNoise
    block : int
        Copies a block holds at most (a block of one grasp's S copies when
        S is larger; the last of its blocks may be smaller).
    """
    s = noise.samples
    if s <= block:
        per = block // s
        for start in range(0, len(ids), per):
            rows = np.arange(start, min(start + per, len(ids)))
            made = [draw_copies(grasp_stream(ids[r], noise), s, noise) for r in rows]
            draws = tuple(np.stack([d[part] for d in made]) for part in range(4))
            yield CopyBlock(rows, ids[rows], points[rows], normals[rows], draws)
        return
    for row in range(len(ids)):
        stream = grasp_stream(ids[row], noise)
        for done in range(0, s, block):
            draws = tuple(part[None] for part in draw_copies(stream, min(block, s - done), noise))
            yield CopyBlock(np.array([row]), ids[row:row + 1], points[row:row + 1], normals[row:row + 1], draws)


def _block_counts(block: CopyBlock, mu: float, surface, noise: RobustNoise) -> np.ndarray:
    """(G, 2) int64: the block's copies proved force closure and undecided, of each of its grasps."""
    on, tilted, mus = perturbed_copies(block.ids, block.points, block.normals, mu, surface, noise, block.draws)
    grasps, s = mus.shape
    p, n, _ = check_grasps(on.reshape(-1, 4, 3), tilted.reshape(-1, 4, 3))
    verdict = verdicts_each_mu(p, n, mus.reshape(-1)).reshape(grasps, s)
    return np.column_stack([(verdict == Verdict.FORCE_CLOSURE).sum(1), (verdict == Verdict.UNDECIDED).sum(1)])


_worker_args: tuple | None = None


def _init_worker(args: tuple) -> None:
    """Pool initializer: mu, the surface and the noise, once (the signals are ``workers.worker_pool``'s)."""
    global _worker_args
    _worker_args = args


def _worker_counts(block: CopyBlock) -> np.ndarray:
    assert _worker_args is not None, "worker not initialised"
    return _block_counts(block, *_worker_args)


def block_count(grasps: int, noise: RobustNoise, block: int = ROBUST_BLOCK_COPIES) -> int:
    """How many blocks ``copy_blocks`` makes of ``grasps`` grasps' copies."""
    if noise.samples > block:
        return grasps * -(-noise.samples // block)
    return -(-grasps // (block // noise.samples))


def estimate_seconds(ids, points, normals, mu: float, surface, noise: RobustNoise, workers: int) -> float:
    """Wall seconds for every copy of the G grasps on ``workers`` processes, from a short timed sample.

    ``ROBUST_TIMED_COPIES`` copies of the first grasp, drawn from a stream
    of their own (the grasps' streams are left as they are), are decided in
    this process once the kernels are loaded (one copy first).
    """
    count = min(ROBUST_TIMED_COPIES, noise.samples)
    copies = draw_copies(np.random.default_rng(noise.seed), count + 1, noise)

    def probe(part: slice) -> CopyBlock:
        return CopyBlock(np.zeros(1, dtype=np.int64), ids[:1], points[:1], normals[:1], tuple(d[None, part] for d in copies))

    _block_counts(probe(slice(0, 1)), mu, surface, noise)  # the compiled kernels loaded, not timed
    started = time.perf_counter()
    _block_counts(probe(slice(1, None)), mu, surface, noise)
    per_copy = (time.perf_counter() - started) / count
    return per_copy * len(ids) * noise.samples / max(1, min(workers, block_count(len(ids), noise)))


def robust_columns(
    ids, points, normals, mu: float, surface, noise: RobustNoise, *, workers: int = 1,
    block: int = ROBUST_BLOCK_COPIES, on_progress: Callable[[int], None] | None = None,
    on_estimate: Callable[[int, float], None] | None = None,
) -> dict[str, np.ndarray]:
    """``p_fc``, its Wilson interval and the undecided copies of G grasps, in ``workers`` processes.

    The copies are made and decided in blocks of at most ``block``
    (``copy_blocks``), at most two blocks a worker in flight: memory is
    bounded by a few blocks whatever S is.

    Parameters
    ----------
    ids : (G, 4) int
        The grasps' contact ids (their random streams).
    points, normals : (G, 4, 3) float
        Their contacts.
    mu : float
        The run's friction coefficient.
    surface : MeshSurface or CloudSurface
    noise : RobustNoise
        Position noise in object units.
    on_progress : callable, optional
        ``on_progress(done)``: the grasps whose copies are all decided, after each block.
    on_estimate : callable, optional
        ``on_estimate(copies, seconds)`` before the first block: G x S, and
        how long they take at this machine's rate (``estimate_seconds``).

    Returns
    -------
    dict of (G,) arrays keyed by ``ROBUST_COLUMNS``: float64 p_fc, p_fc_lo,
    p_fc_hi; int32 p_fc_undecided.
    """
    ids = np.asarray(ids, dtype=np.int64).reshape(-1, 4)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 4, 3)
    q = np.asarray(normals, dtype=np.float64).reshape(-1, 4, 3)
    if workers < 1:
        raise InvalidInputError(f"workers must be >= 1, got {workers}")
    args = (float(mu), surface, noise)
    if on_estimate and len(ids):
        on_estimate(len(ids) * noise.samples, estimate_seconds(ids, p, q, *args, workers))
    blocks = copy_blocks(ids, p, q, noise, block)
    tasks = block_count(len(ids), noise, block)
    table = np.zeros((len(ids), 2), dtype=np.int64)
    decided = np.zeros(len(ids), dtype=np.int64)
    done = 0
    pool = worker_pool(min(workers, tasks), _init_worker, (args,)) if workers > 1 and tasks > 1 else None
    try:
        if pool is None:
            results = ((b, _block_counts(b, *args)) for b in blocks)
        else:
            results = _in_order(pool, blocks, 2 * min(workers, tasks))
        for b, counts in results:
            table[b.rows] += counts
            decided[b.rows] += b.copies // len(b.rows)
            done += int(np.count_nonzero(decided[b.rows] == noise.samples))
            if on_progress:
                on_progress(done)
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    closure, undecided = table[:, 0], table[:, 1]
    low, high = wilson_interval(closure, noise.samples)
    return {
        "p_fc": closure / noise.samples,
        "p_fc_lo": low,
        "p_fc_hi": high,
        "p_fc_undecided": undecided.astype(np.int32),
    }


def _in_order(pool, blocks: Iterator[CopyBlock], in_flight: int) -> Iterator[tuple[CopyBlock, np.ndarray]]:
    """Each block and its counts from the pool, in order, drawing blocks only as results come back."""
    pending: deque = deque()
    for block in blocks:
        pending.append((block, pool.apply_async(_worker_counts, (block,))))
        if len(pending) >= in_flight:
            first, result = pending.popleft()
            yield first, result.get()
    while pending:
        first, result = pending.popleft()
        yield first, result.get()


def run_surface(metadata: dict, mesh=None, allow_changed_mesh: bool = False):
    """The surface a run's contacts lie on: ``MeshSurface`` of its mesh or ``CloudSurface`` of its cloud.

    ``mesh`` (a mesh or cloud file) replaces the recorded object; either is
    scaled by the run's ``--scale`` (its contacts' units). A mesh's
    copies get the run's recorded normal model (``--normals face`` or
    ``smooth``; face for a run that records none); a cloud's normals are
    found as the run found them (its recorded normal source and
    neighbourhood size). The surface's ``sha256`` is its file's.

    Raises
    ------
    MeshError
        No object is given or recorded (contacts from a file), or the
        recorded one is not there.
    MeshChangedError
        The file is not the run's object, and ``allow_changed_mesh`` is False
        (``surface.recorded.check_mesh_matches``).
    """
    import os
    from pathlib import Path

    from ..errors import MeshError, printable
    from ..surface.objects import is_cloud, load_object
    from ..surface.recorded import check_mesh_matches

    path = Path(mesh) if mesh is not None else (Path(metadata["mesh"]) if metadata.get("mesh") else None)
    if path is None:
        raise MeshError("--robust slides contacts on the object, and this run records none (its contacts came from a file): give --mesh PATH")
    if mesh is None and not os.path.exists(path):
        raise MeshError(f"the run's object {printable(str(path))} is not there: give --mesh PATH")
    sha256 = check_mesh_matches(metadata, path, allow_changed_mesh)
    recorded = metadata.get("normals") if metadata.get("object") == "cloud" and mesh is None else None
    mode = {"given": "given", "estimated": "estimate"}.get(recorded)
    neighbors = metadata.get("neighbors") if mode else None
    obj = load_object(path, mode, neighbors, metadata.get("scale"))
    if is_cloud(obj):
        surface = CloudSurface(obj.points, obj.normals)
    else:
        surface = MeshSurface(obj, "smooth" if metadata.get("normals") == "smooth" else "face")
    surface.sha256 = sha256
    return surface


def position_noise(value, size: float) -> float:
    """A ``--position-noise`` in object units: a number (mesh units), or ``"P%"`` of the object's size.

    Raises
    ------
    InvalidInputError
        Neither a number nor a percentage, or negative, or not finite.
    """
    text = str(value).strip()
    try:
        number = float(text[:-1]) * size / 100 if text.endswith("%") else float(text)
    except ValueError:
        raise InvalidInputError(f"--position-noise must be a number (mesh units) or P% of the object's size, got {value!r}") from None
    if not (math.isfinite(number) and number >= 0):
        raise InvalidInputError(f"--position-noise must be a finite number >= 0, got {value!r}")
    if number >= MAX_LENGTH_SHARE_OF_SIZE * size:  # bounded as a fingertip's radius is
        raise InvalidInputError(
            f"--position-noise {value} is {MAX_LENGTH_SHARE_OF_SIZE:g} of the object's size ({size:.6g}) or more: "
            "give it in the object's units, or as P% of its size"
        )
    return number
