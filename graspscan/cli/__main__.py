"""``python -m graspscan.cli``: the command line."""

from . import app

app(prog_name="graspscan")
