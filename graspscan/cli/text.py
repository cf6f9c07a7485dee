"""Small pieces of the commands' text: markup escaping, tables, plurals, printable strings.

rich is imported when a command first prints, not when the CLI starts.
"""

from __future__ import annotations

from ..errors import printable  # the library's: every message quoting a file's text escapes it the same way

__all__ = ["Table", "escape", "plural", "printable"]


def escape(text: str) -> str:
    """rich's markup escape, imported when needed."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


def Table(*args, **kwargs):  # noqa: N802 - stands in for rich.table.Table
    """rich's Table, imported when a command draws one."""
    from rich.table import Table as RichTable

    return RichTable(*args, **kwargs)


def plural(count: int, noun: str) -> str:
    """``1 grasp``, ``2 grasps``, ``10,626 grasps``."""
    return f"{count:,} {noun}" if count == 1 else f"{count:,} {noun}s"
