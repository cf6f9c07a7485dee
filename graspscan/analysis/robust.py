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
import multiprocessing
import signal
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from ..codes import Verdict
from ..constants import MAX_MU, ROBUST_Z
from ..errors import InvalidInputError
from ..exact.each_mu import verdicts_each_mu
from ..validation import check_grasps

__all__ = [
    "ROBUST_COLUMNS",
    "CloudSurface",
    "MeshSurface",
    "RobustNoise",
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
    """Closest points on a mesh, with the inward normal the run's normal model (``"face"`` or ``"smooth"``) gives them."""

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
    """The tangent plane of the nearest cloud point, with that point's inward normal."""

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


def _draws(ids: np.ndarray, noise: RobustNoise) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One grasp's random numbers: steps (S, 4, 3), tilt angles (S, 4), tilt directions (S, 4, 3), friction factors (S,)."""
    rng = np.random.default_rng(np.random.SeedSequence([noise.seed, *(int(c) for c in ids)]))
    s = noise.samples
    z = rng.standard_normal((s, 29))  # per copy: 12 step, 4 angle, 12 direction, 1 friction numbers
    steps = z[:, :12].reshape(s, 4, 3) * noise.position
    angles = z[:, 12:16] * math.radians(noise.normal_deg)
    directions = z[:, 16:28].reshape(s, 4, 3)
    with np.errstate(over="ignore"):  # a factor past MAX_MU / mu is cut to it in perturbed_copies
        factors = np.exp(z[:, 28] * noise.friction)
    return steps, angles, directions, factors


def perturbed_copies(ids, points, normals, mu: float, surface, noise: RobustNoise):
    """The perturbed copies of G grasps: points, unit inward normals (G, S, 4, 3) and mu (G, S).

    ``ids`` (G, 4) are the grasps' contact ids (their random streams),
    ``points``, ``normals`` (G, 4, 3) their contacts.
    """
    ids = np.asarray(ids).reshape(-1, 4)
    grasps, s = len(ids), noise.samples
    draws = [_draws(row, noise) for row in ids]
    steps = np.stack([d[0] for d in draws])  # (G, S, 4, 3)
    angles = np.stack([d[1] for d in draws])[..., None]
    directions = np.stack([d[2] for d in draws])
    # a copy's friction stays within what the exact stage decides (mu <= MAX_MU):
    # a huge spread gives copies at MAX_MU (or 0, no friction at all), not inf
    mus = np.minimum(mu * np.stack([d[3] for d in draws]), MAX_MU)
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


def _robust_rows(ids, points, normals, mu, surface, noise) -> np.ndarray:
    """(G, 2) int64: copies proved force closure and copies undecided, of each grasp."""
    on, tilted, mus = perturbed_copies(ids, points, normals, mu, surface, noise)
    grasps, s = mus.shape
    p, n, _ = check_grasps(on.reshape(-1, 4, 3), tilted.reshape(-1, 4, 3))
    verdict = verdicts_each_mu(p, n, mus.reshape(-1)).reshape(grasps, s)
    return np.column_stack([(verdict == Verdict.FORCE_CLOSURE).sum(1), (verdict == Verdict.UNDECIDED).sum(1)])


_worker_args: tuple | None = None


def _init_worker(args: tuple) -> None:
    global _worker_args
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C and terminates the pool
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker_args = args


def _worker_rows(batch: tuple) -> np.ndarray:
    assert _worker_args is not None, "worker not initialised"
    return _robust_rows(*batch, *_worker_args)


def robust_columns(
    ids, points, normals, mu: float, surface, noise: RobustNoise, *, workers: int = 1, batch_size: int = 32,
    on_progress: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """``p_fc``, its Wilson interval and the undecided copies of G grasps, in ``workers`` processes.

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
    batches = [(ids[a:a + batch_size], p[a:a + batch_size], q[a:a + batch_size]) for a in range(0, len(p), batch_size)]
    args = (float(mu), surface, noise)
    parts, done = [], 0
    if workers == 1 or len(batches) <= 1:
        results = (_robust_rows(*batch, *args) for batch in batches)
        pool = None
    else:
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        pool = context.Pool(min(workers, len(batches)), initializer=_init_worker, initargs=(args,))
        results = pool.imap(_worker_rows, batches)
    try:
        for rows in results:
            parts.append(rows)
            done += len(rows)
            if on_progress:
                on_progress(done)
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    table = np.concatenate(parts) if parts else np.empty((0, 2), dtype=np.int64)
    closure, undecided = table[:, 0], table[:, 1]
    low, high = wilson_interval(closure, noise.samples)
    return {
        "p_fc": closure / noise.samples,
        "p_fc_lo": low,
        "p_fc_hi": high,
        "p_fc_undecided": undecided.astype(np.int32),
    }


def run_surface(metadata: dict, mesh=None):
    """The surface a run's contacts lie on: ``MeshSurface`` of its mesh or ``CloudSurface`` of its cloud.

    ``mesh`` (a mesh or cloud file) replaces the recorded object; either is
    scaled by the run's ``--scale`` (its contacts' units). A mesh's
    copies get the run's recorded normal model (``--normals face`` or
    ``smooth``; face for a run that records none); a cloud's normals are
    found as the run found them (its recorded normal source and
    neighbourhood size).

    Raises
    ------
    MeshError
        No object is given or recorded (contacts from a file), or the
        recorded one is not there.
    """
    from pathlib import Path

    from ..errors import MeshError, printable
    from ..surface.objects import is_cloud, load_object

    path = Path(mesh) if mesh is not None else (Path(metadata["mesh"]) if metadata.get("mesh") else None)
    if path is None:
        raise MeshError("--robust slides contacts on the object, and this run records none (its contacts came from a file): give --mesh PATH")
    if mesh is None and not path.exists():
        raise MeshError(f"the run's object {printable(str(path))} is not there: give --mesh PATH")
    recorded = metadata.get("normals") if metadata.get("object") == "cloud" and mesh is None else None
    mode = {"given": "given", "estimated": "estimate"}.get(recorded)
    neighbors = metadata.get("neighbors") if mode else None
    obj = load_object(path, mode, neighbors, metadata.get("scale"))
    if is_cloud(obj):
        return CloudSurface(obj.points, obj.normals)
    return MeshSurface(obj, "smooth" if metadata.get("normals") == "smooth" else "face")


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
    return number
