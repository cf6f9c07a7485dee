"""What this machine offers a run: the memory it can still give.

``available_memory`` reads Linux's own estimate of the memory a new
allocation can have without swapping (``MemAvailable`` in ``/proc/meminfo``:
free memory plus the caches it can drop); elsewhere, the free physical pages.
None when neither is known: callers then check nothing.
"""

from __future__ import annotations

import os

__all__ = ["available_memory"]

_MEMINFO = "/proc/meminfo"


def available_memory() -> int | None:
    """Bytes of memory a process can still allocate without swapping, or None when unknown."""
    try:
        with open(_MEMINFO, encoding="ascii") as lines:
            for line in lines:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024  # the file counts kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None
