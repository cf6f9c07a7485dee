"""Compile the kernels' Python source into the extension module, ahead of time (numba's ``pycc``).

Run by the package build (``setup.py``'s ``build_ext``: ``pip install .``,
``pip install -e .``, a wheel), never at run time: this is the only module
of graspscan that imports numba. ``compiler`` switches the marks on
(``marks.compile_marked``), imports the kernels' modules, and exports each
entry point of ``registry.ENTRY_POINTS`` with its signature, through a
trampoline that only calls the compiled function (so every line of kernel
code is compiled with the marks' options). The module also exports
``build_manifest()``: the sha256 of every source file, the target CPU and
the numba version, which the loader compares with the sources on import.

Target CPU: ``host`` by default, the machine that builds (its vector
instructions: about 10% faster than numba's generic x86-64 code on the exact
stage); ``GRASPSCAN_TARGET_CPU=generic`` (or an LLVM CPU name) builds for
other machines, e.g. a wheel to distribute.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
from pathlib import Path

from . import marks, registry

#: The environment variable that chooses the target CPU, and its default.
TARGET_CPU_VARIABLE = "GRASPSCAN_TARGET_CPU"
DEFAULT_TARGET_CPU = "host"


def target_cpu() -> str:
    """The CPU the build generates code for: ``GRASPSCAN_TARGET_CPU``, else ``host`` ("generic": numba's default)."""
    chosen = os.environ.get(TARGET_CPU_VARIABLE, DEFAULT_TARGET_CPU).strip() or DEFAULT_TARGET_CPU
    return "" if chosen == "generic" else chosen


def trampoline(function, arity: int):
    """A Python function of ``arity`` arguments that returns ``function(*arguments)``: what pycc exports.

    pycc compiles the exported function itself with its default options;
    this one holds no arithmetic, so every operation of the kernel is
    compiled by its mark, with ``marks.OPTIONS``.
    """
    names = ", ".join(f"a{index}" for index in range(arity))
    namespace = {"target": function}
    exec(f"def exported({names}):\n    return target({names})\n", namespace)  # noqa: S102 - generated, fixed text
    return namespace["exported"]


def compiler(cpu: str | None = None):
    """A ``numba.pycc.CC`` with every entry point of the registry (and the manifest) exported.

    Raises RuntimeError if a kernel module was imported before the marks
    were switched on (its functions would be plain Python, which numba
    cannot call), or if a marked function lives outside ``registry.SOURCES``.
    """
    from numba import njit
    from numba.pycc import CC

    early = [name for name in registry.source_modules() if name in sys.modules and name not in (__name__, marks.__name__, registry.__name__)]
    if early:
        raise RuntimeError(f"kernel modules imported before the build switched the marks on: {', '.join(early)}")
    marks.compile_marked(njit)
    root = Path(__file__).resolve().parents[2]
    cc = CC(registry.EXTENSION.rpartition(".")[2], source_module=sys.modules[__name__])
    cc.target_cpu = target_cpu() if cpu is None else cpu
    for entry in registry.ENTRY_POINTS:
        function = getattr(importlib.import_module(entry.module), entry.name)
        cc.export(entry.name, entry.signature)(trampoline(function, len(entry.arguments)))
    outside = marks.marked_modules() - set(registry.source_modules())
    if outside:
        raise RuntimeError(f"kernel functions outside registry.SOURCES: {', '.join(sorted(outside))}")
    import numba

    manifest = json.dumps({
        "sources": registry.source_digests(root),
        "target_cpu": cc.target_cpu or "generic",
        "numba": numba.__version__,
        "entries": [entry.name for entry in registry.ENTRY_POINTS],
    }, sort_keys=True)
    namespace = {"MANIFEST": manifest}  # a global: numba compiles it in as a constant
    exec(f"def {registry.MANIFEST_FUNCTION}():\n    return MANIFEST\n", namespace)  # noqa: S102 - generated, fixed text
    cc.export(registry.MANIFEST_FUNCTION, "unicode_type()")(namespace[registry.MANIFEST_FUNCTION])
    return cc


def literal_specialisations() -> list[str]:
    """Every compiled kernel function with a signature specialised on a constant (``Literal``) argument.

    numba compiles a function once more for each constant it is called with
    (``gamma(9)``, ``row(points, 0)``, a ``True``); the kernels pass variables
    or module constants instead, and the build refuses the first that does not.
    """
    from numba.core import types
    from numba.core.registry import CPUDispatcher

    found = []
    for name in sorted(marks.marked_modules()):
        for attribute, value in vars(sys.modules[name]).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name:
                for signature in value.signatures:
                    if any(isinstance(argument, types.Literal) for argument in signature):
                        found.append(f"{name}.{attribute}{signature}")
    return found


def prepare_extension(build_ext, ext) -> None:
    """Make setuptools' ``ext`` pycc's extension and compile the kernels into ``build_ext.build_temp``.

    The pycc extension's C sources (numba's runtime) and flags are copied
    onto ``ext``, whose object file numba then writes: the step pycc's own
    ``build_ext`` takes. Raises RuntimeError if the compiled code holds a
    literal specialisation.
    """
    cc = compiler()
    built = cc.distutils_extension()
    built.name = ext.name
    for attribute in ("sources", "depends", "define_macros", "include_dirs", "libraries", "library_dirs",
                      "extra_compile_args", "extra_link_args"):
        setattr(ext, attribute, getattr(built, attribute))
    built._prepare_object_files(build_ext)  # numba compiles the kernels here
    ext.extra_objects = built.extra_objects
    literal = literal_specialisations()
    if literal:
        raise RuntimeError("kernel functions compiled for a constant argument (pass a variable): " + "; ".join(literal))
