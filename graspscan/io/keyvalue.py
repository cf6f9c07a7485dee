"""The ``graspscan`` JSON of a Parquet file, where every reader looks for it.

A Parquet file written through Arrow keeps metadata in two places: the
footer's key-value metadata (``pq.ParquetFile(f).metadata.metadata``) and
the Arrow schema serialized under ``ARROW:schema`` in that same footer
(``pq.read_table(f).schema.metadata``, ``pq.read_schema(f).metadata``,
pandas, polars). graspscan writes its JSON to both; its readers read the
footer's (``footer_text``) and refuse a file whose Arrow schema carries
another text: an edited or spliced file, whichever copy is the real one.

A file written in one go (``pq.write_table`` of a table whose schema
carries the JSON) gets both copies from Arrow. A file written row group by
row group learns its metadata at the end (counts, times), after the Arrow
schema went into the footer: ``footer_entries`` gives the two entries to add
before it is closed (the later entry replaces the first).
"""

from __future__ import annotations

import base64

import pyarrow as pa
import pyarrow.parquet as pq

from .schema import METADATA_KEY

__all__ = ["ARROW_SCHEMA_KEY", "footer_entries", "footer_text", "metadata_disagreement"]

#: The footer key under which Arrow keeps the serialized Arrow schema.
ARROW_SCHEMA_KEY = "ARROW:schema"


def footer_entries(schema: pa.Schema, text: str) -> dict[str, str]:
    """Footer entries that record ``text`` under ``graspscan`` both in the footer and in the Arrow schema.

    For ``pq.ParquetWriter.add_key_value_metadata`` before ``close``.
    ``schema`` is the one the writer was opened with.
    """
    with_text = schema.with_metadata({**(schema.metadata or {}), METADATA_KEY: text})
    serialized = base64.b64encode(with_text.serialize().to_pybytes()).decode("ascii")
    return {METADATA_KEY: text, ARROW_SCHEMA_KEY: serialized}


def metadata_disagreement(parquet: pq.ParquetFile) -> str:
    """What is wrong when the file's Arrow schema carries another ``graspscan`` text than its footer ('' if nothing).

    A file whose Arrow schema carries none (written before graspscan put it
    there, or by a tool that keeps only the footer) is read from its footer.
    """
    footer = (parquet.metadata.metadata or {}).get(METADATA_KEY.encode())
    schema = (parquet.schema_arrow.metadata or {}).get(METADATA_KEY.encode())
    if schema is None or schema == footer:
        return ""
    if footer is None:
        return "its Arrow schema carries graspscan metadata but its Parquet footer none"
    return "its graspscan metadata in the Arrow schema and in the Parquet footer differ (the file was changed)"


def footer_text(parquet: pq.ParquetFile) -> bytes | None:
    """The ``graspscan`` text of the file's footer (None if it has none)."""
    return (parquet.metadata.metadata or {}).get(METADATA_KEY.encode())
