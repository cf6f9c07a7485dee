"""The object of a run: a mesh or a point cloud, told apart by the file's content.

``load_object`` is the one place that reads an object file: a cloud
(``cloud.cloud_kind``: a PLY without faces, ``.npy``, Parquet, PCD or a text
table of points) becomes an ``OrientedCloud`` with inward normals and
planarity; anything else goes to ``mesh.load_mesh``. ``sample_object`` picks
the contacts on either.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import trimesh

from .cloud.read import cloud_kind, read_cloud
from .cloud.normals import OrientedCloud, prepare_cloud
from .cloud.sampling import CLOUD_SAMPLERS, sample_cloud_contacts
from ..contacts import Contacts
from ..errors import CloudWarning, InvalidInputError
from .mesh import load_mesh
from .sampling import SAMPLERS, _as_generator, _check_count, sample_contacts

__all__ = ["CloudWarning", "CLOUD_NORMAL_MODES", "is_cloud", "load_object", "object_kind", "sample_object"]

#: How a cloud's normals are obtained: "auto" (the file's when it has them,
#: else estimated), "given" (the file's), "estimate" (estimated regardless).
CLOUD_NORMAL_MODES = ("auto", "given", "estimate")
#: File names that are clouds whatever their content looks like (so a bad
#: one gets the cloud reader's message, not "unsupported mesh type").
CLOUD_SUFFIXES = (".xyz", ".txt", ".csv", ".pts", ".npy", ".pcd", ".parquet")


def object_kind(path: str | os.PathLike) -> str:
    """``"cloud"`` or ``"mesh"``: what ``load_object`` will read ``path`` as."""
    path = Path(path)
    if path.is_file() and (cloud_kind(path) is not None or path.suffix.lower() in CLOUD_SUFFIXES):
        return "cloud"
    return "mesh"


def is_cloud(obj) -> bool:
    """True for an ``OrientedCloud`` (what ``load_object`` returns for a cloud)."""
    return isinstance(obj, OrientedCloud)


def load_object(
    path: str | os.PathLike, normals: str | None = None, neighbors: int | None = None
) -> trimesh.Trimesh | OrientedCloud:
    """Read a mesh or a point cloud (recognised by content).

    Parameters
    ----------
    path : path-like
    normals : str or None
        For a mesh, ignored here (``sample_object`` uses it). For a cloud,
        one of ``CLOUD_NORMAL_MODES``; None, "face" (the CLI default) mean
        "auto".
    neighbors : int or None
        For a cloud: K of the PCA neighbourhoods; None chooses it
        (``normals.adaptive_neighbors``).

    Returns
    -------
    mesh : trimesh.Trimesh, as ``load_mesh`` returns it, or
    cloud : OrientedCloud, with inward normals and planarity.

    Raises
    ------
    MeshError, CloudError
        The file is not a usable mesh or cloud.
    InvalidInputError
        A cloud option given for a mesh, or a mesh option for a cloud.

    Warns
    -----
    CloudWarning
        The cloud's given normals pointed outward and were flipped.
    MeshWarning
        As ``load_mesh``.
    """
    if object_kind(path) == "mesh":
        if normals in ("given", "estimate") or neighbors is not None:
            option = "--neighbors" if neighbors is not None else f"--normals {normals}"
            raise InvalidInputError(f"{option} is for point clouds; {path} is a mesh")
        return load_mesh(path)
    mode = "auto" if normals in (None, "face") else normals
    if mode not in CLOUD_NORMAL_MODES:
        raise InvalidInputError(
            f"--normals {normals} is for meshes; a point cloud takes {', '.join(CLOUD_NORMAL_MODES)}"
        )
    cloud = prepare_cloud(read_cloud(path), mode, neighbors)
    for note in cloud.notes:
        warnings.warn(note, CloudWarning, stacklevel=2)
    return cloud


def sample_object(
    obj: trimesh.Trimesh | OrientedCloud,
    n: int,
    rng: np.random.Generator | int | None = None,
    sampler: str | None = None,
    normals: str | None = None,
    min_planarity: float | None = None,
) -> Contacts:
    """n contacts on a mesh (``sampling.sample_contacts``) or a cloud (``cloud.sampling``).

    ``sampler`` None is "facet" on a mesh and "fps" on a cloud; facet and
    area refuse clouds, fps and uniform refuse meshes. ``normals`` is the
    mesh's normal mode (None: "face"). ``min_planarity`` (clouds only; None:
    ``cloud.sampling.default_min_planarity``) excludes points near edges and
    corners.

    Raises
    ------
    InvalidInputError
        A sampler or option that does not fit the object, or a bad n.
    CloudError
        Too few cloud points are planar enough.
    """
    count = _check_count(n)
    generator = _as_generator(rng)
    if is_cloud(obj):
        if sampler in SAMPLERS:
            raise InvalidInputError(
                f"--sampler {sampler} samples a mesh's faces; a point cloud takes {' or '.join(CLOUD_SAMPLERS)}"
            )
        planarity = None if min_planarity is None else float(min_planarity)
        return sample_cloud_contacts(obj, count, generator, sampler or "fps", planarity)
    if sampler in CLOUD_SAMPLERS:
        raise InvalidInputError(f"--sampler {sampler} is for point clouds; a mesh takes {' or '.join(SAMPLERS)}")
    if min_planarity is not None:
        raise InvalidInputError("--min-planarity is for point clouds")
    return sample_contacts(obj, count, rng=generator, sampler=sampler or "facet", normals=normals or "face")
