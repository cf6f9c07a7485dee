"""Whether a run writes one grasps file or a dataset folder: decided from the arguments alone, before anything heavy loads."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..io.dataset_url import is_url

__all__ = ["is_dataset_run"]


def is_dataset_run(inputs: Sequence[str | Path], output: str | None) -> bool:
    """Whether ``enumerate INPUTS -o OUTPUT`` writes a dataset folder rather than one grasps file.

    A dataset: several inputs, a folder input, or an output that is a folder,
    ends in ``/`` or is an fsspec URL (``s3://bucket/grasps/``). One file in, with ``-o X.parquet`` or no ``-o``: one pair.
    """
    if len(inputs) > 1 or any(os.path.isdir(item) for item in inputs) or is_url(output):  # never raises (a long name)
        return True
    return output is not None and (str(output).endswith(("/", "\\")) or os.path.isdir(output))
