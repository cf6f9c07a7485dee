"""``graspscan verify``: re-check every certificate of a grasps file against its contacts.

A file written with ``enumerate --certificates`` carries, for each row, the
12 float64 forces that prove it force closure (``exact.certificate``). This
module reads the rows in record batches (memory bounded by one batch) and
checks each proof with ``exact.certificate``'s plain numpy checks (those of
``verify_certificates``, which know nothing of how the forces were found)
against the contacts file beside it. A row's margin is a proved lower
bound: it must be at most what the row's proof proves. A
``--critical-friction`` file has its mu_min brackets re-proved, of every row
when that takes seconds, else of a sample drawn afresh on each call.

The file is evidence, not authority. The friction is the one the user
states (``mu`` or ``friction_angle``); without one, the run's, which the
file's mu, its friction angle and its contacts file must all agree on.
``io.readers.GraspFile`` refuses a file whose metadata, counts, rows and
contacts contradict each other, or whose columns are not of their schema's
types; a row repeated (or out of rank order) is refused too.
"""

from __future__ import annotations

import math
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..constants import RECORDED_FRICTION_RTOL, tol_exact
from ..errors import InvalidInputError, OutputError
from ..exact.certificate import proved_bounds
from ..io.readers import GraspFile, grasp_ids, rank_order_problem
from ..ranks import FINGERS
from ..validation import friction_coefficient
from ..codes import Verdict

#: Rows checked per record batch.
VERIFY_BATCH_ROWS = 65_536

#: A ``--critical-friction`` file has each row's mu_min bracket re-proved
#: from scratch (the compiled exact stage at mu_min and just below it, about
#: 0.1 ms a row, Clarabel for what it leaves): every row up to this many (a
#: few seconds), ...
VERIFY_CRITICAL_ALL_ROWS = 50_000

#: ... else this many rows, drawn afresh on each call (the seed is reported,
#: so the same rows can be drawn again).
VERIFY_CRITICAL_SAMPLE = 20_000


@dataclass
class Failure:
    """One row whose certificate does not prove force closure (``row``: its place in the file, from 0)."""

    row: int
    ids: tuple[int, int, int, int]
    reason: str


@dataclass
class VerifyReport:
    """What ``verify_file`` found: ``rows`` checked, the ``failures`` among them (first ``limit``), their count.

    ``rows`` counts the rows that claim force closure: all of a grasps file's,
    those with verdict 1 in a labelled (``--all-grasps``) file. ``mu`` is the
    friction the proofs were checked under, ``run_mu`` the one the run
    recorded.
    """

    path: Path
    mu: float = math.nan
    run_mu: float = math.nan
    rows: int = 0
    failed: int = 0
    failures: list[Failure] = field(default_factory=list)
    #: ``--critical-friction`` files: rows whose mu_min bracket was re-proved, of ``critical_of`` rows, and the
    #: seed they were drawn with (None: every row).
    critical_rows: int = 0
    critical_of: int = 0
    critical_seed: int | None = None
    #: Rows whose margin was held to what their proof proves (at the run's friction).
    margins_checked: int = 0

    @property
    def ok(self) -> bool:
        return self.failed == 0

    @property
    def runs_mu(self) -> bool:
        """The proofs were checked under the run's own friction."""
        return math.isclose(self.mu, self.run_mu, rel_tol=RECORDED_FRICTION_RTOL)


def verify_file(
    path: str | os.PathLike, limit: int = 20, *, mu: float | None = None, friction_angle: float | None = None,
    all_rows: bool = False, seed: int | None = None,
) -> VerifyReport:
    """Re-check every row of a ``--certificates`` grasps file: its proof, and the margin it records.

    Under the run's friction, a row's margin (a proved lower bound) must be
    at most what its proof proves, t_lo / mu, to ``tol_exact.margin_record``
    (the float32 it is written as); a margin beyond it fails the row.

    Parameters
    ----------
    path : path-like
        A grasps Parquet written by ``graspscan enumerate --certificates``.
    limit : int
        Failures kept in the report (all are counted).
    mu, friction_angle : float, optional
        The friction to check the proofs under (``validation.friction_coefficient``);
        default the run's.
    all_rows : bool
        A ``--critical-friction`` file: re-prove the mu_min bracket of every
        row; by default of every row up to ``VERIFY_CRITICAL_ALL_ROWS``, else
        of ``VERIFY_CRITICAL_SAMPLE`` rows drawn afresh (``seed``).
    seed : int, optional
        The seed those rows are drawn with (default: a fresh one, in the
        report's ``critical_seed``).

    Returns
    -------
    VerifyReport

    Raises
    ------
    OutputError
        Not a graspscan file, one that contradicts itself or is not of the
        schema (``io.readers.GraspFile``), no ``forces`` column, a grasp twice.
    InvalidInputError, OptionConflictError
        A friction out of range, or both ``mu`` and ``friction_angle``.
    ContactsError
        The contacts file beside it is missing or malformed.
    """
    path = Path(path)
    stated = mu is not None or friction_angle is not None
    friction = friction_coefficient(mu, friction_angle) if stated else None
    grasps = GraspFile(path)
    critical = "mu_min" in grasps.names
    if "forces" not in grasps.names and not critical:
        raise OutputError(f"{path} holds no certificates (write it with graspscan enumerate --certificates)")
    run_mu = float(grasps.metadata["mu"])
    contacts = grasps.contacts
    report = VerifyReport(path, mu=run_mu if friction is None else friction, run_mu=run_mu)
    if "forces" not in grasps.names:
        _verify_critical(grasps, report, limit, all_rows, seed)
        return report
    labelled = "verdict" in grasps.names  # --all-grasps: only the rows it calls force closure claim a proof
    margins = "margin" in grasps.names and report.runs_mu  # a margin is the run's friction's
    columns = ["i", "j", "k", "l", "forces"] + (["verdict"] if labelled else []) + (["margin"] if margins else [])
    first_row, previous = 0, None
    for batch in grasps.batches(VERIFY_BATCH_ROWS, columns):
        ids = grasp_ids(batch)  # not checked against the contacts: a bad id is a failed row
        problem = rank_order_problem(ids, previous, first_row)
        if problem:
            raise OutputError(f"{path.name}: {problem}")
        forces, reasons = _forces(batch.column("forces")), np.full(len(ids), "", dtype=object)
        bad_ids = (ids < 0).any(axis=1) | (ids >= len(contacts)).any(axis=1) | (np.diff(ids, axis=1) <= 0).any(axis=1)
        reasons[bad_ids] = f"contact ids not increasing in 0..{len(contacts) - 1}"
        claimed = np.ones(len(ids), dtype=bool)
        if labelled:
            claimed = batch.column("verdict").to_numpy(zero_copy_only=False) == Verdict.FORCE_CLOSURE
        good = np.flatnonzero(~bad_ids & claimed)
        proved = ~claimed & ~bad_ids  # a labelled row that claims no force closure has nothing to prove
        if good.size:
            picked = ids[good]
            ranked, t_lo = proved_bounds(contacts.points[picked], contacts.normals[picked], report.mu, forces[good])
            proved[good] = ranked & (t_lo > report.mu * tol_exact.margin)  # as ``verify_certificates``
        reasons[~proved & ~bad_ids] = "the forces do not prove force closure"
        if margins and good.size:
            recorded = batch.column("margin").to_numpy(zero_copy_only=False)[good].astype(np.float64)
            most = t_lo / report.mu * (1 + tol_exact.margin_record)
            beyond = proved[good] & ~(recorded <= most)
            for offset, row in zip(np.flatnonzero(beyond), good[beyond]):
                reasons[row] = (f"margin {recorded[offset]:.9g} is more than its proof proves "
                                f"({t_lo[offset] / report.mu:.9g})")
            proved[good[beyond]] = False
            report.margins_checked += int(good.size)
        for offset in np.flatnonzero(~proved):
            if len(report.failures) < limit:
                row = first_row + int(offset)  # the file's row, whatever the rows before claimed
                report.failures.append(Failure(row, tuple(int(c) for c in ids[offset]), reasons[offset]))
        report.failed += int(np.count_nonzero(~proved))
        report.rows += int(np.count_nonzero(claimed))
        first_row += len(ids)
        previous = ids[-1] if len(ids) else previous
    if critical:
        _verify_critical(grasps, report, limit, all_rows, seed)
    return report


def critical_rows_to_check(total: int, all_rows: bool, seed: int | None) -> tuple[np.ndarray, int | None]:
    """The rows whose mu_min bracket ``verify`` re-proves, ascending, and the seed they were drawn with.

    Every row when asked (``all_rows``) or when there are at most
    ``VERIFY_CRITICAL_ALL_ROWS`` (seed None); else ``VERIFY_CRITICAL_SAMPLE``
    rows drawn with ``seed``, a fresh one when None, so each call checks
    other rows: a forged mu_min anywhere is found sooner or later.
    """
    if all_rows or total <= VERIFY_CRITICAL_ALL_ROWS:
        return np.arange(total), None
    if seed is None:
        seed = secrets.randbits(63)
    if not 0 <= seed < 2**63:
        raise InvalidInputError(f"--seed must be in 0..2**63 - 1, got {seed}")
    return np.sort(np.random.default_rng(seed).choice(total, VERIFY_CRITICAL_SAMPLE, replace=False)), seed


def _verify_critical(grasps: GraspFile, report: VerifyReport, limit: int, all_rows: bool, seed: int | None) -> None:
    """Re-prove the mu_min bracket of the rows ``critical_rows_to_check`` picks (``critical_proofs``)."""
    total, contacts = int(grasps.metadata["rows"]), grasps.contacts
    chosen, report.critical_seed = critical_rows_to_check(total, all_rows, seed)
    run_mu = float(grasps.metadata["mu"])
    report.critical_of = total
    first_row, previous = 0, None
    for batch in grasps.batches(VERIFY_BATCH_ROWS, ["i", "j", "k", "l", "mu_min", "mu_min_bracketed"]):
        ids = grasp_ids(batch)
        problem = rank_order_problem(ids, previous, first_row)
        if problem:
            raise OutputError(f"{report.path.name}: {problem}")
        rows = chosen[(chosen >= first_row) & (chosen < first_row + len(ids))] - first_row
        picked = ids[rows]
        bad = (picked < 0).any(axis=1) | (picked >= len(contacts)).any(axis=1) | (np.diff(picked, axis=1) <= 0).any(axis=1)
        mu_min = batch.column("mu_min").to_numpy(zero_copy_only=False)[rows].astype(np.float64)
        bracketed = batch.column("mu_min_bracketed").to_numpy(zero_copy_only=False)[rows].astype(bool)
        upper, lower = np.zeros(len(rows), dtype=bool), np.zeros(len(rows), dtype=bool)
        with np.errstate(invalid="ignore"):  # NaN is no friction
            friction = (mu_min > 0) & (mu_min <= run_mu * (1 + tol_exact.margin_record))
        good = np.flatnonzero(~bad & friction)
        if good.size:
            safe = picked[good]
            upper[good], lower[good] = critical_proofs(contacts.points[safe], contacts.normals[safe], mu_min[good], bracketed[good])
        for offset in np.flatnonzero(~(upper & lower)):
            what = (
                f"contact ids not increasing in 0..{len(contacts) - 1}" if bad[offset]
                else f"mu_min {float(mu_min[offset]):.9g} is not a friction in (0, the run's mu {run_mu:.9g}]"
                if not friction[offset]
                else f"mu_min {float(mu_min[offset]):.9g} is not proved force closure" if not upper[offset]
                else f"not force closure is not proved at mu_min (1 - w) below mu_min {float(mu_min[offset]):.9g}"
            )
            if len(report.failures) < limit:
                report.failures.append(Failure(first_row + int(rows[offset]), tuple(int(c) for c in picked[offset]), what))
        report.failed += int(np.count_nonzero(~(upper & lower)))
        report.critical_rows += len(rows)
        first_row += len(ids)
        previous = ids[-1] if len(ids) else previous


def critical_proofs(points, normals, mu_min, bracketed) -> tuple[np.ndarray, np.ndarray]:
    """Each row's critical-friction bracket re-proved: force closure at mu_min, not at fl(mu_min (1 - w)).

    The compiled exact stage decides each grasp at its own friction
    (``exact.each_mu.verdicts_each_mu``: its proofs, Clarabel for what the
    kernel leaves); a row it does not prove is tried again from scratch by
    Clarabel (``exact.critical.proved_ends``, its upper end checked by
    ``verify_certificates``), so only what neither proves fails.

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
    mu_min : (K,) float64
        Each > 0.
    bracketed : (K,) bool
        Rows whose lower end is claimed.

    Returns
    -------
    upper, lower : (K,) bool
        Force closure proved at mu_min; not force closure proved at the
        lower end (True where not claimed).
    """
    from ..codes import Verdict
    from ..exact.critical import lower_end, proved_ends
    from ..exact.each_mu import verdicts_each_mu
    from ..validation import check_grasps

    p, n, _ = check_grasps(points, normals)
    bracketed = np.asarray(bracketed, dtype=bool)
    upper = verdicts_each_mu(p, n, mu_min) == Verdict.FORCE_CLOSURE
    lower = ~bracketed
    if bracketed.any():
        claimed = np.flatnonzero(bracketed)
        lower[claimed] = verdicts_each_mu(p[claimed], n[claimed], lower_end(mu_min[claimed])) == Verdict.NOT_FORCE_CLOSURE
    again = np.flatnonzero(~(upper & lower))
    if again.size:
        upper[again], lower[again] = proved_ends(points[again], normals[again], mu_min[again], bracketed[again])
    return upper, lower


def _forces(column: pa.Array) -> np.ndarray:
    """(m, 12) float64 from the ``forces`` column, fixed_size_list<double>[12] (NaN rows for nulls)."""
    column = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    if column.null_count:
        forces = np.full((len(column), 3 * FINGERS), np.nan)
        for row, item in enumerate(column.to_pylist()):
            if item is not None:
                forces[row] = [np.nan if value is None else value for value in item]
        return forces
    values = column.flatten().to_numpy(zero_copy_only=False).astype(np.float64)
    return values.reshape(-1, 3 * FINGERS)
