"""What a run says and records about how its contacts were sampled.

``report_metadata`` turns a ``surface.objects.SamplingReport`` into the
metadata keys (present only for the options given, plus the automatic
sampler's reason); ``sampling_notes`` turns a run's metadata into the lines
``enumerate`` and ``sample`` print before they start:

    object: 0.1 x 0.1 x 0.1 (its bounding box, in the file's units)
    sampler: area (largest facet 3,400x the smallest)
    cloud: 20,000 points, normals estimated with K=16, planarity >= 0.9: 14,210 candidates kept
    1,234 candidates rejected: 1,000 near an edge, 234 unreachable

``fingertip_exact`` hands the fingertip radius, in the object's units, to the
chunk workers (two contacts closer than two radii are not one grasp).
"""

from __future__ import annotations

import dataclasses

from ..surface.admissible import Rejections

__all__ = ["fingertip_exact", "report_metadata", "sampling_notes"]

#: How each admissibility test's refusals read in the run's line.
_REJECTED_LABELS = {"edge": "near an edge", "reach": "unreachable"}


def report_metadata(report) -> dict:
    """The metadata of a ``SamplingReport``: only what was chosen or given (nothing for a plain facet run).

    Lengths are in the object's units (``object_size`` is what a ``D%`` is of);
    ``rejected_candidates`` counts the candidates each test refused.
    """
    made: dict = {}
    if report.extents is not None:
        made["object_extents"] = [float(side) for side in report.extents]
    if report.facet_spread is not None:
        made["facet_area_spread"] = round(float(report.facet_spread), 6)
    if report.size is not None:
        made["object_size"] = float(report.size)
    for key in ("edge_clearance", "edge_angle_deg", "finger_radius", "approach_length"):
        value = getattr(report, key)
        if value is not None:
            made[key] = float(value)
    if report.edge_clearance is not None or report.finger_radius is not None:
        made["rejected_candidates"] = {key: int(count) for key, count in report.rejections.counts.items()}
    return made


def sampling_notes(info: dict) -> list[str]:
    """The lines about a run's sampling, from its metadata (``request_object_contacts``'s dict).

    First the object's bounding box (or a contacts file's), in its units, so
    that a length in other units shows at once; then the automatic sampler's choice
    and why; a cloud's points, normals and candidates; the candidates the
    edge and reach tests rejected.
    """
    lines = [line for line in [_size_line(info)] if line]
    spread = info.get("facet_area_spread")
    if spread is not None:
        lines.append(f"sampler: {info.get('sampler')} (largest facet {spread:,.0f}x the smallest)")
    if info.get("object") == "cloud":
        source = info.get("normals")
        normals = (
            f"normals estimated with K={info.get('neighbors')}" if source == "estimated" else "normals from the file"
        )
        candidates = info.get("cloud_candidates")
        kept = "" if candidates is None else f": {candidates:,} candidates kept"
        lines.append(
            f"cloud: {info.get('cloud_points', 0):,} points, {normals}, planarity >= {info.get('min_planarity'):g}{kept}"
        )
    rejected = info.get("rejected_candidates")
    if rejected is not None:
        tally = Rejections(dict(rejected), {key: _REJECTED_LABELS.get(key, key) for key in rejected})
        lines.append(tally.describe() or "no candidate rejected" + _tests_named(info))
    return lines


def _size_line(info: dict) -> str:
    """``object: 2 x 1.4 x 1 (its bounding box, in the file's units)``, or ''."""
    from ..surface.extents import extents_text

    scale = info.get("scale")
    units = "the file's units" if scale in (None, 1.0) else f"the file's units times --scale {scale:g}"
    if info.get("contacts_extents") is not None:
        return f"contacts: {extents_text(info['contacts_extents'])} (their bounding box, in {units})"
    if info.get("object_extents") is None:
        return ""
    size = info.get("object_size")
    of = "" if size is None else f"; size {size:.6g} (the largest distance between two of its points: what D% lengths are of)"
    return f"object: {extents_text(info['object_extents'])} (its bounding box, in {units}){of}"


def _tests_named(info: dict) -> str:
    """' (edge clearance, fingertip)': the tests a run applied, for a line saying none refused anything."""
    tests = [name for key, name in (("edge_clearance", "edge clearance"), ("finger_radius", "fingertip")) if key in info]
    return f" ({', '.join(tests)})" if tests else ""


def fingertip_exact(exact, info: dict):
    """``exact`` with the run's fingertip radius in object units (a ``D%`` resolved) when the sampling had one."""
    radius = info.get("finger_radius")
    return exact if radius is None else dataclasses.replace(exact, finger_radius=radius)
