"""The run's JSON metadata where readers look: the Arrow schema as well as the Parquet footer, and the two agree."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.errors import ContactsError
from graspscan.io.contacts_file import read_contacts_metadata
from graspscan.io.metadata import read_run_metadata
from graspscan.io.paths import contacts_path_for
from tests.common import BOX, invoke, one_error_line


@pytest.fixture(scope="module")
def run_pair(tmp_path_factory) -> Path:
    """A small box run and a quality file of it."""
    out = tmp_path_factory.mktemp("metadata") / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 16, "--seed", 2, "--chunk-size", 20, "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    result = invoke("quality", out, "--top", 3, "--workers", 1)
    assert result.exit_code == 0, result.output
    return out


def footer(path: Path) -> bytes:
    return pq.ParquetFile(path).metadata.metadata[b"graspscan"]


@pytest.mark.parametrize("name", ["box.parquet", "box.contacts.parquet", "box.quality.parquet", "box.quality.contacts.parquet"])
def test_every_file_with_rows_carries_its_metadata_in_the_arrow_schema(run_pair, name):
    """pq.read_table(f).schema.metadata and pq.read_schema(f).metadata hold the footer's graspscan JSON."""
    path = run_pair.with_name(name)
    recorded = footer(path)
    assert pq.read_table(path).schema.metadata[b"graspscan"] == recorded
    assert pq.read_schema(path).metadata[b"graspscan"] == recorded
    assert json.loads(recorded)["mu"] == pytest.approx(0.17632698070846498)


def test_the_grasps_file_keeps_its_column_types(run_pair):
    """The Arrow schema written with the metadata is the rows' schema: uint16 ids, float32 margins."""
    schema = pq.read_schema(run_pair)
    assert [(f.name, str(f.type)) for f in schema] == [
        ("i", "uint16"), ("j", "uint16"), ("k", "uint16"), ("l", "uint16"), ("margin", "float")
    ]


def rewrite(source: Path, target: Path, schema_text: bytes | None, footer_text: bytes | None) -> Path:
    """``source``'s rows at ``target`` with the given graspscan texts in the Arrow schema and in the footer."""
    table = pq.read_table(source).replace_schema_metadata(None)
    schema = table.schema if schema_text is None else table.schema.with_metadata({b"graspscan": schema_text})
    writer = pq.ParquetWriter(target, schema)
    writer.write_table(table.cast(schema))
    if footer_text is not None:
        writer.add_key_value_metadata({"graspscan": footer_text.decode()})
    writer.close()
    return target


def test_a_grasps_file_whose_schema_and_footer_metadata_differ_is_refused(run_pair, tmp_path):
    """Either copy may be the edited one: the file is refused in one line, not read from the footer alone."""
    real = footer(run_pair)
    edited = json.dumps({**json.loads(real), "mu": 1.0}, sort_keys=True).encode()
    path = rewrite(run_pair, tmp_path / "edited.parquet", schema_text=edited, footer_text=real)
    shutil.copy(contacts_path_for(run_pair), contacts_path_for(path))
    one_error_line(invoke("info", path), "edited.parquet", "not trusted", "Arrow schema", "differ")
    one_error_line(invoke("verify", path), "not trusted")


def test_a_file_with_its_metadata_in_the_footer_only_still_reads(run_pair, tmp_path):
    """Files written before the Arrow schema carried the metadata: read from their footer as before."""
    path = rewrite(run_pair, tmp_path / "old.parquet", schema_text=None, footer_text=footer(run_pair))
    shutil.copy(contacts_path_for(run_pair), contacts_path_for(path))
    assert pq.read_schema(path).metadata is None
    assert read_run_metadata(path)["counts"] == json.loads(footer(run_pair))["counts"]
    assert invoke("info", path).exit_code == 0


def test_a_contacts_file_whose_schema_and_footer_metadata_differ_is_refused(run_pair, tmp_path):
    contacts = contacts_path_for(run_pair)
    real = footer(contacts)
    path = rewrite(contacts, tmp_path / "c.parquet", schema_text=real.replace(b"\"n\": 16", b"\"n\": 17"), footer_text=real)
    with pytest.raises(ContactsError, match="not trusted"):
        read_contacts_metadata(path)
    assert read_contacts_metadata(rewrite(contacts, tmp_path / "d.parquet", None, real)) == json.loads(real)


def test_the_footer_entries_replace_the_arrow_schema_the_writer_opened_with(tmp_path):
    """A file written batch by batch learns its metadata last: the entries added before close put it in both places."""
    from graspscan.io.keyvalue import footer_entries

    schema = pa.schema([("a", pa.int32()), ("forces", pa.list_(pa.float64(), 12))])
    writer = pq.ParquetWriter(tmp_path / "f.parquet", schema)
    writer.write_batch(pa.record_batch([pa.array([1]), pa.array([[0.5] * 12], schema.field("forces").type)], schema=schema))
    writer.add_key_value_metadata(footer_entries(schema, '{"x": 1}'))
    writer.close()
    read = pq.read_schema(tmp_path / "f.parquet")
    assert read.metadata == {b"graspscan": b'{"x": 1}'} and pa.types.is_fixed_size_list(read.field("forces").type)
