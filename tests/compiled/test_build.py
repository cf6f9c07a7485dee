"""The compiled module: built from the registry, refused when missing or stale, its machine code free of FMA."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from graspscan.compiled import loader, marks, registry
from graspscan.compiled.loader import compiled_kernels
from graspscan.errors import KernelsUnavailableError
from tests.common import BOX, ROOT


def manifest() -> dict:
    return compiled_kernels().manifest


def test_every_entry_point_of_the_registry_is_in_the_module_and_nothing_else():
    module = compiled_kernels().module
    exported = {name for name in dir(module) if not name.startswith("_")}
    assert {entry.name for entry in registry.ENTRY_POINTS} | {registry.MANIFEST_FUNCTION} == exported
    assert manifest()["entries"] == [entry.name for entry in registry.ENTRY_POINTS]
    assert 6 <= len(registry.ENTRY_POINTS) <= 10  # a few entry points, not one per helper and argument kind


def test_the_manifest_holds_every_source_and_this_tree_is_what_was_built():
    assert sorted(manifest()["sources"]) == sorted(registry.SOURCES)
    assert loader.stale_sources(manifest(), loader.package_root()) == []
    assert manifest()["target_cpu"] == "host"  # a source build targets the machine that builds it


def test_every_module_with_a_kernel_mark_is_a_listed_source():
    marked = set()
    for path in (ROOT / "graspscan").rglob("*.py"):
        if re.search(r"^@(kernel|inlined)\b", path.read_text(), re.MULTILINE):
            marked.add(path.relative_to(ROOT).as_posix())
    assert marked and marked <= set(registry.SOURCES)


def copy_of_the_package(tmp_path: Path) -> Path:
    """A copy of the source tree (package, pyproject.toml, setup.py) with the built module: a root to check."""
    root = tmp_path / "tree"
    shutil.copytree(ROOT / "graspscan", root / "graspscan", ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "setup.py"):
        shutil.copy2(ROOT / name, root / name)
    return root


def test_a_kernel_source_edited_since_the_build_is_named_with_the_rebuild_command(tmp_path):
    root = copy_of_the_package(tmp_path)
    torque = root / "graspscan" / "filter" / "torque.py"
    torque.write_text(torque.read_text().replace("return Reason.PASSED", "return Reason.PASSED  # edited"))
    assert loader.stale_sources(manifest(), root) == ["graspscan/filter/torque.py"]
    with pytest.raises(KernelsUnavailableError) as refused:
        loader.load_module(root)
    message = str(refused.value)
    assert "\n" not in message and "graspscan/filter/torque.py changed since the build" in message
    assert message.endswith(f"rebuild them with pip install -e {root}")


def test_a_missing_module_is_one_line_naming_the_build_command(tmp_path):
    with pytest.raises(KernelsUnavailableError) as refused:
        loader.load_module(ROOT, "graspscan.compiled._not_built")
    message = str(refused.value)
    assert "\n" not in message and message.startswith("graspscan's compiled kernels are missing")
    assert message.endswith(f"build them with pip install -e {ROOT}")
    assert loader.rebuild_command(tmp_path).startswith("pip install --force-reinstall")  # an install, not a source tree


@pytest.mark.subprocess
def test_the_command_line_refuses_a_stale_module_in_one_line_and_writes_nothing(tmp_path):
    """A copy of the tree with its built module and one kernel source edited: exit 1, one line, no output."""
    root = copy_of_the_package(tmp_path)
    vectors = root / "graspscan" / "filter" / "vectors.py"
    vectors.write_text(vectors.read_text() + "\n# edited after the build\n")
    environment = {**os.environ, "PYTHONPATH": str(root)}
    output = tmp_path / "out.parquet"
    done = subprocess.run(
        [sys.executable, "-m", "graspscan", "enumerate", str(BOX), "-n", "8", "-o", str(output)],
        capture_output=True, text=True, env=environment, cwd=tmp_path,
    )
    assert done.returncode == 1, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "graspscan/filter/vectors.py changed since the build" in lines[0], done.stderr
    assert f"pip install -e {root}" in lines[0] and not output.exists()


def test_a_call_with_the_wrong_array_kind_is_refused_before_it_reaches_compiled_code():
    kernels = compiled_kernels()
    with pytest.raises(TypeError, match="ranks must be a C-contiguous int64 array"):
        kernels.combinations_of_ranks(np.arange(3, dtype=np.int32), 10)
    with pytest.raises(TypeError, match="not C-contiguous"):
        kernels.combinations_of_ranks(np.arange(6, dtype=np.int64)[::2], 10)
    frozen = np.zeros((2, 4, 3))
    frozen.flags.writeable = False
    with pytest.raises(TypeError, match="scaled_points must be a C-contiguous writeable float64"):
        kernels.prepare_grasps(np.ones((2, 4, 3)), np.ones((2, 4, 3)), 1e9, frozen, np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match=r"shape \(K, 4, 3\)"):  # shapes are the kernels' own check
        kernels.prepare_grasps(np.ones((2, 3, 3)), np.ones((2, 3, 3)), 1e9, np.zeros((2, 3, 3)), np.zeros((2, 3, 3)))
    np.testing.assert_array_equal(kernels.combinations_of_ranks(np.arange(2, dtype=np.int64), 5), [[0, 1, 2, 3], [0, 1, 2, 4]])


FUSED = re.compile(r"\bv?f(n)?m(add|sub)[0-9a-z]*\b", re.IGNORECASE)


def disassembly(path: Path) -> str:
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("objdump is not installed (binutils)")
    return subprocess.run([objdump, "-d", "--no-show-raw-insn", str(path)], capture_output=True, text=True, check=True).stdout


def test_the_modules_machine_code_has_no_fused_multiply_add():
    """certificate.py's rounding analysis counts one rounding per operation; a contraction would round once for two.

    The positive control: the same search finds the FMA that gcc emits for
    a * b + c when told to contract, so the search can fail.
    """
    code = disassembly(Path(compiled_kernels().module.__file__))
    assert "sqrtsd" in code  # this is the kernels' code, not an empty file
    assert not FUSED.search(code), FUSED.search(code).group(0)
    assert "fastmath" not in marks.OPTIONS


@pytest.mark.subprocess
def test_the_fma_search_finds_a_contracted_multiply_add(tmp_path):
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        pytest.skip("no C compiler")
    source = tmp_path / "fma.c"
    source.write_text("double f(double a, double b, double c) { return a * b + c; }\n")
    subprocess.run([gcc, "-O2", "-mfma", "-ffp-contract=fast", "-c", str(source), "-o", str(tmp_path / "fma.o")], check=True)
    assert FUSED.search(disassembly(tmp_path / "fma.o"))


LITERAL_PROBE = """
import sys
from numba import njit
from graspscan.compiled import build, marks
marks.compile_marked(njit)
sys.path.insert(0, sys.argv[1])
import literal_probe
literal_probe.caller(3.0)
print("\\n".join(build.literal_specialisations()))
"""


@pytest.mark.subprocess
def test_the_build_finds_a_kernel_compiled_for_a_constant_argument(tmp_path):
    """numba compiles a function once more per constant it is called with; the build refuses that."""
    (tmp_path / "literal_probe.py").write_text(
        "from graspscan.compiled.marks import kernel\n\n"
        "@kernel\ndef scaled(x, k):\n    return x * k\n\n"
        "@kernel\ndef caller(x):\n    return scaled(x, 2) + scaled(x, x)\n"
    )
    done = subprocess.run([sys.executable, "-c", LITERAL_PROBE, str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    found = done.stdout.strip().splitlines()
    assert len(found) == 1 and found[0].startswith("literal_probe.scaled(float64, Literal[int](2))"), found


def test_every_entry_points_source_function_takes_the_registrys_arguments():
    """The registry names each entry's Python source: its parameters are the signature's, in order (no stale entry)."""
    import importlib
    import inspect

    for entry in registry.ENTRY_POINTS:
        function = getattr(importlib.import_module(entry.module), entry.name)
        assert list(inspect.signature(function).parameters) == [name for name, _ in entry.arguments], entry.name
        assert entry.signature.count("(") >= 1 and entry.module in registry.source_modules()
