"""MuJoCo and CoACD, imported on first use: the ``sim`` extra, which the core never needs.

A missing package is one ``MissingExtraError`` line naming
``pip install graspscan[sim]``, never an ``ImportError`` traceback.
"""

from __future__ import annotations

from ..errors import MissingExtraError

__all__ = ["SIM_INSTALL", "coacd_module", "mujoco_module", "package_version"]

#: How to install what simulation needs.
SIM_INSTALL = "pip install graspscan[sim]"


def _missing(name: str, what: str) -> MissingExtraError:
    return MissingExtraError(f"{what} needs {name}, which is not installed: {SIM_INSTALL}")


def mujoco_module():
    """The ``mujoco`` module.

    Raises
    ------
    MissingExtraError
        MuJoCo is not installed (one line naming ``pip install graspscan[sim]``).
    """
    try:
        import mujoco
    except ImportError:
        raise _missing("mujoco", "simulation") from None
    return mujoco


def coacd_module():
    """The ``coacd`` module (convex decomposition of a non-convex mesh).

    Raises
    ------
    MissingExtraError
        CoACD is not installed.
    """
    try:
        import coacd
    except ImportError:
        raise _missing("coacd", "the collision shape of a non-convex mesh") from None
    coacd.set_log_level("error")  # its progress lines would go to the command's stdout
    return coacd


def package_version(name: str) -> str:
    """The installed version of a distribution (``mujoco``, ``coacd``), or ``"unknown"``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "unknown"
