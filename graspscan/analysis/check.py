"""``graspscan check``: which grasp of which file, the friction its run used, and what each test says.

``check`` takes a contacts file or a grasps file. A grasp is named by its four
contact ids, by its (lexicographic) rank among the C(n, 4) grasps of the
contacts, or, in a grasps file, by its place in best-first order (``best``: 0
is the largest margin, or the largest value of the column ``by`` names, as
``graspscan show --best``). The friction is the run's:
a grasps file and the contacts file ``enumerate`` writes beside it record mu.
``check_grasp`` then runs the paper's five tests (``filter``) and the exact
stage (``exact``) on that grasp.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..ranks import FINGERS, combinations_from_ranks, grasp_count
from ..constants import RECORDED_FRICTION_RTOL
from ..contacts import Contacts
from ..io.contacts_file import read_contacts, read_contacts_metadata
from ..errors import InvalidInputError, OutputError
from ..fingertips import GraspFingertips, closest_of_centres, fingertip_centres, grasp_fingertips
from ..validation import check_grasps, friction_coefficient
from ..codes import Verdict

__all__ = ["CheckResult", "CheckTarget", "check_grasp", "check_target", "overlapping_fingertips"]

_GRASP_COLUMNS = {"i", "j", "k", "l"}  # margin too, unless a --no-margin run


@dataclass(frozen=True, eq=False)
class CheckTarget:
    """One grasp to check.

    Parameters
    ----------
    contacts : Contacts
        The run's contacts.
    ids : tuple of 4 int
        The grasp's contact ids.
    run_mu : float or None
        The friction coefficient the file records (its run's), None if it
        records none (a text file, or contacts that ``sample`` wrote).
    place : str
        Where a grasp named by ``best`` stands ("best 0 of 1,000 by p_fc"), else ''.
    lengths : dict
        The fingertip lengths the file records (its run's, in the object's
        units: ``SamplingOptions`` field name -> value; a length it does not
        record is absent).
    """

    contacts: Contacts
    ids: tuple[int, int, int, int]
    run_mu: float | None
    place: str = ""
    lengths: dict = field(default_factory=dict)

    @property
    def finger_radius(self) -> float | None:
        return self.lengths.get("finger_radius")

    @property
    def max_span(self) -> float | None:
        return self.lengths.get("max_span")


def _is_grasps_file(path: Path) -> bool:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..io.metadata import parquet_file_problem

    if parquet_file_problem(path):  # never opened when it is no regular file (a fifo would block)
        return False
    try:
        return _GRASP_COLUMNS <= set(pq.read_schema(path).names)
    except (OSError, pa.ArrowException):
        return False  # a text file, or no Parquet: read_contacts says what is wrong


def _is_contacts_parquet(path: Path) -> bool:
    """Whether a Parquet file has a contacts table's columns (``io.contacts_file``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return {"x", "y", "z", "nx", "ny", "nz"} <= set(pq.read_schema(path).names)
    except (OSError, pa.ArrowException):
        return False


def check_target(
    path: str | os.PathLike, ids=None, *, rank: int | None = None, best: int | None = None, by: str | None = None
) -> CheckTarget:
    """The grasp that ``graspscan check`` is asked about.

    Parameters
    ----------
    path : path-like
        A contacts file (Parquet or text), or a grasps Parquet written by
        ``graspscan enumerate`` (its contacts are the ``.contacts.parquet``
        beside it).
    ids : sequence of 4 int, optional
        Contact ids, in any order.
    rank : int, optional
        The grasp of this lexicographic rank among the C(n, 4) grasps.
    best : int, optional
        Grasps file only: the grasp at this place in best-first order (0 =
        the largest margin, ties in row order).
    by : str, optional
        With ``best``: the numeric column to order by instead of the margin
        (``io.order``).

    Exactly one of ``ids``, ``rank`` and ``best`` names the grasp.

    Raises
    ------
    InvalidInputError
        Not exactly one of them, ids that are not 4 distinct contact ids, a
        rank or place out of range, ``best`` on a contacts file, ``by``
        without ``best`` or naming no numeric column of the file.
    ContactsError, OutputError
        The file (or the contacts file beside a grasps file) cannot be read.
    """
    path = Path(path)
    given = sum(x is not None for x in (ids, rank, best))
    if given != 1:
        raise InvalidInputError("name the grasp by four contact ids I J K L, by --rank R or by --best K (one of them)")
    if by is not None and best is None:
        raise InvalidInputError("--by orders the grasps for --best K: give --best K too")
    if _is_grasps_file(path):
        from ..io.readers import read_grasp_run

        run = read_grasp_run(path, by=by)
        contacts, run_mu = run.contacts, run.mu
        lengths = _recorded_lengths(run.metadata)
        if best is not None:
            row = run.row_at_place(best)
            from ..io.order import direction

            by, first = run.order_by, direction(run.order_by).split()[0]
            place = f"best {best:,} of {len(run.margins):,} by {by} (0 = {first}; {by} {run.order_value(row):.6g})"
            return CheckTarget(contacts, tuple(int(c) for c in run.ids[row]), run_mu, place if by else "", lengths=lengths)
    else:
        if best is not None:
            from ..io.metadata import parquet_file_problem

            problem = parquet_file_problem(path)  # no such file, a folder, empty, not Parquet, cut short: say that
            if problem:
                raise OutputError(f"{problem}; --best needs a grasps file (margins) written by graspscan enumerate")
            what = "the contacts file" if _is_contacts_parquet(path) else "the Parquet file (no columns i, j, k, l)"
            raise InvalidInputError(f"--best needs a grasps file (margins) written by graspscan enumerate, not {what} {path}")
        from ..io.pair import check_pair_beside

        check_pair_beside(path)  # a run's contacts file must still be its grasps file's
        contacts = read_contacts(path)
        recorded_metadata = read_contacts_metadata(path)
        recorded = recorded_metadata.get("mu")
        run_mu = float(recorded) if recorded is not None else None
        lengths = _recorded_lengths(recorded_metadata)
    n = len(contacts)
    if rank is not None:
        total = grasp_count(n)
        if not 0 <= rank < total:
            raise InvalidInputError(f"rank {rank} is out of range: {n} contacts have {total:,} grasps (ranks 0..{total - 1:,})")
        chosen = combinations_from_ranks(np.array([rank]), n)[0]
        return CheckTarget(contacts, tuple(int(c) for c in chosen), run_mu, lengths=lengths)
    chosen = [int(c) for c in ids]
    if len(chosen) != FINGERS or len(set(chosen)) != FINGERS or min(chosen) < 0 or max(chosen) >= n:
        raise InvalidInputError(f"contact ids must be 4 distinct ids in 0..{n - 1}, got {chosen}")
    return CheckTarget(contacts, tuple(chosen), run_mu, lengths=lengths)


def _recorded_lengths(metadata: dict) -> dict[str, float]:
    """The fingertip lengths a file's metadata records (object units), by ``SamplingOptions`` field name."""
    from ..record.lengths import length_fields
    from ..record.parts import SamplingOptions

    keys = {item.name: item.metadata["recorded"].key for item in fields(SamplingOptions)}
    recorded = {name: metadata.get(keys[name]) for name, rule in length_fields(SamplingOptions).items() if rule.fingertips}
    return {name: float(value) for name, value in recorded.items() if value is not None}


def overlapping_fingertips(points: np.ndarray, normals: np.ndarray, ids, radius: float) -> tuple[tuple[int, int, float], ...]:
    """The pairs of a grasp's fingertips of radius ``radius`` that overlap: centres ``p - R n`` closer than 2R.

    The rule the chunk worker applies (``filter.fingers.close_pairs``):
    fingertips whose centres are exactly 2R apart touch and fit. Each pair
    is (id a, id b, the distance between their fingertip centres), a < b in
    the order of ``ids``.

    Parameters
    ----------
    points, normals : (n, 3) float
        The run's contacts and their unit inward normals.
    ids : sequence of 4 int
    radius : float
    """
    chosen = list(ids)
    centres = fingertip_centres(np.asarray(points)[chosen], np.asarray(normals)[chosen], radius)
    pairs = []
    for a in range(FINGERS):
        for b in range(a + 1, FINGERS):
            distance = float(np.linalg.norm(centres[a] - centres[b]))
            if distance < 2.0 * radius:
                pairs.append((int(chosen[a]), int(chosen[b]), distance))
    return tuple(pairs)


@dataclass(frozen=True)
class CheckResult:
    """What ``graspscan check`` found about one grasp.

    Parameters
    ----------
    ids : tuple of 4 int
        The grasp's contact ids.
    mu : float
        The friction coefficient the grasp was checked with.
    run_mu : float or None
        The one its file records (None if it records none).
    tests : tuple of (str, bool)
        The paper's five tests in order (force space, then the torque space
        about each contact) and whether each passes.
    margin : float
        The exact stage's margin.
    verdict : int
        The exact stage's code (``Verdict.FORCE_CLOSURE``, ``Verdict.NOT_FORCE_CLOSURE``
        or ``Verdict.UNDECIDED``).
    place : str
        Where a grasp named by ``best`` stands in its file (``CheckTarget.place``), else ''.
    finger_radius : float or None
        The run's fingertip radius (None: the run had none).
    overlapping : tuple of (int, int, float)
        With a radius: the pairs of contacts whose fingertip centres are
        closer than twice it, with that distance (``overlapping_fingertips``);
        a run with that radius skips such a grasp (``rejected_fingers``).
    fingertips : GraspFingertips or None
        The grasp's fingertip centres, approach directions and span
        (``fingertips.grasp_fingertips``, K = 1; the centres are the contacts
        without a radius).
    skips : tuple of (str, str)
        Each of the run's lengths that skips this grasp (its radius, its
        largest span, its least spacing, ...): the count it goes to and
        why (``record.lengths.fingertip_skips``); empty: the run tests it.
    """

    ids: tuple[int, int, int, int]
    mu: float
    run_mu: float | None
    tests: tuple[tuple[str, bool], ...]
    margin: float
    verdict: int
    place: str = ""
    finger_radius: float | None = None
    overlapping: tuple[tuple[int, int, float], ...] = ()
    fingertips: GraspFingertips | None = None
    skips: tuple[tuple[str, str], ...] = ()

    @property
    def runs_mu(self) -> bool:
        """The grasp was checked with its run's friction."""
        return self.run_mu is not None and self.mu == self.run_mu

    @property
    def differs_from_run(self) -> bool:
        """Another friction than the run's was asked for."""
        return self.run_mu is not None and not math.isclose(self.mu, self.run_mu, rel_tol=RECORDED_FRICTION_RTOL)

    @property
    def filter_passes(self) -> bool:
        """Every one of the five tests passes: the filter sends the grasp to the exact stage."""
        return all(passed for _, passed in self.tests)

    @property
    def force_closure(self) -> bool:
        """The exact stage proves the grasp force closure."""

        return self.verdict == Verdict.FORCE_CLOSURE

    @property
    def undecided(self) -> bool:
        """float64 proves neither force closure nor its absence (``exact.certificate``)."""

        return self.verdict == Verdict.UNDECIDED

    @property
    def unsound(self) -> bool:
        """The filter rejects a grasp the exact stage proves force closure (a soundness bug)."""
        return not self.filter_passes and self.force_closure


def check_grasp(
    path: str | os.PathLike,
    ids=None,
    *,
    rank: int | None = None,
    best: int | None = None,
    mu: float | None = None,
    friction_angle: float | None = None,
    by: str | None = None,
) -> CheckResult:
    """``graspscan check``: one grasp's five test outcomes, exact margin and verdict.

    Parameters
    ----------
    path, ids, rank, best, by
        The grasp, as ``check_target`` names it.
    mu, friction_angle : float, optional
        The friction to check it with (``validation.friction_coefficient``);
        default the run's, else the paper's 10 degrees.

    Raises
    ------
    InvalidInputError, ContactsError, OutputError
        As ``check_target``, or a friction out of range.
    OptionConflictError
        Both ``mu`` and ``friction_angle``.
    """
    from ..exact import decide
    from ..filter import five_test_outcomes

    target = check_target(path, ids, rank=rank, best=best, by=by)
    given = mu is not None or friction_angle is not None
    friction = friction_coefficient(mu, friction_angle) if given or target.run_mu is None else target.run_mu
    chosen = list(target.ids)
    points, normals, _ = check_grasps(target.contacts.points[chosen], target.contacts.normals[chosen])  # scale-free
    outcomes = five_test_outcomes(points[0], normals[0], friction)
    decided = decide(points, normals, friction)
    names = ["force space (§4)"] + [f"torque space about contact {c} (§5)" for c in chosen]
    radius = target.finger_radius
    overlapping = () if radius is None else overlapping_fingertips(
        target.contacts.points, target.contacts.normals, target.ids, radius
    )
    tips = grasp_fingertips(target.contacts.points[chosen][None], target.contacts.normals[chosen][None], radius)
    from ..record.lengths import fingertip_skips
    from ..record.parts import SamplingOptions

    return CheckResult(
        target.ids, friction, target.run_mu, tuple(zip(names, outcomes)), float(decided.margin[0]), int(decided.verdict[0]),
        target.place, radius, overlapping, tips,
        fingertip_skips(SamplingOptions, target.lengths, float(closest_of_centres(tips.centres)[0]), float(tips.span[0])),
    )
