"""graspscan's exceptions and warnings.

The library raises only these errors for bad input; the CLI catches
``GraspscanError`` at its edge, prints one line and exits 1 (2 for
``OptionConflictError``, a usage error). Every warning the package issues is
a ``GraspscanWarning``; the CLI shows each as one line, ``advice:`` for
``SamplingAdvice`` and ``warning:`` for the others.
"""

from __future__ import annotations

import unicodedata


def printable(text: str) -> str:
    """``text`` with every control or format character (ANSI escapes, bidi marks, newlines) as a ``\\x..`` escape.

    For any text a file says (its metadata, a path it records) that a
    message quotes: a forged file cannot drive the terminal through it.
    """
    return "".join(
        character.encode("unicode_escape").decode("ascii")
        if unicodedata.category(character) in ("Cc", "Cf", "Cs", "Zl", "Zp")
        else character
        for character in text
    )


class GraspscanError(Exception):
    """Base class of every error graspscan raises on purpose."""


class InvalidInputError(GraspscanError, ValueError):
    """An argument has the wrong shape, a non-finite value or is out of range."""


class OptionConflictError(InvalidInputError):
    """Options that do not go together, or a missing choice: a usage error (the CLI exits 2, with its usage)."""


class OptionNotApplicableError(OptionConflictError):
    """An option that does nothing with the others given (sampling options beside a contacts file): one line, exit 2."""


class MeshError(GraspscanError):
    """A mesh file is missing, unreadable, empty, non-finite or unusable."""


class MeshChangedError(MeshError):
    """The mesh a command would use is not the one the run recorded (another file, or the file changed since)."""


class ContactsError(GraspscanError):
    """A contacts file is missing, unreadable or malformed."""


class OutputError(GraspscanError):
    """An output path cannot be written, or an output file cannot be read."""


class MissingExtraError(GraspscanError, ImportError):
    """An optional extra (e.g. ``graspscan[viz]`` for pictures) is not installed."""


class CheckpointError(GraspscanError):
    """A run cannot resume from its checkpoint (other parameters, another mesh)."""


class OutputInUseError(OutputError):
    """Another run holds the output's lock, or an output is one of the run's inputs: nothing was started."""


class CloudError(GraspscanError):
    """A point cloud is missing, unreadable, malformed or unusable (NaN, too few, duplicated or flat points)."""


class DistributedRunError(GraspscanError):
    """The Dask cluster could not be reached, or lost a chunk for good."""


class HandError(GraspscanError):
    """A hand file is missing or malformed, or names what its model does not have (``graspscan hand``)."""


class KernelsUnavailableError(GraspscanError, ImportError):
    """The compiled kernels are missing or older than their sources: the package must be built again."""


class GraspscanWarning(UserWarning):
    """Base class of every warning graspscan issues."""


class MeshWarning(GraspscanWarning):
    """A mesh loaded, but a defect in it may make some results wrong."""


class SamplingAdvice(GraspscanWarning):
    """Advice on the choice of sampler for a mesh (the sampling itself is sound)."""


class CloudWarning(GraspscanWarning):
    """A cloud loaded, with a note (e.g. its given normals pointed outward and were flipped)."""


class CheckpointWarning(GraspscanWarning):
    """A run replaced the checkpoint of an earlier, unfinished run."""


class SimulationWarning(GraspscanWarning):
    """A simulation runs, but a setting does not fit the run (its fingertips larger than those the run kept contacts for)."""
