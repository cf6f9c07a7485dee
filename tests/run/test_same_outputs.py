"""The runs of ``run_outputs.CASES`` write what graspscan 0.1.0 wrote before the run record.

The reference (``tests/data/outputs_before.json``) describes every file those
runs wrote then: the bytes before each Parquet footer (rows, row groups and
pages, byte for byte), the Arrow schema, the key-value entries and the
``graspscan`` JSON, key for key and value for value. The version, the
seconds, the folders of absolute paths and the contacts file's digest differ
by nature and are marked on both sides (``run_outputs.normalised``).
"""

from __future__ import annotations

import json

import pytest

from tests.common import MESHES, ROOT, invoke
from tests.run import run_outputs

REFERENCE = json.loads((ROOT / "tests" / "data" / "outputs_before.json").read_text())

#: The box's default run (n = 100: 3.9 million grasps) is a soak-sized run; the rest take seconds.
QUICK = [name for name, _ in run_outputs.CASES if name != "default"]


def differences(expected: dict, found: dict, where: str = "") -> list[str]:
    """Every key path at which two descriptions differ, with both values (short)."""
    if isinstance(expected, dict) and isinstance(found, dict):
        out = []
        for key in sorted(set(expected) | set(found)):
            if key not in found:
                out.append(f"{where}/{key}: missing now")
            elif key not in expected:
                out.append(f"{where}/{key}: new ({str(found[key])[:80]})")
            else:
                out += differences(expected[key], found[key], f"{where}/{key}")
        return out
    return [] if expected == found else [f"{where}: {str(expected)[:80]} before, {str(found)[:80]} now"]


def check_cases(tmp_path, monkeypatch, names):
    monkeypatch.chdir(tmp_path)
    found = run_outputs.run_cases(tmp_path, invoke, MESHES, names)
    expected = {name: REFERENCE[name] for name in names}
    assert differences(expected, found) == []


@pytest.mark.subprocess
def test_the_pinned_runs_write_the_files_they_wrote_before(tmp_path, monkeypatch):
    """A labelled run, a dataset (two meshes and a cloud), fingertips, a contacts file, critical friction, quality, sample."""
    check_cases(tmp_path, monkeypatch, QUICK)


@pytest.mark.long
def test_the_box_default_run_writes_the_file_it_wrote_before(tmp_path, monkeypatch):
    check_cases(tmp_path, monkeypatch, ["default"])


def test_a_changed_value_is_a_difference():
    """The comparison sees a value, a new key and a missing one."""
    before = {"a": {"b": 1, "c": [1, 2]}, "d": 0}
    assert differences(before, {"a": {"b": 1, "c": [1, 3]}, "e": 0}) == [
        "/a/c: [1, 2] before, [1, 3] now", "/d: missing now", "/e: new (0)",
    ]
