"""``python -m graspscan``: the command line."""

from .cli import app

app(prog_name="graspscan")
