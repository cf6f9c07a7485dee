"""``python -m graspscan``: the command line."""

from .cli import main

main()
