"""``compiled_kernels()``: the compiled module, checked once per process against the sources it was built from.

The extension module ``graspscan.compiled._kernels`` is built with the
package (``build``); there is no compiling at run time and no fallback. On
first use this module imports it and compares its build manifest (the
sha256 of each of ``registry.SOURCES``) with the files beside it: a module
that is missing, or older than a source edited since the build, is refused
with one line that names the rebuild command (``KernelsUnavailableError``).

Every call then goes through a check of its arguments against the
registry's types: a compiled function reads whatever memory it is handed.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

from ..errors import KernelsUnavailableError
from . import registry

__all__ = ["Kernels", "compiled_kernels", "rebuild_command", "stale_sources"]


def package_root() -> Path:
    """The folder that holds the ``graspscan`` package (a source tree or site-packages)."""
    return Path(__file__).resolve().parents[2]


def rebuild_command(root: Path) -> str:
    """What rebuilds the module: ``pip install -e ROOT`` in a source tree, else a reinstall."""
    if (root / "pyproject.toml").is_file() and (root / "setup.py").is_file():
        return f"pip install -e {root}"
    return "pip install --force-reinstall --no-deps graspscan (from the source or wheel it was installed from)"


def stale_sources(manifest: dict, root: Path) -> list[str]:
    """The source files under ``root`` whose sha256 differs from the build's (``manifest["sources"]``)."""
    built = manifest.get("sources", {})
    now = registry.source_digests(root)
    return [path for path in registry.SOURCES if built.get(path) != now[path]]


def load_module(root: Path, name: str = registry.EXTENSION):
    """The extension module ``name``, refused unless it was built from the sources under ``root``.

    Raises
    ------
    KernelsUnavailableError
        The module cannot be imported, or a source changed since it was built.
    """
    try:
        module = importlib.import_module(name)
    except ImportError as error:
        raise KernelsUnavailableError(
            f"graspscan's compiled kernels are missing ({error}): build them with {rebuild_command(root)}"
        ) from None
    manifest = json.loads(getattr(module, registry.MANIFEST_FUNCTION)())
    changed = stale_sources(manifest, root)
    if changed:
        more = f" and {len(changed) - 1} more" if len(changed) > 1 else ""
        raise KernelsUnavailableError(
            f"graspscan's compiled kernels are older than their sources ({changed[0]}{more} changed since the build): "
            f"rebuild them with {rebuild_command(root)}"
        )
    return module


class Kernels:
    """The compiled entry points of ``registry.ENTRY_POINTS`` as methods, each call's arguments checked first.

    An array must have the entry's dtype and number of dimensions and be
    C-contiguous (and writeable where the kernel writes it); a scalar is
    converted (``float``, ``int``, ``bool``). Anything else is a TypeError
    naming the entry and the argument: a programming error, never input.
    """

    def __init__(self, module):
        self.module = module
        self.manifest = json.loads(getattr(module, registry.MANIFEST_FUNCTION)())
        for entry in registry.ENTRY_POINTS:
            setattr(self, entry.name, _checked(entry, getattr(module, entry.name)))


def _checked(entry: registry.Entry, native):
    import numpy as np

    converters = {"f8": float, "i8": int, "b1": bool}
    arguments = entry.arguments

    def accept(name, kind, value):
        if isinstance(kind, registry.Scalar):
            return converters[kind.kind](value)
        if not (
            isinstance(value, np.ndarray) and value.dtype == kind.dtype and value.ndim == kind.ndim
            and value.flags.c_contiguous and (value.flags.writeable or not kind.out)
        ):
            got = f"{value.dtype} array of shape {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
            raise TypeError(f"{entry.name}: {name} must be {kind.describe()}, got {got}"
                            + ("" if not isinstance(value, np.ndarray) or value.flags.c_contiguous else " (not C-contiguous)"))
        return value

    def call(*values):
        if len(values) != len(arguments):
            raise TypeError(f"{entry.name} takes {len(arguments)} arguments, got {len(values)}")
        return native(*[accept(name, kind, value) for (name, kind), value in zip(arguments, values)])

    call.__name__ = entry.name
    call.__doc__ = f"The compiled {entry.module}.{entry.name}: {entry.signature}."
    return call


_loaded: Kernels | None = None


def compiled_kernels() -> Kernels:
    """The compiled module of this install, loaded and checked on the first call of the process.

    Raises
    ------
    KernelsUnavailableError
        Missing, or older than its sources (one line naming the rebuild command).
    """
    global _loaded
    if _loaded is None:
        _loaded = Kernels(load_module(package_root()))
    return _loaded
