"""Shared test set-up: stable rich output and hypothesis profiles."""

import os

from hypothesis import settings

# rich wraps to the terminal width: pin it so CLI output is the same everywhere.
os.environ["COLUMNS"] = "160"
os.environ.setdefault("TERM", "dumb")

settings.register_profile("default", deadline=None)
settings.register_profile("soak", deadline=None, max_examples=2_000)  # HYPOTHESIS_PROFILE=soak for local soak runs
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
