"""graspscan's exception family.

The library raises only these for bad input; the CLI catches
``GraspscanError`` at its edge, prints one line and exits 1.
"""

from __future__ import annotations


class GraspscanError(Exception):
    """Base class of every error graspscan raises on purpose."""


class InvalidInputError(GraspscanError, ValueError):
    """An argument has the wrong shape, a non-finite value or is out of range."""


class MeshError(GraspscanError):
    """A mesh file is missing, unreadable, empty, non-finite or unusable."""


class ContactsError(GraspscanError):
    """A contacts file is missing, unreadable or malformed."""


class OutputError(GraspscanError):
    """An output path cannot be written, or an output file cannot be read."""


class SolverError(GraspscanError):
    """The conic solver failed on a grasp even after a fresh retry."""


class MissingExtraError(GraspscanError, ImportError):
    """An optional extra (e.g. ``graspscan[viz]`` for pictures) is not installed."""


class CheckpointError(GraspscanError):
    """A run cannot resume from its checkpoint (other parameters, another mesh)."""


class OutputInUseError(OutputError):
    """Another run holds the output's lock, or an output is one of the run's inputs: nothing was started."""


class CloudError(GraspscanError):
    """A point cloud is missing, unreadable, malformed or unusable (NaN, too few, duplicated or flat points)."""
