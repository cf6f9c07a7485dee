"""The best-first order every command shares: largest first (mu_min smallest), ties in row order, NaN last."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from graspscan.errors import InvalidInputError
from graspscan.io.order import best_first, numeric_columns, order_column


def test_largest_first_ties_in_row_order_nan_last():
    values = np.array([0.2, np.nan, 0.5, 0.2, 0.7])
    assert best_first(values).tolist() == [4, 2, 0, 3, 1]
    assert best_first(pa.chunked_array([pa.array(values, type=pa.float32())])).tolist() == [4, 2, 0, 3, 1]
    assert best_first(values, "mu_min").tolist() == [0, 3, 2, 4, 1]


def test_order_column_defaults_to_the_margin_and_refuses_a_missing_one():
    schema = pa.schema([("i", pa.uint16()), ("j", pa.uint16()), ("k", pa.uint16()), ("l", pa.uint16()),
                        ("margin", pa.float32()), ("forces", pa.list_(pa.float64(), 12)), ("p_fc", pa.float64())])
    assert numeric_columns(schema) == ["margin", "p_fc"]
    assert order_column(schema, None, "a.parquet") == "margin"
    assert order_column(schema, "p_fc", "a.parquet") == "p_fc"
    assert order_column(schema.remove(4), None, "a.parquet") is None  # a --no-margin run: row order
    for missing in ("mu_min", "forces", "i"):
        with pytest.raises(InvalidInputError, match=f"--by {missing}: a.parquet has no numeric column .*margin, p_fc"):
            order_column(schema, missing, "a.parquet")
