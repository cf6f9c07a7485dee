"""A file is evidence, not authority: forged grasps files are refused in one line by every command that reads them.

"Forge" means what a hostile user does: read a grasps file with pyarrow, change
one column or one metadata key, write it back with its ``graspscan`` metadata
(its contacts file copied beside it, so the pair's digest still matches).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.cli import app
from graspscan.io.paths import contacts_path_for
from tests.common import BOX, invoke, one_error_line, runner


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Three runs of the same 20 box contacts with certificates: at 10 degrees, at mu = 1, and labelled (--all-grasps)."""
    folder = tmp_path_factory.mktemp("trust")
    shutil.copy(BOX, folder / "box.stl")
    made = {}
    for name, extra in (("a", []), ("mu1", ["--mu", 1]), ("labelled", ["--all-grasps"])):
        out = folder / f"{name}.parquet"
        result = invoke("enumerate", folder / "box.stl", "-n", 20, "--certificates", "-o", out, "-q", "--workers", 1, *extra)
        assert result.exit_code == 0, result.output
        made[name] = out
    return made


def metadata_of(path: Path) -> dict:
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])


def forge(source: Path, folder: Path, table: pa.Table | None = None, name: str = "forged", **changes) -> Path:
    """``source`` written back to ``folder/NAME.parquet`` with ``table`` for its rows and metadata keys changed.

    A key ``counts__X`` changes counts.X. The contacts file is copied beside it unchanged.
    """
    metadata = metadata_of(source)
    for key, value in changes.items():
        if key.startswith("counts__"):
            metadata["counts"][key[len("counts__"):]] = value
        else:
            metadata[key] = value
    rows = pq.read_table(source) if table is None else table
    path = folder / f"{name}.parquet"
    pq.write_table(rows.replace_schema_metadata({b"graspscan": json.dumps(metadata)}), path)
    shutil.copy(contacts_path_for(source), contacts_path_for(path))
    return path


def with_column(table: pa.Table, name: str, values) -> pa.Table:
    """``table`` with column ``name`` replaced by ``values`` (an Arrow array)."""
    return table.set_column(table.column_names.index(name), name, values)


# --------------------------------------------------------------------------
# verify under the user's friction, and only a file that agrees with itself


def test_verify_believed_a_forged_mu_and_proved_another_runs_rows(runs, tmp_path):
    """The rows of a mu = 1 run under a 10-degree run's metadata with mu forged to 1: the angle and the contacts disagree."""
    rows = pq.read_table(runs["mu1"])
    forged = forge(runs["a"], tmp_path, rows, mu=1.0)
    line = one_error_line(invoke("verify", forged), "forged.parquet contradicts itself", "mu 1.0", "friction_angle_deg 10")
    assert "prove" not in line
    both = forge(runs["a"], tmp_path, rows, name="both", mu=1.0, friction_angle_deg=45.0)  # the angle forged too
    one_error_line(invoke("verify", both), "both.parquet contradicts itself", "its contacts file records mu 0.176")


def test_verify_had_no_friction_option_and_now_checks_the_proofs_under_the_users(runs):
    at_the_runs = invoke("verify", runs["a"], "--friction-angle", 10)
    assert at_the_runs.exit_code == 0 and "all 554 certificates prove force closure at mu = 0.176327 (the run's)" in at_the_runs.output
    less = invoke("verify", runs["a"], "--mu", 0.1)  # less friction: these forces leave their cones
    assert less.exit_code == 1, less.output
    assert "note: mu = 0.1 differs from the run's mu = 0.176327" in less.output and "rows failed at mu = 0.1" in less.output
    more = invoke("verify", runs["a"], "--mu", 0.5)  # more friction: every proof still holds
    assert more.exit_code == 0 and "all 554 certificates prove force closure at mu = 0.5" in more.output
    assert invoke("verify", runs["a"], "--mu", 0.5, "--friction-angle", 10).exit_code == 2
    one_error_line(invoke("verify", runs["a"], "--mu", -1), "mu (friction coefficient) must be finite and > 0")


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"counts__grasps": 1}, ["counts.grasps is 1 but n = 20 contacts make C(n, 4) = 4,845 grasps"]),
        ({"counts__rejected_force": 1448}, ["counts.grasps is 4,845 but rejected_fingers + rejected_force + rejected_torque + exact_checks is 4,846"]),
        ({"n": 500}, ["n is 500 but its contacts file holds 20 contacts"]),
        ({"counts__force_closure": 553}, ["counts.force_closure is 553 but the file holds 554 rows"]),
        (
            {"counts__grasps": 4846, "counts__rejected_force": 1448},
            ["counts.grasps is 4,846 but n = 20 contacts make C(n, 4) = 4,845 grasps"],
        ),
        ({"ranks": [0, 1000]}, ["counts.grasps is 4,845 but ranks [0, 1,000) hold 1,000 grasps"]),
        ({"rows": None, "table": "empty"}, ["counts.force_closure is 554 but the file holds 0 rows"]),
    ],
)
def test_counts_rows_and_contacts_that_contradict_each_other_passed_info_and_verify(runs, tmp_path, changes, words):
    changes = dict(changes)
    table = pq.read_table(runs["a"]).slice(0, 0) if changes.pop("table", None) else None
    changes.pop("rows", None)
    forged = forge(runs["a"], tmp_path, table, **changes)
    readers = [
        ["info", forged],
        ["verify", forged],
        ["check", forged, "--best", 0],
        ["check", contacts_path_for(forged), 0, 1, 2, 3],  # the grasps file beside the contacts records their run
        ["show", forged, "-o", tmp_path / "s.glb"],
        ["export", forged, "--format", "npz", "-o", tmp_path / "e.npz"],
        ["quality", forged, "-o", tmp_path / "q.parquet", "-q"],
    ]
    for args in readers:
        one_error_line(invoke(*args), "forged.parquet contradicts itself", *words)
    assert not any((tmp_path / name).exists() for name in ("s.glb", "e.npz", "q.parquet"))


def test_a_labelled_file_whose_verdicts_contradict_its_counts_is_refused(runs, tmp_path):
    table = pq.read_table(runs["labelled"])
    verdicts = table.column("verdict").to_numpy().copy()
    verdicts[np.flatnonzero(verdicts == 0)[0]] = 1  # one more row claims force closure than the counts say
    forged = forge(runs["labelled"], tmp_path, with_column(table, "verdict", pa.array(verdicts, pa.int8())))
    one_error_line(invoke("verify", forged), "counts.force_closure is 554 but 555 rows have verdict force closure")
    assert invoke("verify", runs["labelled"]).exit_code == 0


# --------------------------------------------------------------------------
# proof columns of exactly their schema's types


def _forces_variants(table: pa.Table) -> dict[str, pa.Array]:
    forces = table.column("forces").to_pylist()
    return {
        "lists of 11 and 13": pa.array([f[:11] if k % 2 else f + [0.0] for k, f in enumerate(forces)], pa.list_(pa.float64())),
        "strings": pa.array([json.dumps(f) for f in forces]),
        "ints": pa.array(np.arange(len(forces)), pa.int64()),
        "nested lists": pa.array([[f[:6], f[6:]] for f in forces], pa.list_(pa.list_(pa.float64()))),
        "a struct": pa.array([{"normal": f[0], "rest": f[1:]} for f in forces]),
        "float32 lists of 12": pa.FixedSizeListArray.from_arrays(pa.array(np.array(forces, np.float32).ravel()), 12),
    }


@pytest.mark.parametrize("kind", ["lists of 11 and 13", "float32 lists of 12"])
def test_verify_accepted_forces_of_another_length_and_every_row_proved(runs, tmp_path, kind):
    table = pq.read_table(runs["a"])
    forged = forge(runs["a"], tmp_path, with_column(table, "forces", _forces_variants(table)[kind]))
    one_error_line(invoke("verify", forged), "forged.parquet is not a grasps file of graspscan's schema",
                   "column forces must be fixed_size_list<double>[12]")


@pytest.mark.parametrize(
    "column, values",
    [
        ("i", lambda t: pa.array(t.column("i").to_numpy().astype(np.float64) + 0.5)),  # 0.5 was truncated to 0
        ("j", lambda t: pa.array([str(v) for v in t.column("j").to_pylist()])),
        ("k", lambda t: pa.array(t.column("k").to_numpy().astype(np.uint32))),
    ],
)
def test_verify_accepted_float_or_string_contact_ids(runs, tmp_path, column, values):
    table = pq.read_table(runs["a"])
    forged = forge(runs["a"], tmp_path, with_column(table, column, values(table)))
    one_error_line(invoke("verify", forged), f"column {column} must be uint16 (contact ids of n = 20 contacts)")


def test_verify_accepted_554_copies_of_one_row(runs, tmp_path):
    table = pq.read_table(runs["a"])
    forged = forge(runs["a"], tmp_path, table.take(pa.array(np.zeros(table.num_rows, dtype=np.int64))))
    for args in (["verify", forged], ["export", forged, "--format", "jsonl", "-o", tmp_path / "e.jsonl"]):
        one_error_line(invoke(*args), "rows 0 and 1 are the same grasp", "a file holds each grasp once")
    shuffled = forge(runs["a"], tmp_path, table.take(pa.array([1, 0, *range(2, table.num_rows)])), name="shuffled")
    one_error_line(invoke("verify", shuffled), "row 1", "comes before row 0", "rank order")


def test_verify_checked_no_row_of_a_labelled_file_whose_verdicts_are_strings(runs, tmp_path):
    table = pq.read_table(runs["labelled"])
    strings = pa.array([str(v) for v in table.column("verdict").to_pylist()])
    forged = forge(runs["labelled"], tmp_path, with_column(table, "verdict", strings))
    one_error_line(invoke("verify", forged), "column verdict must be int8, got string")


@pytest.mark.parametrize("kind", ["strings", "ints", "nested lists", "a struct"])
def test_verify_crashed_on_forces_of_another_type(runs, tmp_path, kind):
    table = pq.read_table(runs["a"])
    forged = forge(runs["a"], tmp_path, with_column(table, "forces", _forces_variants(table)[kind]))
    one_error_line(invoke("verify", forged), "column forces must be fixed_size_list<double>[12]")


def test_verify_crashed_on_a_file_without_column_i(runs, tmp_path):
    forged = forge(runs["a"], tmp_path, pq.read_table(runs["a"]).drop_columns(["i"]))
    for args in (["verify", forged], ["info", forged], ["show", forged, "-o", tmp_path / "s.glb"]):
        one_error_line(invoke(*args), "it has no column i")


# --------------------------------------------------------------------------
# export, check, messages


def test_export_npz_stored_certificate_forces_as_an_object_array(runs, tmp_path):
    out = tmp_path / "a.npz"
    assert invoke("export", runs["a"], "--format", "npz", "-o", out).exit_code == 0
    with np.load(out) as arrays:  # allow_pickle=False: an object array would not load
        forces = arrays["forces"]
        assert forces.dtype == np.float64 and forces.shape == (554, 12)
        expected = np.array(pq.read_table(runs["a"]).column("forces").to_pylist())
        assert np.array_equal(forces, expected)
        assert arrays["ids"].shape == (554, 4) and arrays["margin"].dtype == np.float32


def _written(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda folder: folder / "nosuch.parquet", "no such file: "),
        (lambda folder: _written(folder / "empty.parquet", b""), "empty.parquet is empty"),
        (lambda folder: folder, "is a folder, not a file"),
        (lambda folder: Path("/dev/null"), "/dev/null is not a regular file"),
        (lambda folder: _written(folder / "text.parquet", b"0 0 0 1 0 0\n"), "text.parquet is not a Parquet file"),
    ],
)
def test_check_best_called_a_missing_or_broken_file_the_contacts_file(tmp_path, make, words):
    line = one_error_line(invoke("check", make(tmp_path), "--best", 0), words, "--best needs a grasps file")
    assert "not the contacts file" not in line


def test_check_best_called_a_cut_short_grasps_file_the_contacts_file(runs, tmp_path):
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(runs["a"].read_bytes()[:3000])
    for args in (["check", cut, "--best", 0], ["info", cut], ["verify", cut]):
        line = one_error_line(invoke(*args), "cut.parquet is not a whole Parquet file (cut short?)")
        assert "contacts file" not in line


def test_show_and_quality_errors_printed_the_escape_sequences_of_a_forged_mesh_path(runs, tmp_path):
    hostile = "/nowhere/\x1b[31mred\x1b]8;;http://evil.example\x1b\\link\u202e.stl"
    forged = forge(runs["a"], tmp_path, mesh=hostile)
    for args in (["show", forged, "-o", tmp_path / "s.glb"], ["quality", forged, "-o", tmp_path / "q.parquet", "-q"]):
        result = runner.invoke(app, [str(a) for a in args], color=True)  # as a terminal would get it
        line = one_error_line(result, "the run's mesh /nowhere/", "is not there")
        assert "\x1b" not in result.output and "\u202e" not in result.output, line
        assert "\\x1b[31mred" in line and "\\u202e.stl" in line


def test_info_and_verify_called_a_contacts_file_grasps_missing_counts(runs):
    contacts = contacts_path_for(runs["a"])
    for command in ("info", "verify"):
        line = one_error_line(invoke(command, contacts), "a.contacts.parquet is a contacts file, not a grasps file",
                              f"give its grasps file {runs['a']}")
        assert "'counts' is missing" not in line


def test_a_mu_above_the_limit_was_reported_rounded_to_1e_06(tmp_path):
    contacts = tmp_path / "c.txt"
    contacts.write_text("0 0 0 1 0 0\n1 0 0 -1 0 0\n0 1 0 0 -1 0\n0 0 1 0 0 -1\n")
    for args in (["enumerate", BOX, "-n", 8, "--mu", 1000001, "-o", tmp_path / "g.parquet"], ["check", contacts, 0, 1, 2, 3, "--mu", 1000001]):
        line = one_error_line(invoke(*args), "must be at most 1e+06")
        assert "got 1000001.0" in line and "got 1e+06" not in line


# --------------------------------------------------------------------------
# every row checked by every reader: margins, ids, rank order


@pytest.mark.parametrize("margin", [5.0, float("nan"), 0.0])
def test_a_forged_margin_outside_its_range_passed_every_reader(runs, tmp_path, margin):
    """A margin is a proved lower bound in (1e-6, 1]: 5, NaN or 0 on one row was read, ranked and exported as true."""
    table = pq.read_table(runs["a"])
    margins = table.column("margin").to_numpy().copy()
    margins[3] = margin
    forged = forge(runs["a"], tmp_path, with_column(table, "margin", pa.array(margins, pa.float32())))
    for args in (
        ["verify", forged], ["check", forged, "--best", 0], ["info", forged], ["export", forged, "-o", tmp_path / "e.parquet"],
        ["quality", forged, "--top", 2, "-o", tmp_path / "q.parquet"], ["show", forged, "-o", tmp_path / "s.glb"],
    ):
        one_error_line(invoke(*args), "forged.parquet: row 3", "has margin", "a proved lower bound in (1e-06, 1]")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["forged.contacts.parquet", "forged.parquet"]


def test_verify_passed_a_margin_its_certificate_does_not_prove(runs, tmp_path):
    """A margin raised within (1e-6, 1]: every proof still holds, but not for that margin: verify fails the row."""
    table = pq.read_table(runs["a"])
    margins = table.column("margin").to_numpy().copy()
    assert margins[3] < 0.5
    margins[3] = 0.9
    forged = forge(runs["a"], tmp_path, with_column(table, "margin", pa.array(margins, pa.float32())))
    result = invoke("verify", forged)
    assert result.exit_code == 1, result.output
    assert "row 3 " in result.output and "margin 0.899999976 is more than its proof proves" in result.output
    assert f"1 of {table.num_rows:,} rows failed" in result.output
    assert invoke("verify", runs["a"]).exit_code == 0  # the margins as written are what their proofs prove


@pytest.mark.parametrize("damage", ["repeated", "swapped", "beyond"])
def test_info_accepted_rows_that_every_other_reader_refuses(runs, tmp_path, damage):
    """Rows repeated, out of rank order or naming no contact: one check of every row, the same line from every reader."""
    table = pq.read_table(runs["a"])
    ids = np.column_stack([table.column(c).to_numpy() for c in "ijkl"]).astype(np.int64)
    first, second = tuple(int(c) for c in ids[0]), tuple(int(c) for c in ids[1])
    if damage == "repeated":
        ids[1] = ids[0]
        said = f"rows 0 and 1 are the same grasp {first}"
    elif damage == "swapped":
        ids[[0, 1]] = ids[[1, 0]]
        said = f"row 1 {first} comes before row 0 {second}"
    else:
        ids[2] = [0, 1, 2, 20]
        said = "row 2 (0, 1, 2, 20) does not name four increasing contact ids in 0..19"
    for column, c in enumerate("ijkl"):
        table = with_column(table, c, pa.array(ids[:, column], pa.uint16()))
    forged = forge(runs["a"], tmp_path, table)
    lines = {one_error_line(invoke(*args), said) for args in (["info", forged], ["verify", forged], ["check", forged, "--best", 0])}
    assert len(lines) == 1, lines


def test_a_forged_400_digit_count_was_echoed_in_full(runs, tmp_path):
    forged = forge(runs["a"], tmp_path, counts__grasps=int("9" * 400))
    line = one_error_line(invoke("info", forged), "counts.grasps must be an integer of 64 bits, got a number of 400 digits")
    assert "9999" not in line
