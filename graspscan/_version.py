"""The installed graspscan version (its own module: submodules that need it never import the package)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("graspscan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
