"""A run's contacts: read from its contacts file or sampled on its mesh or point cloud, and what that found.

``object_contacts(source)`` gives the contacts with the source *as applied*
(``ObjectContacts.source``: the sampler chosen, a cloud's normals and K,
every length in the object's units, ``n`` the contacts' count), which is
what the run records and what its chunk workers use (the fingertip radius),
and the facts the metadata records about the object (``facts``: its kind,
bounding box and size, the candidates each admissibility test refused, a
cloud's points and candidates). ``run_sample`` is ``graspscan sample``.

A run from a contacts file imports neither trimesh nor scipy: the sampling
modules are imported only to sample.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from ..contacts import Contacts
from ..errors import SamplingAdvice
from ..io.contacts_file import read_contacts, write_contacts_parquet, write_contacts_text
from ..io.files import file_sha256
from ..io.lock import OutputLock
from ..io.writer import check_lone_output
from ..record import ObjectSource, with_facts
from ..record.encoding import source_metadata
from ..record.lengths import bounding_extents, resolve_lengths
from ..surface.mesh import check_object_input, mesh_sha256
from ..validation import check_extension
from .wording import sampling_lines

__all__ = ["ObjectContacts", "object_contacts", "run_sample", "sample_contacts_on"]


@dataclass(frozen=True)
class ObjectContacts:
    """The contacts of a run, its source as applied, what the metadata records about the object, and its files' digests.

    ``mesh_sha256`` is the mesh's (None without one: a contacts file alone),
    ``contacts_file_sha256`` the contacts file's (None for sampled contacts),
    each read once.
    """

    contacts: Contacts
    source: ObjectSource
    facts: dict
    mesh_sha256: str | None = None
    contacts_file_sha256: str | None = None

    @property
    def finger_radius(self) -> float | None:
        """The fingertip radius in the contacts' units (a ``D%`` resolved), None without fingertips."""
        radius = self.source.sampling.finger_radius
        return None if radius is None else radius.value


def object_contacts(source: ObjectSource) -> ObjectContacts:
    """The contacts of ``source``: read from its contacts file (times its scale) or sampled on its object.

    Raises
    ------
    InvalidInputError
        A length the contacts refuse (``record.lengths.resolve_lengths``, as
        an object refuses it).
    """
    if source.sampled:
        return sample_contacts_on(source)
    digests = {"mesh_sha256": None if source.mesh is None else mesh_sha256(source.mesh),
               "contacts_file_sha256": file_sha256(source.contacts)}
    read = read_contacts(source.contacts)
    scale = source.scale
    contacts = read if scale == 1.0 else Contacts(read.points * scale, read.normals, read.faces, read.point_ids)
    extents = bounding_extents(contacts.points)
    resolve_lengths(source.sampling, extents, whose="contacts")  # given in the contacts' units: only checked
    applied = replace(source, sampling=replace(source.sampling, n=len(contacts)))
    return ObjectContacts(contacts, applied, {"contacts_extents": [float(side) for side in extents]}, **digests)


def sample_contacts_on(source: ObjectSource) -> ObjectContacts:
    """Contacts sampled on the mesh or cloud of ``source`` (its coordinates times its scale).

    On a mesh, the facet sampler's advice (``SamplingAdvice``) is issued when
    the facet sampler was asked for by name and the facets' areas differ
    widely (``--sampler auto``, the default, takes the area sampler then).
    """
    from ..surface.objects import SamplingReport, is_cloud, load_object, sample_object  # trimesh, scipy: to sample only

    sampling = source.sampling
    report = SamplingReport()
    obj = load_object(source.mesh, sampling.normals, sampling.neighbors, source.scale)
    contacts = sample_object(obj, sampling, report)
    facts = {"object": "cloud" if is_cloud(obj) else "mesh"}
    if is_cloud(obj):
        facts.update(cloud_points=len(obj), cloud_candidates=report.candidates)
    elif sampling.sampler == "facet":
        from ..surface.sampling import facet_sampler_advice

        advice = facet_sampler_advice(obj)
        if advice:
            warnings.warn(f"{source.mesh.name}: {advice}", SamplingAdvice, stacklevel=3)
    facts.update(_report_facts(report))
    return ObjectContacts(contacts, replace(source, sampling=report.applied(sampling)), facts, mesh_sha256(source.mesh))


def _report_facts(report) -> dict:
    """What a ``SamplingReport`` found about the object: only what was chosen or given (nothing for a plain facet run).

    ``object_size`` is what a ``D%`` is of; ``rejected_candidates`` counts the
    candidates each admissibility test refused.
    """
    facts: dict = {}
    if report.extents is not None:
        facts["object_extents"] = [float(side) for side in report.extents]
    if report.facet_spread is not None:
        facts["facet_area_spread"] = round(float(report.facet_spread), 6)
    if report.size is not None:
        facts["object_size"] = float(report.size)
    if "edge_clearance" in report.lengths or "finger_radius" in report.lengths:  # the lengths the sampling tests
        facts["rejected_candidates"] = {key: int(count) for key, count in report.rejections.counts.items()}
    return facts


def run_sample(
    source: ObjectSource, output: Path, on_sampled: Callable[[list[str]], None] | None = None,
) -> Contacts:
    """``graspscan sample``: contacts sampled on a mesh or point cloud (times its scale), written to ``output``.

    A ``.txt`` name is written as text lines ``x y z nx ny nz``, any other
    as a contacts Parquet whose metadata records the mesh and the sampling
    (``record.encoding.source_metadata``). ``on_sampled(lines)`` gets
    ``wording.sampling_lines`` once the contacts are drawn.

    Raises
    ------
    OutputError
        ``output`` is the mesh, a run's grasps file or the contacts file a
        run's grasps file records (``io.writer.check_lone_output``), or
        another process is writing it (``OutputLock``).
    MeshError
        The mesh is missing or no regular file (said first).
    InvalidInputError
        ``output`` ends neither in .parquet nor in .txt.
    """
    check_object_input(source.mesh)
    check_lone_output(output, {"mesh": source.mesh}, "contacts output")
    check_extension(output, "-o", "a contacts Parquet or text file", (".parquet", ".txt"))
    with OutputLock(output):
        sampled = sample_contacts_on(source)
        if on_sampled:
            on_sampled(sampling_lines(sampled.source, sampled.facts))
        if output.suffix.lower() == ".txt":
            write_contacts_text(sampled.contacts, output)
        else:
            made = with_facts(source_metadata(sampled.source), {"mesh_sha256": sampled.mesh_sha256, **sampled.facts})
            write_contacts_parquet(sampled.contacts, output, metadata=made)
    return sampled.contacts
