"""The object a run recorded, as a later command uses it: the mesh file checked to be the run's.

A grasps file records its object's path and the sha256 of its bytes
(``mesh``, ``mesh_sha256``). Every command that uses the object's geometry
(``quality``'s torque frame and ``--robust`` surface, ``show``'s drawing;
``simulate`` and ``hand`` as they come) takes the mesh through
``check_mesh_matches`` first: another file, or the same file changed since
the run, would put the run's contacts off its surface and give numbers about
another object. Such a mesh is refused in one line unless the command is told
to go on (``--allow-changed-mesh``, the same option everywhere); the command
then records in its output the sha256 of the mesh it used.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping

from ..errors import MeshChangedError, MeshError, MeshWarning, printable
from ..io.files import file_sha256

__all__ = ["ALLOW_CHANGED_MESH", "check_mesh_matches"]

#: The command-line option that lets a command use a mesh other than the run's.
ALLOW_CHANGED_MESH = "--allow-changed-mesh"


def check_mesh_matches(metadata: Mapping, mesh_path: str | os.PathLike, allow_changed: bool = False) -> str:
    """The sha256 of the mesh at ``mesh_path``, once it is known to be the run's (or allowed not to be).

    Parameters
    ----------
    metadata : mapping
        The run's ``graspscan`` metadata (``mesh_sha256``: the digest of the
        object it was sampled on; absent or null for contacts from a file,
        which records no object to compare with).
    mesh_path : path-like
        The mesh (or point cloud) file the command is about to use: the one
        given, or the one the run recorded.
    allow_changed : bool
        Go on with a mesh of other bytes, with a ``MeshWarning`` saying so.

    Returns
    -------
    str
        The sha256 of ``mesh_path``'s bytes, for the output's metadata.

    Raises
    ------
    MeshChangedError
        ``mesh_path``'s bytes are not the run's, and ``allow_changed`` is
        False: one line naming the file and ``--allow-changed-mesh``.
    MeshError
        ``mesh_path`` is missing or cannot be read.

    Warns
    -----
    MeshWarning
        The mesh is not the run's and ``allow_changed`` is True.
    """
    actual = file_sha256(mesh_path, MeshError, "mesh file")
    recorded = metadata.get("mesh_sha256")
    if not isinstance(recorded, str) or actual == recorded:
        return actual
    shown = printable(str(mesh_path))
    what = (f"{shown} is not the mesh the run used (its sha256 is {actual[:12]}…, the run recorded "
            f"{printable(recorded[:12])}…): the run's contacts may be off its surface")
    if not allow_changed:
        raise MeshChangedError(f"{what}; give the run's mesh, or {ALLOW_CHANGED_MESH} to use this one anyway")
    warnings.warn(f"{what}; going on with it ({ALLOW_CHANGED_MESH})", MeshWarning, stacklevel=2)
    return actual
