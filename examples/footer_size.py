"""The footer of grasps files: its size, the file's size, and the row groups.

Every reader of a Parquet file loads its footer whole before the first row,
so it should grow with the rows, not with the chunks a run was cut into.

    python examples/footer_size.py box.parquet [more.parquet ...]

Made with, for example (box, n = 300, about 330 M grasps):

    graspscan enumerate graspscan/meshes/box.stl -n 300 --no-margin --seed 0 -o box300.parquet
"""

from __future__ import annotations

import sys

import pyarrow.parquet as pq


def describe(path: str) -> str:
    """One line: the file's rows, row groups, footer size and file size."""
    parquet = pq.ParquetFile(path)
    metadata = parquet.metadata
    size = metadata.serialized_size
    with open(path, "rb") as handle:
        file_bytes = handle.seek(0, 2)
    groups = metadata.num_row_groups
    per_group = size / groups if groups else 0.0
    return (
        f"{path}: {metadata.num_rows:,} rows in {groups:,} row groups; footer {size:,} bytes "
        f"({size / 2**20:.3f} MiB, {per_group:,.0f} bytes a row group); file {file_bytes:,} bytes ({file_bytes / 2**20:.1f} MiB)"
    )


def main(paths: list[str]) -> int:
    if not paths:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    for path in paths:
        print(describe(path))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
