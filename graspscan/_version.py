"""graspscan's version: the one place it is written (pyproject.toml reads it from here).

A plain constant rather than ``importlib.metadata.version("graspscan")``,
which costs the command line's start a tenth of a second.
"""

__version__ = "0.1.0"
