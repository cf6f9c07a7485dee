"""A run's record: its parameters, one frozen part per concern, defined once, and its counts.

``parts`` holds the parts (``RunRecord``: ``ObjectSource`` with its
``SamplingOptions``, ``Friction``, ``WorkOptions``, ``RowOptions``,
``ExecutionOptions``, ``OutputOptions``), ``options`` makes a record from a
command's options or a library's arguments (``run_record``,
``common_record``), ``lengths`` resolves and checks every length option
against the object and gives the chunk worker its limits, ``encoding`` writes it into a file's metadata and reads
it back, and gives what identifies a run (``record_identity``); ``counts``
holds ``Counts``. Everything else reads a run's parameters from here.
"""

from .counts import Counts
from .encoding import RECORDED_TYPES, record_from_metadata, record_identity, record_metadata, with_facts
from .options import common_record, default_output_path, run_record
from .parts import (
    DEFAULT_CHUNK_SIZE, DEFAULT_CONTACTS, DEFAULT_NORMALS, DEFAULT_SEED, EXACT_METHODS, ExecutionOptions, Friction,
    ObjectSource, OutputOptions, RowOptions, RunRecord, SamplingOptions, WorkOptions,
)

__all__ = [
    "Counts", "DEFAULT_CHUNK_SIZE", "DEFAULT_CONTACTS", "DEFAULT_NORMALS", "DEFAULT_SEED", "EXACT_METHODS",
    "ExecutionOptions", "Friction", "ObjectSource", "OutputOptions", "RECORDED_TYPES", "RowOptions", "RunRecord",
    "SamplingOptions", "WorkOptions", "common_record", "default_output_path", "record_from_metadata",
    "record_identity", "record_metadata", "run_record", "with_facts",
]
