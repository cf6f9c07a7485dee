"""The object's collision shape: convex pieces, one MuJoCo mesh geom each.

MuJoCo collides with the convex hull of each mesh geom, so a non-convex
object needs several. ``collision_shape`` makes them from the mesh's closed
bodies (``surface.topology.closed_shell_labels``):

- a body whose volume is at least ``CONVEX_VOLUME_SHARE`` of its hull's is
  convex: it collides as its own hull (a file that is a union of convex
  bodies, as collision meshes are shipped, is used as it is);
- any other body is decomposed by CoACD (Wei et al. 2022, ``coacd``), with
  its concavity threshold and seed.

A CoACD decomposition costs seconds to minutes, so it is cached: a file
named after the digest of its key (the mesh's sha256, the method, CoACD's
version, threshold and seed) in ``collision_cache_folder()``, written
atomically (``io.files``), read back only when its key matches. Commands
build the shape once, in the driver, before any worker starts, and hand the
pieces to the workers.

``method="hull"`` makes one hull of the whole mesh instead (what MuJoCo does
with a mesh given as one geom): for comparisons only.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..constants import COACD_SEED, COACD_THRESHOLD, COLLISION_MIN_PIECE_VOLUME, CONVEX_VOLUME_SHARE
from ..errors import InvalidInputError, MeshError, OutputError

__all__ = [
    "METHODS",
    "CollisionShape",
    "body_meshes",
    "collision_cache_folder",
    "collision_shape",
    "is_convex_body",
]

#: ``collision_shape``'s methods: each body's hull or CoACD where it is not convex, or one hull of all.
METHODS = ("auto", "hull")

#: The format of a cached decomposition; a file of another format is rebuilt.
_CACHE_FORMAT = 1

#: CoACD's options other than the threshold and the seed, fixed (and part of the cache key). Its manifold
#: preprocessing is off: the bodies are closed and consistently wound already (``surface.mesh``), and that
#: remeshing moves the surface (by 1% of the bundled star prism's size, every contact then off the shape).
_COACD_OPTIONS = {"preprocess_mode": "off", "max_convex_hull": -1, "resolution": 2000, "mcts_iterations": 150}


@dataclass(frozen=True)
class CollisionShape:
    """Convex pieces, in the mesh's units, that together are the object as MuJoCo collides with it.

    Attributes
    ----------
    vertices : tuple of (v_i, 3) float64
        Each piece's hull vertices.
    faces : tuple of (f_i, 3) int64
        Each piece's hull triangles, wound outward.
    method : str
        ``"bodies"`` (every body convex), ``"coacd"`` (some decomposed) or ``"hull"``.
    key : dict
        What made it: the mesh's sha256, the method and, when CoACD ran, its
        version, threshold and seed (the cache key, also written to a run's
        metadata).
    convex_bodies, decomposed_bodies : int
        Bodies used as they are, bodies decomposed.
    """

    vertices: tuple
    faces: tuple
    method: str
    key: dict = field(default_factory=dict)
    convex_bodies: int = 0
    decomposed_bodies: int = 0

    def __len__(self) -> int:
        return len(self.vertices)

    def scaled(self, scale: float) -> tuple[np.ndarray, ...]:
        """Each piece's vertices times ``scale`` (mesh units to metres)."""
        return tuple(np.asarray(v, dtype=np.float64) * scale for v in self.vertices)

    def describe(self) -> dict:
        """The shape as a run's metadata records it."""
        return {**self.key, "pieces": len(self), "convex_bodies": self.convex_bodies, "decomposed_bodies": self.decomposed_bodies}


def body_meshes(mesh) -> list:
    """The mesh's closed bodies as separate meshes (``trimesh.Trimesh``), in order of their first face.

    Raises
    ------
    MeshError
        A face belongs to no closed body: an open surface bounds no solid.
    """
    import trimesh

    from ..surface.topology import closed_shell_labels

    faces = np.asarray(mesh.faces, dtype=np.int64)
    labels = closed_shell_labels(faces)
    if (labels < 0).any():
        raise MeshError(
            f"the mesh is not closed ({int((labels < 0).sum()):,} faces on open surfaces): a simulated object needs "
            "closed bodies for its collision shape and its mass"
        )
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    bodies = []
    for body in range(int(labels.max()) + 1):
        used, local = np.unique(faces[labels == body], return_inverse=True)  # its own vertices only
        bodies.append(trimesh.Trimesh(vertices[used], local.reshape(-1, 3), process=False))
    return bodies


def _hull(points: np.ndarray):
    """The convex hull of ``points`` as an outward-wound ``trimesh.Trimesh``, or None when it is flat."""
    import trimesh
    from scipy.spatial import QhullError

    try:
        hull = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
    except (QhullError, ValueError, IndexError):
        return None
    return hull if len(hull.faces) >= 4 and hull.volume > 0 else None


def is_convex_body(body) -> bool:
    """Whether a closed body's volume is at least ``CONVEX_VOLUME_SHARE`` of its convex hull's."""
    hull = _hull(body.vertices)
    return hull is not None and abs(float(body.volume)) >= CONVEX_VOLUME_SHARE * float(hull.volume)


def collision_cache_folder() -> Path:
    """Where decompositions are cached: ``$GRASPSCAN_CACHE``, else ``$XDG_CACHE_HOME/graspscan``, else ``~/.cache/graspscan``."""
    if os.environ.get("GRASPSCAN_CACHE"):
        return Path(os.environ["GRASPSCAN_CACHE"]) / "collision"
    base = Path(os.environ["XDG_CACHE_HOME"]) if os.environ.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return base / "graspscan" / "collision"


def _arrays_digest(mesh) -> str:
    """The sha256 of a mesh's vertex and face arrays (an in-memory mesh has no file)."""
    digest = hashlib.sha256(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def collision_shape(
    mesh,
    sha256: str | None = None,
    *,
    method: str = "auto",
    threshold: float = COACD_THRESHOLD,
    seed: int = COACD_SEED,
    cache: bool = True,
    scale: float = 1.0,
) -> CollisionShape:
    """The object's collision shape (module docstring): one convex piece per convex body, CoACD's for the others.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object, closed (``surface.mesh.load_mesh``), in its file's units.
    sha256 : str, optional
        The mesh file's sha256 (the cache key); default a digest of the arrays.
    method : {"auto", "hull"}
        ``"hull"``: one hull of the whole mesh.
    threshold, seed
        CoACD's concavity threshold (in (0, 1]) and seed.
    cache : bool
        Read and write the cache (``collision_cache_folder``).
    scale : float
        What the file's coordinates were multiplied by to give ``mesh`` (a
        run's ``--scale``): part of the cache key, with ``sha256``.

    Raises
    ------
    MeshError
        The mesh is not closed, or no piece with a volume is left.
    InvalidInputError
        An unknown method, a threshold outside (0, 1], a negative seed.
    MissingExtraError
        A body needs CoACD, which is not installed.
    """
    if method not in METHODS:
        raise InvalidInputError(f"collision method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (0 < threshold <= 1):
        raise InvalidInputError(f"--coacd-threshold must be in (0, 1], got {threshold}")
    if not (isinstance(seed, (int, np.integer)) and 0 <= seed < 2**31):
        raise InvalidInputError(f"--coacd-seed must be a whole number in 0..2**31 - 1, got {seed}")
    sha256 = sha256 or _arrays_digest(mesh)
    if method == "hull":
        hull = _hull(mesh.vertices)
        if hull is None:
            raise MeshError("the mesh is flat: it has no convex hull with a volume")
        return CollisionShape((hull.vertices,), (hull.faces,), "hull", {"sha256": sha256, "method": "hull"}, 1, 0)
    bodies = body_meshes(mesh)
    convex = [is_convex_body(body) for body in bodies]
    if all(convex):
        return _from_bodies(bodies, convex, [], {"sha256": sha256, "method": "bodies"})
    from .mujoco_import import coacd_module, package_version

    coacd_module()  # a missing CoACD is one line before anything is read from the cache
    key = {
        "sha256": sha256, "method": "coacd", "coacd": package_version("coacd"), "threshold": float(threshold),
        "seed": int(seed), "options": _COACD_OPTIONS, "format": _CACHE_FORMAT,
    }
    if scale != 1.0:
        key["scale"] = float(scale)
    cached = _read_cache(key) if cache else None
    if cached is not None:
        return _from_bodies(bodies, convex, cached, key)
    pieces = []
    for body, is_convex in zip(bodies, convex):
        if not is_convex:
            pieces += _decompose(body, threshold, seed)
    if cache:
        _write_cache(key, pieces)
    return _from_bodies(bodies, convex, pieces, key)


def _from_bodies(bodies, convex, decomposed: list, key: dict) -> CollisionShape:
    """The hulls of the convex bodies, then the decomposed pieces, slivers dropped."""
    volume = sum(abs(float(b.volume)) for b in bodies)
    hulls = [_hull(b.vertices) for b, c in zip(bodies, convex) if c]
    hulls += [_hull(vertices) for vertices, _ in decomposed]
    kept = [h for h in hulls if h is not None and h.volume > COLLISION_MIN_PIECE_VOLUME * volume]
    if not kept:
        raise MeshError("the mesh's collision shape has no piece with a volume (a flat or empty mesh)")
    method = "bodies" if key["method"] == "bodies" else "coacd"
    return CollisionShape(
        tuple(np.asarray(h.vertices, dtype=np.float64) for h in kept), tuple(np.asarray(h.faces, dtype=np.int64) for h in kept),
        method, key, sum(convex), len(convex) - sum(convex),
    )


def _decompose(body, threshold: float, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """CoACD's convex pieces of one body: (vertices, faces) each."""
    from .mujoco_import import coacd_module

    coacd = coacd_module()
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(body.vertices, dtype=np.float64), np.asarray(body.faces, dtype=np.int64)),
        threshold=float(threshold), seed=int(seed), **_COACD_OPTIONS,
    )
    return [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]


def _cache_path(key: dict) -> Path:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:32]
    return collision_cache_folder() / f"coacd-{digest}.npz"


def _read_cache(key: dict) -> list | None:
    """The cached pieces of ``key``, or None (no file, another key, an unreadable file)."""
    path = _cache_path(key)
    try:
        with np.load(path, allow_pickle=False) as data:
            if json.loads(str(data["key"])) != key:
                return None
            count = int(data["count"])
            return [(data[f"v{i}"], data[f"f{i}"]) for i in range(count)]
    except (OSError, ValueError, KeyError):
        return None


def _write_cache(key: dict, pieces: list) -> None:
    """Write the pieces under ``key`` atomically; a cache that cannot be written is skipped (the shape is still right)."""
    from ..io.files import write_atomically

    path = _cache_path(key)
    arrays = {"key": np.array(json.dumps(key, sort_keys=True)), "count": np.array(len(pieces))}
    for i, (vertices, faces) in enumerate(pieces):
        arrays[f"v{i}"], arrays[f"f{i}"] = vertices, faces
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(path, lambda handle: handle.write(buffer.getvalue()))
    except (OSError, OutputError):
        pass
