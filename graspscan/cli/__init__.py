"""The ``graspscan`` command line (typer): options in, library calls, one line out per error."""

from .commands import app, main

__all__ = ["app", "main"]
