"""Best-first order of a grasps file's rows by one of its numeric columns.

``show --best``, ``check --best``, ``export --by`` and ``quality --top`` all
order rows here: ``order_column`` names the column (the margin by default;
any other numeric column the file has with ``--by``) and refuses one the file
does not have, listing those it has; ``best_first`` sorts by it, best first:
largest first, but smallest first for the columns where less is better
(``SMALLEST_FIRST``: ``mu_min``, the friction a grasp needs, and a hand's
misses); ties in row
order, NaN (a value never computed) last.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from ..errors import InvalidInputError
from .schema import ID_COLUMNS

__all__ = ["DEFAULT_ORDER", "SMALLEST_FIRST", "best_first", "direction", "numeric_columns", "order_column"]

#: The column rows are ordered by when no other is asked for.
DEFAULT_ORDER = "margin"

#: Columns whose best value is the smallest: ``mu_min``, the least friction
#: coefficient at which the grasp is force closure, and how far a hand's pose
#: is from its contacts (``hand_error``, ``hand_pad_angle``, ``hand_penetration``).
SMALLEST_FIRST = frozenset({"mu_min", "hand_error", "hand_pad_angle", "hand_penetration"})


def numeric_columns(schema: pa.Schema) -> list[str]:
    """The file's scalar integer and float columns, in file order, but the contact ids i, j, k, l."""
    return [
        field.name for field in schema
        if field.name not in ID_COLUMNS and (pa.types.is_integer(field.type) or pa.types.is_floating(field.type))
    ]


def order_column(schema: pa.Schema, by: str | None, source) -> str | None:
    """The column to order ``source``'s rows by: ``by``, else the margin (None: a file without margins).

    Raises
    ------
    InvalidInputError
        ``by`` is not a numeric column of the file (the message lists those it has).
    """
    if by is None:
        return DEFAULT_ORDER if DEFAULT_ORDER in schema.names else None
    columns = numeric_columns(schema)
    if by not in columns:
        has = ", ".join(columns) if columns else "none"
        raise InvalidInputError(f"--by {by}: {source} has no numeric column {by!r} (its numeric columns: {has})")
    return by


def best_first(values, column: str | None = None) -> np.ndarray:
    """(K,) int64 row indices by ``values`` (an array or Arrow column), best first, ties in row order, NaN last.

    Best is the largest value, or the smallest for a ``column`` in ``SMALLEST_FIRST``.
    """
    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        values = values.to_numpy(zero_copy_only=False)
    values = np.asarray(values, dtype=np.float64)
    key = values if column in SMALLEST_FIRST else -values
    return np.argsort(key, kind="stable")  # -NaN is NaN: numpy puts it last either way


def direction(column: str | None) -> str:
    """How ``best_first`` orders ``column``, in words: "largest first" or "smallest first"."""
    return "smallest first" if column in SMALLEST_FIRST else "largest first"
