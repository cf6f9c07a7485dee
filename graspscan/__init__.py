"""graspscan: every four-finger force-closure grasp of an object.

The positive-span filter of the paper (``reference/positive-span-filter-paper.md``)
rejects most grasps cheaply; an exact second-order-cone test on the true
quadratic Coulomb cones (Clarabel) decides the rest.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("graspscan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"

from .closure import force_closure_margin, is_force_closure

__all__ = ["__version__", "force_closure_margin", "is_force_closure"]
