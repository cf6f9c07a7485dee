"""The grasps Parquet's rows: their schema (``docs/usage.md``, output files), and a chunk's rows as a record batch.

A grasps file holds one row per force-closure grasp: its four contact ids
``i < j < k < l`` (rows of the contacts file beside it), its ``margin``, and
optionally its certificate (``forces``) and, for labelled runs, the filter's
``reason`` and the exact stage's ``verdict``. The run's JSON metadata is the
file's key-value metadata under ``METADATA_KEY`` (``metadata``).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from ..contacts import contact_id_dtype
from ..ranks import FINGERS

__all__ = ["FORCES_TYPE", "ID_COLUMNS", "METADATA_KEY", "grasp_schema", "record_batch"]

#: The key of the JSON metadata in a graspscan Parquet file (grasps and contacts alike).
METADATA_KEY = "graspscan"

#: The contact id columns of a grasp row, finger by finger.
ID_COLUMNS = ("i", "j", "k", "l")

#: The certificate column: the 12 float64 forces (contact frames, normal
#: component first, contact by contact) that prove a row force closure.
FORCES_TYPE = pa.list_(pa.float64(), 12)


def grasp_schema(
    n: int, margin: bool = True, certificates: bool = False, labelled: bool = False, critical_friction: bool = False
) -> pa.Schema:
    """The grasps file's rows: contact ids (``contacts.contact_id_dtype``), margin, and optionally forces.

    Labelled rows (``--all-grasps``, ``--sample-rejected``) add ``reason``
    (int8, the filter's code, ``codes.Reason``) and ``verdict`` (int8, ``codes.Verdict``);
    their margin is NaN where the exact test did not run. ``critical_friction``
    adds ``mu_min`` (float32: force closure proved at it, and where
    ``mu_min_bracketed`` (bool), not force closure at fl(mu_min (1 - w)),
    ``exact.critical``).
    """
    index_type = pa.from_numpy_dtype(contact_id_dtype(n))
    fields = [(name, index_type) for name in ID_COLUMNS]
    fields += [("margin", pa.float32())] if margin else []
    fields += [("forces", FORCES_TYPE)] if certificates else []
    fields += [("reason", pa.int8()), ("verdict", pa.int8())] if labelled else []
    fields += [("mu_min", pa.float32()), ("mu_min_bracketed", pa.bool_())] if critical_friction else []
    return pa.schema(fields)


def record_batch(result, schema: pa.Schema) -> pa.RecordBatch:
    """A chunk's rows as a record batch of ``schema``.

    Parameters
    ----------
    result : run.chunk.ChunkResult
        ``combinations`` (m, 4) int, ``margins`` (m,) float32, and the
        optional columns the schema has: ``forces`` (m, 12) float64,
        ``reasons`` and ``verdicts`` (m,) int8.
    schema : pyarrow.Schema
        ``grasp_schema``'s.
    """
    index_dtype = schema.field("i").type.to_pandas_dtype()
    columns = [pa.array(result.combinations[:, c].astype(index_dtype)) for c in range(FINGERS)]
    if "margin" in schema.names:
        columns.append(pa.array(result.margins))
    if "forces" in schema.names:
        forces = np.ascontiguousarray(result.forces, dtype=np.float64).reshape(-1)
        columns.append(pa.FixedSizeListArray.from_arrays(pa.array(forces), 12))
    if "reason" in schema.names:
        columns += [pa.array(result.reasons), pa.array(result.verdicts)]
    if "mu_min" in schema.names:
        columns += [pa.array(result.mu_min, type=pa.float32()), pa.array(result.mu_min_bracketed, type=pa.bool_())]
    return pa.RecordBatch.from_arrays(columns, schema=schema)
