"""Sampling contacts on a mesh's surface.

Two samplers:

- ``"facet"`` (the default) is the paper's scheme (§7.2): pick a facet (a
  maximal group of adjacent coplanar faces) uniformly at random, then draw
  points uniformly in the facet's smallest bounding rectangle until one falls
  inside the facet. Every facet gets the same expected number of contacts,
  whatever its area, and the contact is uniform within its facet.
- ``"area"``: uniform over the surface area (faces chosen by area, then a
  uniform barycentric point).

What a seed fixes: the contacts depend on the seed, the sampler, the normals
mode, n, and the mesh's vertex coordinates and triangle order as loaded
(facets are numbered by their first face; the area sampler walks faces in
order), not on the file format or the unit: a uniformly scaled mesh gives the
same contacts scaled, to rounding.

On a mesh of overlapping bodies both samplers keep to the outer surface: a
contact that lies inside another body (``bodies.Bodies.covered``) is drawn
again, facet and all, so the facet sampler is the paper's scheme conditioned
on the contact being reachable.

Normals point INTO the object: ``"face"`` gives the facet's (or face's) inward
normal; ``"smooth"`` interpolates area-weighted vertex normals across the
containing face, for tessellated curved objects.

``facet_table`` holds the facet sampler's geometry (each facet's smallest
bounding rectangle), ``mesh_surface`` the per-face quantities both samplers use.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence

import numpy as np
import trimesh

from .. import constants
from ..contacts import MAX_CONTACT_IDS, Contacts
from ..errors import InvalidInputError, SamplingAdvice
from ..machine import available_memory
from .admissible import Admissibility, Rejections, screen
from .bodies import Bodies
from .facet_table import facet_table
from .mesh_surface import MeshSurface, uniform_in_triangles
from .topology import closed_shell_labels

__all__ = ["NORMAL_MODES", "SAMPLERS", "SamplingAdvice", "auto_sampler", "facet_areas", "facet_sampler_advice", "sample_contacts"]

#: Names of the contact samplers.
SAMPLERS = ("facet", "area")
#: Names of the normal modes.
NORMAL_MODES = ("face", "smooth")

# Redraws stop early when none of the candidates of this many rounds passed
# the admissibility tests (8 n candidates, all refused: the admissible share of
# the surface is almost surely below 1 / n), instead of running every round.
_HOPELESS_ROUNDS = 8


def sample_contacts(
    mesh: trimesh.Trimesh,
    n: int,
    rng: np.random.Generator | int | None = None,
    sampler: str = "facet",
    normals: str = "face",
    admissible: Sequence[Admissibility] = (),
    rejections: Rejections | None = None,
) -> Contacts:
    """Sample ``n`` contacts on the surface of ``mesh``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        An outward-oriented mesh, as ``load_mesh`` returns it.
    n : int
        How many contacts, >= 1.
    rng : numpy.random.Generator, int or None
        Source of randomness; an int seeds a new Generator, so the same seed
        gives the same contacts. None draws fresh entropy.
    sampler : {"facet", "area"}
        ``"facet"``: the paper's scheme, a facet chosen uniformly, then
        rejection sampling in its minimum-area bounding rectangle.
        ``"area"``: uniform over the surface area.
    normals : {"face", "smooth"}
        ``"face"``: minus the outward normal of the facet (facet sampler) or
        face (area sampler). ``"smooth"``: minus the barycentric interpolation
        of the area-weighted vertex normals of the containing face, normalised.
    admissible : sequence of Admissibility
        Tests every contact must pass (``admissible.py``: edge clearance,
        reachability): a candidate one refuses is drawn again, facet and
        all, so the contacts follow the sampler's distribution restricted to
        the admissible surface. The tests see the contacts' final normals.
    rejections : Rejections or None
        Filled with the candidates each test refused.

    Returns
    -------
    contacts : Contacts
        ``points`` on the surface, unit inward ``normals``, and ``faces``, the
        index of the triangle each point lies in.

    Raises
    ------
    InvalidInputError
        ``n`` is not an integer >= 1, ``rng``, ``sampler`` or ``normals`` is
        not one of the accepted values, the mesh has no face of positive area,
        or (almost) none of its surface passes the ``admissible`` tests
        (not n contacts in ``constants.ADMISSIBLE_REDRAW_ROUNDS`` rounds).
    """
    if sampler not in SAMPLERS:
        raise InvalidInputError(f"sampler must be one of {', '.join(SAMPLERS)}; got {sampler!r}")
    if normals not in NORMAL_MODES:
        raise InvalidInputError(
            f"normals must be one of {', '.join(NORMAL_MODES)}; got {normals!r}"
        )
    count = _check_count(n)
    generator = _as_generator(rng)
    surface = MeshSurface.from_mesh(mesh)

    if sampler == "facet":
        table = facet_table(surface)

        def draw(k: int):
            facet, faces, weights = table.sample(k, generator)
            return faces, weights, -table.normals[facet]
    else:
        cumulative_area = np.cumsum(surface.twice_area)

        def draw(k: int):
            faces, weights = uniform_in_triangles(
                generator, k, cumulative_area, np.zeros(k, dtype=np.int64), np.full(k, len(surface.faces), dtype=np.int64)
            )
            return faces, weights, -surface.unit_normals[faces]

    faces, weights, inward = draw(count)
    points = np.einsum("ni,nij->nj", weights, surface.triangles[faces])
    bodies = Bodies.from_arrays(surface.vertices, surface.faces, closed_shell_labels(surface.faces))
    if bodies.may_overlap:
        # only the outer surface: a contact inside another body is drawn again, facet and all
        for _ in range(constants.COVERED_REDRAW_ROUNDS):
            again = np.flatnonzero(bodies.covered(points, faces))
            if again.size == 0:
                break
            faces[again], weights[again], inward[again] = draw(again.size)
            points[again] = np.einsum("ni,nij->nj", weights[again], surface.triangles[faces[again]])
        else:
            if bodies.covered(points, faces).any():
                raise InvalidInputError(
                    f"could not place {count} contacts on the outer surface in {constants.COVERED_REDRAW_ROUNDS} "
                    "rounds: almost all of the mesh's surface lies inside its other bodies"
                )
    if admissible:
        _redraw_inadmissible(
            count, draw, surface, bodies, normals, (faces, weights, inward, points), admissible, rejections
        )
    if normals == "smooth":
        inward = -surface.smooth_normals(faces, weights, -inward)
    return Contacts(points, inward, faces)


def _redraw_inadmissible(count, draw, surface, bodies, normals, arrays, admissible, rejections) -> None:
    """Draw again, in place, every candidate an admissibility test refuses (or another body covers)."""
    faces, weights, inward, points = arrays
    tally = rejections if rejections is not None else Rejections()

    def final_normals(rows):
        if normals == "smooth":
            return -surface.smooth_normals(faces[rows], weights[rows], -inward[rows])
        return inward[rows]

    pending = np.arange(count)
    tally.drawn += count
    admitted = 0
    for round_ in range(constants.ADMISSIBLE_REDRAW_ROUNDS):
        covered = bodies.covered(points[pending], faces[pending]) if bodies.may_overlap else np.zeros(pending.size, bool)
        tested = pending[~covered]
        keep = screen(admissible, points[tested], final_normals(tested), tally)
        admitted += int(keep.sum())
        pending = np.concatenate((pending[covered], tested[~keep]))
        if pending.size == 0:
            return
        if round_ == constants.ADMISSIBLE_REDRAW_ROUNDS - 1 or (round_ + 1 >= _HOPELESS_ROUNDS and not admitted):
            break
        pending.sort()
        faces[pending], weights[pending], inward[pending] = draw(pending.size)
        points[pending] = np.einsum("ni,nij->nj", weights[pending], surface.triangles[faces[pending]])
        tally.drawn += pending.size
    raise InvalidInputError(
        f"could not place {count:,} contacts: of {tally.drawn:,} candidates drawn, {tally.total:,} were rejected ({tally.breakdown()}), so (almost) none of the surface is admissible; "
        "give a smaller --edge-clearance, --finger-radius or --approach-length"
    )


def facet_areas(mesh: trimesh.Trimesh) -> np.ndarray:
    """The area of each planar facet the facet sampler draws from: (m,) float64."""
    table = facet_table(MeshSurface.from_mesh(mesh))
    cumulative = table.row_cumulative_area
    end = cumulative[table.row_start + table.row_count - 1]
    before = np.where(table.row_start > 0, cumulative[np.maximum(table.row_start - 1, 0)], 0.0)
    return 0.5 * (end - before)


def facet_sampler_advice(mesh: trimesh.Trimesh) -> str | None:
    """One line of advice when the facet sampler would crowd contacts onto a small part of the surface.

    The facet sampler gives every facet the same expected number of contacts
    (paper §7.2), so on a mesh whose facet areas vary widely (a scan, a fine
    or uneven triangulation) half the contacts land on the small facets.
    Returns None when the largest facet is at most
    ``constants.FACET_AREA_SPREAD_ADVICE`` times the smallest.
    """
    areas = facet_areas(mesh)
    spread = areas.max() / areas.min()
    if spread <= constants.FACET_AREA_SPREAD_ADVICE:
        return None
    smallest_half = np.sort(areas)[: len(areas) // 2].sum() / areas.sum()
    return (
        f"facet areas vary {spread:,.0f}-fold: the facet sampler puts the same share of contacts on every facet, "
        f"so half of them land on {smallest_half:.1%} of the surface; --sampler area samples uniformly by area "
        "(better for scanned or finely triangulated meshes)"
    )


def auto_sampler(mesh: trimesh.Trimesh) -> tuple[str, float]:
    """``--sampler auto``'s choice for ``mesh``, and why: ("facet" or "area", largest facet area / smallest).

    The paper's facet sampler when the largest planar facet is at most
    ``constants.AUTO_SAMPLER_FACET_SPREAD`` times the smallest, else
    area-uniform sampling (the facet sampler would crowd the contacts onto
    the small facets).
    """
    areas = facet_areas(mesh)
    spread = float(areas.max() / areas.min())
    return ("facet" if spread <= constants.AUTO_SAMPLER_FACET_SPREAD else "area"), spread


# --------------------------------------------------------------------------
# arguments


def _check_count(n) -> int:
    """``n`` as a Python int >= 1."""
    if isinstance(n, (bool, np.bool_)):
        raise InvalidInputError(f"n (number of contacts) must be an integer >= 1, got {n!r}")
    try:
        count = operator.index(n)
    except TypeError:
        raise InvalidInputError(
            f"n (number of contacts) must be an integer >= 1, got {n!r}"
        ) from None
    if count < 1:
        raise InvalidInputError(f"n (number of contacts) must be an integer >= 1, got {count}")
    if count > MAX_CONTACT_IDS:  # refused before any memory is taken for them
        raise InvalidInputError(
            f"n (number of contacts) must be at most {MAX_CONTACT_IDS:,} (contact ids are uint32), got {count:,}"
        )
    needed, available = count * constants.SAMPLING_BYTES_PER_CONTACT, available_memory()
    if available is not None and needed > available:  # refused, not left to the kernel's out-of-memory killer
        raise InvalidInputError(
            f"n = {count:,} contacts need about {needed / 1e9:.3g} GB to sample; this machine has "
            f"{available / 1e9:.3g} GB available: give a smaller n"
        )
    return count


def _as_generator(rng) -> np.random.Generator:
    """A numpy Generator from a Generator, an int seed or None (never the global state)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng()
    if isinstance(rng, (bool, np.bool_)) or not isinstance(rng, (int, np.integer)):
        raise InvalidInputError(
            f"rng must be a numpy.random.Generator, an int seed or None, got {type(rng).__name__}"
        )
    if rng < 0:
        raise InvalidInputError(f"rng seed must be >= 0, got {rng}")
    return np.random.default_rng(int(rng))
