"""``python -m graspscan.cli``: the command line."""

from . import main

main()
