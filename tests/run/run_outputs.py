"""The files a set of pinned runs write, described so that two versions of graspscan can be compared.

``CASES`` are command lines (the box's default run, a labelled run, a dataset
of a mesh, another mesh and a point cloud, fingertips and edge clearance as
shares of the object's size, a contacts file with ``--scale`` and ``--ranks``,
critical friction, ``enumerate --quality``, ``sample`` on a mesh and on a
cloud); ``run_cases`` runs them in a folder and describes every file each wrote:

- a Parquet file: the sha256 of its bytes before the footer (the row
  groups' pages: the rows and how they are cut, byte for byte), its rows per
  row group, its Arrow schema, the names of its key-value entries and its
  ``graspscan`` JSON;
- a dataset's objects table: its rows (the table's pages hold each object's
  seconds and absolute path, so they are compared row by row, not by bytes);
- any other file: the sha256 of its bytes.

What differs by nature between two runs of the same command is replaced by
a marker before comparing: ``version`` and ``graspscan_version`` (another
release), ``elapsed_s`` (the clock), absolute paths (``mesh``,
``contacts_file``, ``source``: only their file name is kept, the folder is
each run's own), and ``contacts_parquet_sha256`` (the digest of the contacts
file's bytes, whose footer holds the version and the mesh's absolute path:
the contacts file is compared on its own). Everything else must be equal.

This module imports no graspscan: it describes the files of any version.
``python tests/run/run_outputs.py FOLDER`` runs the cases with the
graspscan it imports and prints the description (how the reference in
``tests/data/outputs_before.json`` was written).
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
import sys
from pathlib import Path

#: (name, arguments): ``{BOX}``, ``{L_PRISM}`` are the bundled meshes, ``{BALL}`` the cloud of ``write_ball``.
CASES = (
    ("default", ["enumerate", "{BOX}"]),
    ("labelled", ["enumerate", "{BOX}", "-n", "20", "--seed", "3", "--sample-rejected", "0.25", "--certificates",
                  "-o", "labelled.parquet"]),
    ("dataset", ["enumerate", "{BOX}", "{L_PRISM}", "{BALL}", "-n", "16", "--workers", "1", "-o", "dataset/"]),
    ("fingertips", ["enumerate", "{BOX}", "-n", "24", "--finger-radius", "4%", "--approach-length", "2%",
                    "--edge-clearance", "3%", "--edge-angle", "30", "-o", "tips.parquet"]),
    ("contacts", ["enumerate", "--contacts", "tips.contacts.parquet", "--scale", "2", "--finger-radius", "0.1",
                  "--ranks", "100:9000", "--no-margin", "-o", "from_file.parquet"]),
    ("critical", ["enumerate", "{L_PRISM}", "-n", "12", "--critical-friction", "--friction-angle", "20", "--no-filter",
                  "-o", "critical.parquet"]),
    ("quality", ["enumerate", "{BOX}", "-n", "12", "--quality", "--exact", "clarabel", "-o", "rated.parquet"]),
    ("sample", ["sample", "{BOX}", "-n", "30", "--sampler", "area", "--seed", "5", "-o", "sampled.parquet"]),
    ("cloud", ["sample", "{BALL}", "-n", "20", "--neighbors", "12", "--min-planarity", "0.9", "--scale", "0.5",
               "--finger-radius", "5%", "-o", "ball.contacts.parquet"]),
)

#: Values that differ by nature between two runs of one command.
MARKED = {"version": "<version>", "graspscan_version": "<version>", "elapsed_s": "<seconds>",
          "contacts_parquet_sha256": "<sha256 of the contacts file>"}
#: Keys whose value is an absolute path: only the file name is compared.
PATHS = ("mesh", "contacts_file", "source")

_FOOTER_TAIL = 8  # a Parquet file ends in the footer's length (4 bytes, little-endian) and b"PAR1"


def write_ball(path: Path, count: int = 400) -> Path:
    """A unit sphere of ``count`` points spread by the golden angle, as ``x y z`` text lines (6 decimals: the same bytes anywhere)."""
    lines = []
    for index in range(count):
        z = 1.0 - 2.0 * (index + 0.5) / count
        radius, angle = math.sqrt(1.0 - z * z), index * math.pi * (3.0 - math.sqrt(5.0))
        lines.append(f"{radius * math.cos(angle):.6f} {radius * math.sin(angle):.6f} {z:.6f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def arguments(case: list[str], meshes: Path, ball: Path) -> list[str]:
    """A case's arguments with the object paths filled in."""
    places = {"{BOX}": str(meshes / "box.stl"), "{L_PRISM}": str(meshes / "l_prism.stl"), "{BALL}": str(ball)}
    return [places.get(argument, argument) for argument in case]


def normalised(value):
    """``value`` (decoded JSON) with what differs by nature replaced by a marker (``MARKED``, ``PATHS``)."""
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            if key in MARKED and item is not None:
                out[key] = MARKED[key]
            elif key in PATHS and isinstance(item, str):
                out[key] = Path(item).name
            elif key == "parameters" and isinstance(item, str):  # an objects row's parameters, as JSON text
                out[key] = normalised(json.loads(item))
            else:
                out[key] = normalised(item)
        return out
    if isinstance(value, list):
        return [normalised(item) for item in value]
    return value


def data_sha256(path: Path) -> str:
    """sha256 of a Parquet file's bytes before its footer: its leading magic and every row group's pages."""
    data = path.read_bytes()
    (footer,) = struct.unpack("<i", data[-_FOOTER_TAIL:-4])
    return hashlib.sha256(data[: len(data) - _FOOTER_TAIL - footer]).hexdigest()


def describe_parquet(path: Path) -> dict:
    import pyarrow.parquet as pq

    parquet = pq.ParquetFile(path)
    entries = {key.decode(): value for key, value in (parquet.metadata.metadata or {}).items()}
    recorded = entries.get("graspscan")
    described = {
        "rows": [parquet.metadata.row_group(g).num_rows for g in range(parquet.num_row_groups)],
        "schema": str(parquet.schema_arrow.remove_metadata()),
        "key_value_keys": sorted(entries),
        "graspscan": None if recorded is None else normalised(json.loads(recorded)),
    }
    if path.name == "_objects.parquet":
        described["objects"] = normalised(parquet.read().to_pylist())
    else:
        described["data_sha256"] = data_sha256(path)
    return described


def describe_files(folder: Path, names) -> dict:
    """The files ``names`` (POSIX paths relative to ``folder``), each described."""
    described = {}
    for name in sorted(names):
        path = folder / name
        described[name] = describe_parquet(path) if path.suffix == ".parquet" else {"sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    return described


def files_under(folder: Path) -> set[str]:
    return {path.relative_to(folder).as_posix() for path in folder.rglob("*") if path.is_file()}


def run_cases(folder: Path, invoke, meshes: Path, names=None) -> dict:
    """Run the cases ``names`` (default all, in ``CASES`` order) in ``folder``, each described by the files it wrote.

    ``folder`` must be the current folder (the default run writes ./box.parquet);
    ``invoke(*args)`` runs ``graspscan *args`` and returns a click Result.
    The contacts case reads the fingertips case's contacts file: run both, in order.
    """
    ball = write_ball(folder / "ball.xyz")
    described = {}
    for name, case in CASES:
        if names is not None and name not in names:
            continue
        before = files_under(folder)
        result = invoke(*arguments(case, meshes, ball))
        assert result.exit_code == 0, f"{name}: {result.output}"
        described[name] = describe_files(folder, files_under(folder) - before)
    return described


if __name__ == "__main__":
    import os

    from typer.testing import CliRunner

    import graspscan
    from graspscan.cli import app

    target = Path(sys.argv[1]).resolve()
    target.mkdir(parents=True, exist_ok=False)
    os.chdir(target)
    runner = CliRunner()
    described = run_cases(
        target, lambda *args: runner.invoke(app, [str(a) for a in args], catch_exceptions=False),
        Path(graspscan.__file__).resolve().parent / "meshes",
    )
    print(json.dumps(described, indent=1, sort_keys=True))
