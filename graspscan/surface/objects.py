"""The object of a run: a mesh or a point cloud, told apart by the file's content.

``load_object`` is the one place that reads an object file: a cloud
(``cloud.cloud_kind``: a PLY without faces, ``.npy``, Parquet, PCD or a text
table of points) becomes an ``OrientedCloud`` with inward normals and
planarity; anything else goes to ``mesh.load_mesh``. Either is first
multiplied by the run's ``--scale`` (``scaled``), before anything else looks
at it. ``sample_object`` picks the contacts on either, with the record's
lengths resolved and checked against the object (``record.lengths``: one
of at least half the object's largest extent is almost always in other
units than the object's).
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from .cloud.read import cloud_kind, read_cloud
from .cloud.normals import OrientedCloud, prepare_cloud
from .cloud.sampling import CLOUD_SAMPLERS, default_min_planarity, sample_cloud_contacts
from ..constants import DEFAULT_EDGE_ANGLE_DEG, MAX_MESH_COORDINATE
from ..contacts import Contacts
from ..io.files import is_regular_file
from ..errors import CloudWarning, InvalidInputError, OptionNotApplicableError
from ..record import SamplingOptions
from ..record.lengths import bounding_extents, extents_text, length_fields, resolve_lengths  # noqa: F401 - part of this module's interface
from ..validation import Length, check_scale
from .admissible import Admissibility, Rejections, reachable
from .admissible import edge_clearance as edge_clearance_rule
from .edges import object_size, sharp_edges
from .mesh import load_mesh
from .sampling import SAMPLERS, _as_generator, _check_count, auto_sampler, sample_contacts

__all__ = [
    "CloudWarning", "CLOUD_NORMAL_MODES", "SamplingReport", "bounding_extents", "extents_text", "is_cloud", "load_object", "object_kind", "sample_object", "scaled",
]

#: How a cloud's normals are obtained: "auto" (the file's when it has them,
#: else estimated), "given" (the file's), "estimate" (estimated regardless).
CLOUD_NORMAL_MODES = ("auto", "given", "estimate")
#: File names that are clouds whatever their content looks like (so a bad
#: one gets the cloud reader's message, not "unsupported mesh type").
CLOUD_SUFFIXES = (".xyz", ".txt", ".csv", ".pts", ".npy", ".pcd", ".parquet")


def object_kind(path: str | os.PathLike) -> str:
    """``"cloud"`` or ``"mesh"``: what ``load_object`` will read ``path`` as."""
    path = Path(path)
    if is_regular_file(path) and (cloud_kind(path) is not None or path.suffix.lower() in CLOUD_SUFFIXES):
        return "cloud"
    return "mesh"


def is_cloud(obj) -> bool:
    """True for an ``OrientedCloud`` (what ``load_object`` returns for a cloud)."""
    return isinstance(obj, OrientedCloud)


def scaled(obj, scale: float | None):
    """``obj`` (a mesh, a read ``Cloud`` or an ``OrientedCloud``) with its coordinates times ``scale`` (None or 1: itself).

    A uniform scale moves no normal and no planarity: only the positions change.

    Raises
    ------
    InvalidInputError
        ``scale`` is not a finite number > 0, or puts a coordinate beyond
        ``MAX_MESH_COORDINATE`` in magnitude.
    """
    factor = check_scale(scale)
    if factor == 1.0:
        return obj
    points = np.asarray(obj.vertices if isinstance(obj, trimesh.Trimesh) else obj.points, dtype=np.float64)
    largest = float(np.abs(points).max()) if points.size else 0.0
    if not largest * factor <= MAX_MESH_COORDINATE:
        raise InvalidInputError(
            f"--scale {factor:g} puts the object's coordinates beyond {MAX_MESH_COORDINATE:g} in magnitude "
            f"(its largest is {largest:.6g}): give a smaller scale"
        )
    if isinstance(obj, trimesh.Trimesh):
        return obj.copy().apply_scale(factor)
    return dataclasses.replace(obj, points=points * factor)


def load_object(
    path: str | os.PathLike, normals: str | None = None, neighbors: int | None = None, scale: float | None = None,
) -> trimesh.Trimesh | OrientedCloud:
    """Read a mesh or a point cloud (recognised by content), its coordinates times ``scale``.

    Parameters
    ----------
    path : path-like
    normals : str or None
        For a mesh, ignored here (``sample_object`` uses it). For a cloud,
        one of ``CLOUD_NORMAL_MODES``; None, "face" (the CLI default) mean
        "auto".
    neighbors : int or None
        For a cloud: K of the PCA neighbourhoods; None chooses it
        (``cloud.estimation.adaptive_neighbors``).
    scale : float or None
        Multiplies the coordinates as read, before anything else (None: 1).

    Returns
    -------
    mesh : trimesh.Trimesh, as ``load_mesh`` returns it, or
    cloud : OrientedCloud, with inward normals and planarity.

    Raises
    ------
    MeshError, CloudError
        The file is not a usable mesh or cloud.
    InvalidInputError
        A cloud option given for a mesh, or a mesh option for a cloud, or a
        ``scale`` that is not a finite number > 0.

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
        return scaled(load_mesh(path), scale)
    mode = "auto" if normals in (None, "face") else normals
    if mode not in CLOUD_NORMAL_MODES:
        raise InvalidInputError(
            f"--normals {normals} is for meshes; a point cloud takes {', '.join(CLOUD_NORMAL_MODES)}"
        )
    cloud = prepare_cloud(scaled(read_cloud(path), scale), mode, neighbors)
    for note in cloud.notes:
        warnings.warn(note, CloudWarning, stacklevel=2)
    return cloud


@dataclass
class SamplingReport:
    """What ``sample_object`` chose and refused, for the run's lines and metadata.

    sampler : the sampler used ("facet", "area", "fps", "uniform"; never "auto")
    facet_spread : the largest planar facet's area over the smallest's, when
        ``--sampler auto`` chose (on a mesh)
    extents : the sides of the object's axis-aligned bounding box
    size : the object's size (largest distance between two vertices or points),
        when a length option was given
    lengths : the length options in the object's units (``record.lengths.resolve_lengths``), by name: those given
    edge_angle_deg : the edge clearance's angle, when an edge clearance was given
    rejections : the candidates each admissibility test refused
    candidates, min_planarity : a cloud's candidate points and the threshold
        that kept them
    normals, neighbors : a cloud's normals ("given": its file's, or
        "estimate") and the K they were estimated with
    """

    sampler: str = ""
    facet_spread: float | None = None
    extents: np.ndarray | None = None
    size: float | None = None
    lengths: dict[str, float] = field(default_factory=dict)
    edge_angle_deg: float | None = None
    rejections: Rejections = field(default_factory=Rejections)
    candidates: int | None = None
    min_planarity: float | None = None
    normals: str | None = None
    neighbors: int | None = None

    def applied(self, sampling: SamplingOptions) -> SamplingOptions:
        """``sampling`` as it was applied: the sampler chosen, a cloud's normals, K and threshold, lengths in the object's units."""
        lengths = {name: None if name not in self.lengths else Length(float(self.lengths[name]))
                   for name in length_fields(SamplingOptions)}
        return dataclasses.replace(
            sampling, sampler=self.sampler, normals=self.normals or sampling.normals, neighbors=self.neighbors,
            min_planarity=self.min_planarity, edge_angle=self.edge_angle_deg, **lengths,
        )


def sample_object(
    obj: trimesh.Trimesh | OrientedCloud, sampling: SamplingOptions, report: SamplingReport | None = None,
    rng: np.random.Generator | None = None,
) -> Contacts:
    """``sampling.n`` contacts on a mesh (``sampling.sample_contacts``) or a cloud (``cloud.sampling``), drawn with ``sampling.seed``.

    ``sampling.sampler`` None or "auto" is, on a mesh, ``sampling.auto_sampler``'s
    choice (facet when the facets' areas are within
    ``constants.AUTO_SAMPLER_FACET_SPREAD`` of each other, else area), on a
    cloud "fps". Facet and area refuse clouds, fps and uniform refuse meshes.
    ``sampling.normals`` is the mesh's normal mode ("face" or "smooth"; a
    cloud's are its own, ``load_object``). ``min_planarity`` (clouds only;
    None: ``cloud.sampling.default_min_planarity``) excludes points near
    edges and corners: on a cloud it plays the part of the edge clearance.

    Lengths (``validation.Length``: object units, or ``D%`` of the object's
    size): ``edge_clearance`` (meshes) keeps every contact at least that far
    from a sharp edge (faces meeting at more than ``edge_angle`` degrees,
    default ``constants.DEFAULT_EDGE_ANGLE_DEG``); ``finger_radius`` R keeps
    only contacts a fingertip sphere of radius R reaches, moving in along
    the normal over ``approach_length`` (default 0: the sphere alone)
    without meeting the object (``reach.py``). Every length is resolved and
    checked here (``record.lengths.resolve_lengths``); those the sampling
    does not use are the chunk worker's (``SamplingOptions.fingertip_limits``).
    Refused candidates are drawn again (``admissible.py``). ``report`` is
    filled in with the object's
    extents and size, the choices made and the candidates refused
    (``SamplingReport.applied``: the options as applied). ``rng``, a
    generator, is drawn from instead of one seeded with ``sampling.seed``
    (a caller that draws more from the same stream).

    Raises
    ------
    InvalidInputError
        A sampler or option that does not fit the object, or a bad n or
        length, or a length the object refuses (``resolve_lengths``).
    OptionNotApplicableError
        ``edge_clearance`` or ``edge_angle`` on a point cloud.
    CloudError
        Too few cloud points are planar enough (or reachable).
    """
    count = _check_count(sampling.n)
    generator = _as_generator(sampling.seed if rng is None else rng)
    report = report if report is not None else SamplingReport()
    sampler, clearance = sampling.sampler, sampling.edge_clearance
    if is_cloud(obj):
        if sampler in SAMPLERS:
            raise InvalidInputError(
                f"--sampler {sampler} samples a mesh's faces; a point cloud takes {' or '.join(CLOUD_SAMPLERS)}"
            )
        if clearance is not None or sampling.edge_angle is not None:
            option = "--edge-clearance" if clearance is not None else "--edge-angle"
            raise OptionNotApplicableError(
                f"{option} is for meshes; on a point cloud --min-planarity keeps contacts off edges and corners"
            )
        report.normals = "given" if obj.normals_source == "given" else "estimate"
        report.neighbors = obj.neighbors
        lengths = _resolved(obj.points, sampling, report)
        rules = []
        if "finger_radius" in lengths:
            rules.append(_cloud_reach(obj.points, lengths["finger_radius"], lengths["approach_length"]))
        planarity = None if sampling.min_planarity is None else float(sampling.min_planarity)
        report.sampler = "fps" if sampler in (None, "auto") else sampler
        report.min_planarity = default_min_planarity(obj) if planarity is None else planarity
        report.candidates = int(np.count_nonzero(obj.patch_planarity >= report.min_planarity))
        return sample_cloud_contacts(
            obj, count, generator, report.sampler, planarity, admissible=rules, rejections=report.rejections
        )
    if sampler in CLOUD_SAMPLERS:
        raise InvalidInputError(f"--sampler {sampler} is for point clouds; a mesh takes {' or '.join(SAMPLERS)}")
    if sampling.min_planarity is not None:
        raise InvalidInputError("--min-planarity is for point clouds")
    if sampler in (None, "auto"):
        report.sampler, report.facet_spread = auto_sampler(obj)
    else:
        report.sampler = sampler
    lengths = _resolved(obj.vertices, sampling, report)
    rules = []
    if clearance is not None:
        report.edge_angle_deg = DEFAULT_EDGE_ANGLE_DEG if sampling.edge_angle is None else float(sampling.edge_angle)
        edges = sharp_edges(obj, report.edge_angle_deg, report.size)
        if lengths["edge_clearance"] > 0.0:
            rules.append(edge_clearance_rule(edges, lengths["edge_clearance"]))
    if "finger_radius" in lengths:
        rules.append(_mesh_reach(obj, lengths["finger_radius"], lengths["approach_length"]))
    return sample_contacts(
        obj, count, rng=generator, sampler=report.sampler, normals=sampling.normals or "face", admissible=rules,
        rejections=report.rejections,
    )


def _resolved(points: np.ndarray, sampling: SamplingOptions, report: SamplingReport) -> dict[str, float]:
    """The object's extents, its size when a length is given, and every length in its units (``report``), checked."""
    report.extents = bounding_extents(points)
    if any(getattr(sampling, name) is not None for name in length_fields(sampling)):
        report.size = object_size(points)
    report.lengths = resolve_lengths(sampling, report.extents, report.size)
    return report.lengths


def _mesh_reach(mesh: trimesh.Trimesh, radius: float, length: float) -> Admissibility:
    """The reachability test on a mesh, its proximity structures built once for every redraw."""
    from . import reach

    prepared = reach.MeshReach(mesh) if hasattr(reach, "MeshReach") else None
    if prepared is not None:
        return reachable(lambda points, normals: prepared.reachable(points, normals, radius, length))
    return reachable(lambda points, normals: reach.reachable_on_mesh(mesh, points, normals, radius, length))


def _cloud_reach(cloud_points: np.ndarray, radius: float, length: float) -> Admissibility:
    """The reachability test on a point cloud (the KD-tree distance to its points)."""
    from . import reach

    return reachable(lambda points, normals: reach.reachable_on_cloud(cloud_points, points, normals, radius, length))
