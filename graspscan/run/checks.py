"""The checks a run passes before any work: its inputs and outputs, and its size.

``check_run_paths`` refuses an output that would destroy an input (or be
misread), once, before the output is locked; ``check_run_size`` refuses a
run of more than ``LARGE_RUN_GRASPS`` grasps that was not confirmed.
"""

from __future__ import annotations

from ..errors import InvalidInputError
from ..io.contacts_file import check_contacts_input
from ..io.lock import pair_lock_paths
from ..io.paths import (
    check_not_a_contacts_file, check_output_path, check_outputs_are_not_inputs, check_pair_names_fit, checkpoint_path_for,
    contacts_path_for,
)
from ..record import RunRecord
from ..surface.mesh import check_object_input
from ..validation import check_extension

__all__ = ["LARGE_RUN_GRASPS", "check_run_paths", "check_run_size"]

#: A run of more grasps than this starts only when confirmed (``ExecutionOptions.confirm_large``, the
#: CLI's ``--yes``): C(1000, 4) ~ 4e10 takes days on two cores, 1e12 months.
LARGE_RUN_GRASPS = 10**12


def check_run_paths(record: RunRecord) -> None:
    """Refuse, before any work, outputs that are inputs, a grasps file over a contacts file, a name not .parquet.

    The outputs are the grasps file, its contacts file, its checkpoint folder
    and its lock files; the inputs are the mesh and the contacts file.

    Raises
    ------
    OutputError
        One line naming the output and the input it would destroy, or an
        output name longer than a file name may be.
    InvalidInputError
        The output's name does not end in .parquet.
    MeshError, ContactsError
        The mesh or the contacts file is missing or no regular file: said
        before anything about the output.
    """
    source = record.source
    if source.contacts is not None:
        check_contacts_input(source.contacts)
    else:
        check_object_input(source.mesh)
    output = check_output_path(record.output.path)
    check_pair_names_fit(output)
    grasps_lock, contacts_lock = pair_lock_paths(output)
    outputs = {
        "grasps file": output,
        "contacts output": contacts_path_for(output),
        "checkpoint": checkpoint_path_for(output) if record.output.checkpoint else None,
        "lock file": grasps_lock,
        "contacts lock file": contacts_lock,
    }
    check_outputs_are_not_inputs(outputs, {"mesh": source.mesh, "contacts file": source.contacts})
    check_not_a_contacts_file(output)
    check_extension(output, "-o", "Parquet", (".parquet",))


def check_run_size(total: int, confirmed: bool, described: str | None = None) -> None:
    """Refuse, in one line, a run of more than ``LARGE_RUN_GRASPS`` grasps that was not confirmed.

    ``described`` says the run's size and time (``RunEstimate.describe``; default its grasps).
    """
    if total <= LARGE_RUN_GRASPS or confirmed:
        return
    what = described or f"{total:,} grasps"
    limit = f"{LARGE_RUN_GRASPS:.0e}".replace("e+", "e")
    raise InvalidInputError(f"{what}: more than {limit} grasps, so give --yes to start it (or --ranks A:B for a part)")
