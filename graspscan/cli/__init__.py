"""The ``graspscan`` command line (typer): options in, library calls, one line out per error.

``application`` holds the app and its consoles, ``options`` every shared
option, ``edge`` the handling of errors, interrupts and warnings that every
command runs inside; each other module is one group of commands, registered
on import (in the order ``--help`` lists them).
"""

from .application import app
from . import enumerate, bench, sample, inspect, results, simulate, hand  # noqa: E402,F401 - registers the commands
from .edge import main  # noqa: E402 - the console entry point

__all__ = ["app", "main"]
