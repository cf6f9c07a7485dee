"""What a mesh file must be before trimesh reads it, and the triangles read from it.

``read_triangles`` takes the file types ``MESH_FORMATS`` names, refuses a
file that is missing, unreadable or not what its type says with one
``MeshError`` in graspscan's words (an STL's structure is checked before
trimesh guesses at text encodings), and merges every geometry of a scene
into one set of triangles with its transform applied.
"""

from __future__ import annotations

import codecs
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from ..errors import MeshError
from ..io.files import input_file_problem

if TYPE_CHECKING:  # imported where a mesh is read: a run from a contacts file, check and info need none
    import trimesh

__all__ = ["MESH_FORMATS", "read_triangles", "trimesh_module"]

#: File extensions ``load_mesh`` reads (lower case, without the dot).
MESH_FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf")

# Loaders that would otherwise read materials and textures: geometry is all
# graspscan needs, and texture images would want Pillow.
_SKIP_MATERIALS = frozenset({"obj", "glb", "gltf"})


def read_triangles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Every triangle of a mesh file, in the file's coordinates (``load_mesh`` cleans them).

    Returns
    -------
    vertices : (v, 3) float64
    faces : (f, 3) int64

    Raises
    ------
    MeshError
        The file is missing, unreadable, of an unsupported type, corrupt or
        holds no triangles.
    """
    _check_readable_file(path)
    file_type = path.suffix.lower().lstrip(".")
    if file_type not in MESH_FORMATS:
        raise MeshError(
            f"cannot read mesh {path}: unsupported file type {path.suffix or '(none)'!r} "
            f"(supported: {', '.join('.' + f for f in MESH_FORMATS)})"
        )
    options = {"skip_materials": True} if file_type in _SKIP_MATERIALS else {}
    if file_type == "stl":
        _check_stl(path)
    try:
        # numpy may complain while a loader chews on a corrupt file; the file
        # is judged by what comes out of it, below
        with np.errstate(all="ignore"):
            import trimesh

            scene = trimesh.load_scene(str(path), file_type=file_type, process=False, **options)
    except ModuleNotFoundError as exc:
        # trimesh reaches for an optional package when a file is not what its
        # type says (e.g. to guess the text encoding of a corrupt STL)
        raise MeshError(f"cannot read mesh {path}: not a valid .{file_type} file (corrupt or truncated)") from exc
    except Exception as exc:  # trimesh raises anything from a corrupt file: said in graspscan's words
        raise MeshError(f"cannot read mesh {path}: {_parse_failure(exc, file_type)}") from exc
    return _scene_triangles(scene, path)


def _check_readable_file(path: Path) -> None:
    """Raise MeshError unless ``path`` is a readable, non-empty regular file; never opened here, so a fifo is
    refused rather than waited on (``io.files.input_file_problem``)."""
    problem = input_file_problem(path, "mesh file")
    if problem:
        raise MeshError(problem)


_STL_HEADER = 84  # 80 bytes of header, then the uint32 triangle count
_STL_TRIANGLE = 50  # normal, three vertices (12 float32) and a uint16


def _check_stl(path: Path) -> None:
    """Raise one clear MeshError for an STL that is neither binary STL of its stated length nor ASCII STL.

    trimesh, handed such a file, guesses at text encodings (and asks for an
    optional package to do it); the file's own structure says more.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            head = handle.read(_STL_HEADER)
            if size >= _STL_HEADER and size == _STL_HEADER + _STL_TRIANGLE * int.from_bytes(head[80:84], "little"):
                return  # binary STL of exactly the length its count says
            text = head + handle.read(min(size, 1 << 20))
    except OSError as exc:
        raise MeshError(f"cannot read mesh {path}: {exc.strerror or exc}") from exc
    if text.lstrip().lower().startswith(b"solid"):
        try:  # text (a name may be UTF-8; the read may end inside a character)
            codecs.getincrementaldecoder("utf-8")().decode(text, final=False)
            return  # ASCII STL: trimesh parses it, or says what is wrong
        except UnicodeDecodeError:
            pass
    if size >= _STL_HEADER:
        count = int.from_bytes(text[80:84], "little")
        detail = (
            f"its header counts {count:,} triangles ({_STL_HEADER + _STL_TRIANGLE * count:,} bytes) but it has "
            f"{size:,} bytes, and it is not ASCII STL text"
        )
    else:
        detail = f"{size} bytes is shorter than a binary STL header, and it is not ASCII STL text"
    raise MeshError(f"cannot read mesh {path}: not a valid STL file, truncated or corrupt ({detail})")


def _parse_failure(exc: BaseException, file_type: str) -> str:
    """What is wrong with a mesh file a loader failed on, in graspscan's words (not the loader's)."""
    if isinstance(exc, IndexError):  # an index past the vertices the file lists
        return "a face refers to a vertex that is not there"
    return f"it is not a valid .{file_type} file (corrupt, cut short, or another format under that name)"


def _scene_triangles(scene: trimesh.Scene, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate every triangle mesh instance of a scene, transforms applied.

    Returns
    -------
    vertices : (v, 3) float64
    faces : (f, 3) int64
    """
    vertices, faces = [], []
    offset = 0
    for node in scene.graph.nodes_geometry:
        transform, geometry_name = scene.graph[node]
        geometry = scene.geometry.get(geometry_name)
        if not isinstance(geometry, trimesh_module().Trimesh) or len(geometry.faces) == 0:
            continue  # a point cloud, a path or an empty mesh: nothing to touch
        v = np.asarray(geometry.vertices, dtype=np.float64)
        f = np.asarray(geometry.faces, dtype=np.int64)
        if f.ndim != 2 or f.shape[1] != 3 or f.min() < 0 or f.max() >= len(v):
            raise MeshError(f"cannot read mesh {path}: a face refers to a vertex that is not there")
        transform = np.asarray(transform, dtype=np.float64)
        rotation = transform[:3, :3]
        with np.errstate(all="ignore"):
            v = v @ rotation.T + transform[:3, 3]
            mirrored = np.linalg.det(rotation) < 0.0
        if mirrored:  # a mirroring transform turns the surface inside out
            f = f[:, ::-1]
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    if not faces:
        raise MeshError(f"mesh {path} contains no triangles")
    return np.concatenate(vertices), np.concatenate(faces)


def trimesh_module():
    """The trimesh module, imported on first use (about 0.6 s: networkx, PIL, scipy)."""
    import trimesh

    return trimesh
