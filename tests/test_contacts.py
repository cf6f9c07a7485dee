"""The Contacts dataclass and its Parquet and text files."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.contacts import Contacts, contact_id_dtype
from graspscan.io import contacts_file as contacts_module
from graspscan.io.contacts_file import CONTACT_COLUMNS, read_contacts, write_contacts_parquet, write_contacts_text
from graspscan.errors import ContactsError, InvalidInputError, OutputError


def random_contacts(n: int, seed: int = 0, faces: bool = True) -> Contacts:
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Contacts(rng.normal(size=(n, 3)), normals, rng.integers(-1, 100, n) if faces else None)


# --------------------------------------------------------------------------
# the dataclass


def test_contacts_store_read_only_float64_and_int64_copies():
    points = np.arange(12, dtype=np.float32).reshape(4, 3)
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    faces = np.array([0, 1, 2, 3], dtype=np.int32)
    contacts = Contacts(points, normals, faces)
    assert len(contacts) == 4
    assert contacts.points.dtype == np.float64 and contacts.normals.dtype == np.float64
    assert contacts.faces.dtype == np.int64
    points[0, 0] = 99.0
    assert contacts.points[0, 0] == 0.0  # a copy, not a view
    for array in (contacts.points, contacts.normals, contacts.faces):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1
    with pytest.raises(AttributeError):
        contacts.points = points


def test_faces_default_to_unknown():
    contacts = Contacts([[0, 0, 0]], [[1, 0, 0]])
    assert contacts.faces.tolist() == [-1]


def test_lists_are_accepted_and_equal_contacts_compare_equal():
    a = Contacts([[0, 0, 0], [1, 2, 3]], [[1, 0, 0], [0, 1, 0]], [4, 5])
    b = Contacts(
        np.array([[0, 0, 0], [1, 2, 3]]), np.array([[1, 0, 0], [0, 1, 0]]), np.array([4, 5])
    )
    assert a == b
    assert a != Contacts([[0, 0, 0], [1, 2, 3]], [[1, 0, 0], [0, 1, 0]], [4, 6])
    assert repr(a) == "Contacts(n=2)"


def test_contacts_survive_pickling():
    """Workers receive the contacts through pickle (the pool initializer)."""
    contacts = random_contacts(20)
    copy = pickle.loads(pickle.dumps(contacts))
    assert copy == contacts and len(copy) == 20


def test_empty_contacts_are_allowed():
    assert len(Contacts(np.zeros((0, 3)), np.zeros((0, 3)))) == 0


@pytest.mark.parametrize(
    ("points", "normals", "faces", "match"),
    [
        (np.zeros((4, 2)), np.zeros((4, 2)), None, "points must have shape \\(n, 3\\)"),
        (np.zeros(3), np.zeros(3), None, "points must have shape"),
        (np.zeros((4, 3)), np.tile([1.0, 0, 0], (3, 1)), None, "normals must have the shape"),
        ([[np.nan, 0, 0]], [[1.0, 0, 0]], None, "points must be finite"),
        ([[0, 0, 0]], [[np.inf, 0, 0]], None, "normals must be finite"),
        ([[0, 0, 0]], [[1.0, 1.0, 0]], None, "normal 0 has length"),
        ([[0, 0, 0]], [[0.0, 0.0, 0.0]], None, "unit vectors"),
        ([[0, 0, 0]], [[1.0, 0, 0]], [0, 1], "faces must have shape \\(1,\\)"),
        ([[0, 0, 0]], [[1.0, 0, 0]], [0.5], "faces must be integers"),
        ([[0, 0, 0]], [[1.0, 0, 0]], [True], "faces must be integers"),
        ([[0, 0, 0]], [[1.0, 0, 0]], [-2], "or -1 when unknown"),
        ([["a", 0, 0]], [[1.0, 0, 0]], None, "points must be an \\(n, 3\\) array of numbers"),
    ],
)
def test_invalid_contacts_are_rejected(points, normals, faces, match):
    with pytest.raises(InvalidInputError, match=match):
        Contacts(points, normals, faces)


def test_unit_normal_tolerance():
    Contacts([[0, 0, 0]], [[1.0 + 1e-12, 0, 0]])
    with pytest.raises(InvalidInputError):
        Contacts([[0, 0, 0]], [[1.0 + 1e-6, 0, 0]])


def test_contact_id_dtype():
    assert contact_id_dtype(1) == np.uint16
    assert contact_id_dtype(65535) == np.uint16
    assert contact_id_dtype(65536) == np.uint32


# --------------------------------------------------------------------------
# Parquet


def test_parquet_round_trip_is_exact(tmp_path):
    contacts = random_contacts(200, seed=3)
    path = write_contacts_parquet(contacts, tmp_path / "c.contacts.parquet")
    assert path == tmp_path / "c.contacts.parquet"
    assert read_contacts(path) == contacts
    assert os.listdir(tmp_path) == ["c.contacts.parquet"]  # no temporary left


def test_parquet_schema_matches_the_design(tmp_path):
    contacts = random_contacts(10)
    table = pq.read_table(write_contacts_parquet(contacts, tmp_path / "c.parquet"))
    assert tuple(table.column_names) == CONTACT_COLUMNS
    assert table.schema.field("id").type == pa.uint16()
    for name in ("x", "y", "z", "nx", "ny", "nz"):
        assert table.schema.field(name).type == pa.float64()
    assert table.schema.field("face").type == pa.int64()
    assert table.column("id").to_pylist() == list(range(10))
    assert np.array_equal(table.column("ny").to_numpy(), contacts.normals[:, 1])
    assert np.array_equal(table.column("face").to_numpy(), contacts.faces)


def test_parquet_ids_widen_to_uint32_past_65535_contacts(tmp_path):
    n = 65536
    contacts = Contacts(np.zeros((n, 3)), np.tile([0.0, 0.0, 1.0], (n, 1)))
    table = pq.read_table(write_contacts_parquet(contacts, tmp_path / "big.parquet"))
    assert table.schema.field("id").type == pa.uint32()
    assert table.column("id")[n - 1].as_py() == n - 1
    assert len(read_contacts(tmp_path / "big.parquet")) == n


def test_parquet_write_replaces_an_existing_file(tmp_path):
    path = tmp_path / "c.parquet"
    write_contacts_parquet(random_contacts(5, seed=1), path)
    write_contacts_parquet(random_contacts(7, seed=2), path)
    assert read_contacts(path) == random_contacts(7, seed=2)
    assert os.listdir(tmp_path) == ["c.parquet"]


@pytest.mark.parametrize(
    "failure", [OSError(28, "No space left on device"), pa.ArrowIOError("disk gone")]
)
def test_failed_parquet_write_leaves_nothing_behind(tmp_path, monkeypatch, failure):
    path = tmp_path / "c.parquet"
    write_contacts_parquet(random_contacts(5), path)
    before = path.read_bytes()

    def broken(table, where, **kwargs):
        where.write(b"half a file")
        raise failure

    monkeypatch.setattr(contacts_module.pq, "write_table", broken)
    with pytest.raises(OutputError, match="cannot write .*c.parquet"):
        write_contacts_parquet(random_contacts(9), path)
    assert os.listdir(tmp_path) == ["c.parquet"]
    assert path.read_bytes() == before  # the old file is untouched


def test_interrupted_parquet_write_leaves_nothing_behind(tmp_path, monkeypatch):
    def interrupted(table, where, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(contacts_module.pq, "write_table", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_contacts_parquet(random_contacts(3), tmp_path / "c.parquet")
    assert os.listdir(tmp_path) == []


def test_write_into_a_missing_directory(tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        write_contacts_parquet(random_contacts(3), tmp_path / "no" / "c.parquet")


def test_write_over_a_directory_leaves_nothing_behind(tmp_path):
    (tmp_path / "c.parquet").mkdir()
    with pytest.raises(OutputError, match="cannot write"):
        write_contacts_parquet(random_contacts(3), tmp_path / "c.parquet")
    assert os.listdir(tmp_path) == ["c.parquet"]


def test_write_needs_contacts(tmp_path):
    with pytest.raises(InvalidInputError, match="must be a Contacts"):
        write_contacts_parquet(np.zeros((3, 6)), tmp_path / "c.parquet")


def write_table(path: Path, **columns) -> Path:
    pq.write_table(pa.table(columns), path)
    return path


def test_parquet_rows_are_read_in_id_order_and_optional_columns_default(tmp_path):
    path = write_table(
        tmp_path / "c.parquet",
        id=pa.array([2, 0, 1], pa.uint16()),
        x=[2.0, 0.0, 1.0], y=[0.0] * 3, z=[0.0] * 3,
        nx=[0.0] * 3, ny=[0.0] * 3, nz=[2.0, 1.0, 0.5],  # not unit: normalised on read
    )
    contacts = read_contacts(path)
    assert contacts.points[:, 0].tolist() == [0.0, 1.0, 2.0]
    assert contacts.normals.tolist() == [[0.0, 0.0, 1.0]] * 3
    assert contacts.faces.tolist() == [-1, -1, -1]


def test_parquet_with_integer_coordinates(tmp_path):
    path = write_table(
        tmp_path / "c.parquet", x=[1], y=[2], z=[3], nx=[0], ny=[0], nz=[1], face=[7]
    )
    contacts = read_contacts(path)
    assert contacts.points.tolist() == [[1.0, 2.0, 3.0]] and contacts.faces.tolist() == [7]


def without(name):
    return lambda columns: {k: v for k, v in columns.items() if k != name}


def replacing(**changes):
    return lambda columns: {**columns, **changes}


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (without("z"), "lacks the column\\(s\\) z"),
        (replacing(id=[0, 0]), "ids must be 0..1, each once"),
        (replacing(x=[np.nan, 0.0]), "row 0: a value is not finite"),
        (replacing(nx=[1.0, 0.0]), "row 1: the normal is zero"),
        (replacing(face=[0, -5]), "face ids must be >= -1"),
        (replacing(face=[0.5, 1.0]), "column face must hold integers, got double"),
        (replacing(x=["a", "b"]), "column x must hold numbers, got string"),
        (replacing(x=pa.array([1.0, None])), "column x has missing values"),
    ],
)
def test_malformed_parquet(tmp_path, edit, match):
    good = {"x": [0.0, 1.0], "y": [0.0, 0.0], "z": [0.0, 0.0]}
    good |= {"nx": [1.0, 1.0], "ny": [0.0, 0.0], "nz": [0.0, 0.0]}
    path = write_table(tmp_path / "bad.parquet", **edit(good))
    with pytest.raises(ContactsError, match=match) as info:
        read_contacts(path)
    assert str(path) in str(info.value)


def test_corrupt_parquet(tmp_path):
    path = tmp_path / "c.parquet"
    path.write_bytes(b"PAR1" + b"\x00garbage" * 20)
    with pytest.raises(ContactsError, match="cannot read contacts Parquet"):
        read_contacts(path)


def test_truncated_parquet(tmp_path):
    path = write_contacts_parquet(random_contacts(50), tmp_path / "c.parquet")
    path.write_bytes(path.read_bytes()[:-40])
    with pytest.raises(ContactsError, match="cannot read contacts Parquet"):
        read_contacts(path)


# --------------------------------------------------------------------------
# text


def test_text_with_comments_blank_lines_and_mixed_white_space(tmp_path):
    path = tmp_path / "c.txt"
    path.write_text(
        "# x y z nx ny nz\n"
        "\n"
        "0 0 0   0 0 2\n"
        "  1.5\t-2 3e-1 1 1 0   # trailing comment\n"
        "   \n"
        "# done\n"
    )
    contacts = read_contacts(path)
    assert contacts.points.tolist() == [[0.0, 0.0, 0.0], [1.5, -2.0, 0.3]]
    assert np.allclose(contacts.normals, [[0, 0, 1], [2**-0.5, 2**-0.5, 0]], atol=1e-15)
    assert contacts.faces.tolist() == [-1, -1]


def test_text_round_trip_is_exact(tmp_path):
    contacts = random_contacts(300, faces=False)
    path = write_contacts_text(contacts, tmp_path / "c.txt")
    assert read_contacts(path) == contacts
    assert os.listdir(tmp_path) == ["c.txt"]


def test_kind_is_told_by_content_not_name(tmp_path):
    contacts = random_contacts(4, faces=False)
    parquet_named_txt = write_contacts_parquet(contacts, tmp_path / "c.txt")
    text_named_parquet = write_contacts_text(contacts, tmp_path / "c.parquet")
    assert read_contacts(parquet_named_txt) == read_contacts(text_named_parquet) == contacts


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0 0 0 0 0 1\n0 0 0 0 1\n", "line 2: expected 6 numbers \\(x y z nx ny nz\\), got 5"),
        ("# c\n0 0 0 0 0 1 7\n", "line 2: expected 6 numbers .*got 7"),
        ("0 0 0 0 0 1\n\n0 0 zero 0 0 1\n", "line 3: 'zero' is not a number"),
        ("0,0,0,0,0,1\n", "line 1: expected 6 numbers"),
        ("0 0 0 0 0 1\nnan 0 0 0 0 1\n", "line 2: a value is not finite"),
        ("0 0 0 0 0 1\n0 0 0 inf 0 1\n", "line 2: a value is not finite"),
        ("# first\n0 0 0 0 0 1\n1 1 1 0 0 0\n", "line 3: the normal is zero"),
    ],
)
def test_bad_text_lines_name_the_line(tmp_path, text, match):
    path = tmp_path / "c.txt"
    path.write_text(text)
    with pytest.raises(ContactsError, match=match) as info:
        read_contacts(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_text_without_contacts(tmp_path, text):
    path = tmp_path / "c.txt"
    path.write_text(text)
    with pytest.raises(ContactsError, match="holds no contacts"):
        read_contacts(path)


def test_binary_garbage(tmp_path):
    path = tmp_path / "c.bin"
    path.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(ContactsError, match="neither a Parquet file nor UTF-8 text"):
        read_contacts(path)


def test_missing_contacts_file(tmp_path):
    with pytest.raises(ContactsError, match="no such contacts file"):
        read_contacts(tmp_path / "nowhere.txt")


def test_contacts_path_is_a_directory(tmp_path):
    with pytest.raises(ContactsError, match="is a folder, not a contacts file"):
        read_contacts(tmp_path)


def test_writing_over_a_non_regular_file_is_refused_and_leaves_it(tmp_path):
    """Regression: os.replace swapped a device node (/dev/full) for the written file."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    contacts = Contacts(points=np.zeros((4, 3)), normals=np.tile([0.0, 0.0, 1.0], (4, 1)))
    with pytest.raises(OutputError, match="not a regular file"):
        write_contacts_parquet(contacts, fifo)
    assert fifo.is_fifo() and sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


@pytest.mark.parametrize("scale", [1e31, 1e154, 1e300])
def test_contacts_and_grasps_beyond_1e30_are_refused_as_meshes_are(scale):
    """Regression: meshes beyond 1e30 were refused, but Contacts and the grasp functions took any
    finite coordinates (1e154: overflow warnings and wrong verdicts)."""
    import graspscan
    from graspscan.validation import check_grasps

    contacts = random_contacts(6)
    with pytest.raises(InvalidInputError, match=r"1e\+30"):
        Contacts(contacts.points * scale, contacts.normals)
    points, normals = contacts.points[:4] * scale, contacts.normals[:4]
    with pytest.raises(InvalidInputError, match=r"1e\+30"):
        check_grasps(points, normals)
    with pytest.raises(InvalidInputError, match=r"1e\+30"):
        graspscan.force_closure_margin(points, normals, 0.2)
    Contacts(contacts.points * 1e29, contacts.normals)  # within the bound: kept


@pytest.mark.parametrize("scale", [1e300, 1e-300])
def test_a_text_contacts_file_with_normals_of_extreme_length_was_refused_as_zero(tmp_path, scale):
    """Text normals times 1e300 overflowed their norm ("normal 0 has length 0"): they are normalised like any other length."""
    rows = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.6, 0.8, 0.0]] * 2) + np.arange(4)[:, None] * [1, 0, 0, 0, 0, 0]
    path = tmp_path / "c.txt"
    np.savetxt(path, np.hstack([rows[:, :3], rows[:, 3:] * scale]))
    contacts = read_contacts(path)
    np.testing.assert_allclose(contacts.normals, rows[:, 3:], rtol=0, atol=1e-15)
