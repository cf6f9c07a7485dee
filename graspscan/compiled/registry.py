"""The compiled module's entry points with their explicit signatures: the one list the build and the tests read.

Each ``Entry`` names a kernel function of graspscan's source (``module``,
``name``) and the types of its arguments and result. The build (``build``)
compiles exactly these, with these signatures, into the extension module
``graspscan.compiled._kernels``; the loader (``loader``) checks every call's
arguments against the same types (a compiled function reads whatever memory
it is handed, so a float32 array or a strided view must never reach it);
the tests run each entry's Python source against its compiled form.

``SOURCES`` lists every file whose text the compiled code is made of: the
modules of the marked functions and of the constants they read. The build
records their sha256 in the module (``build_manifest``), and the loader
refuses a module whose sources have changed since.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ENTRY_POINTS", "EXTENSION", "SOURCES", "Array", "Entry", "Scalar", "source_digests"]

#: The extension module's name, and the exported function that returns its build manifest (JSON).
EXTENSION = "graspscan.compiled._kernels"
MANIFEST_FUNCTION = "build_manifest"


@dataclass(frozen=True)
class Scalar:
    """A scalar argument or result: ``kind`` is numba's name (f8, i8, b1)."""

    kind: str

    @property
    def numba(self) -> str:
        return self.kind

    def describe(self) -> str:
        return {"f8": "a float", "i8": "an int", "b1": "a bool"}[self.kind]


@dataclass(frozen=True)
class Array:
    """A C-contiguous array argument or result of ``ndim`` dimensions; ``out``: the kernel writes it."""

    kind: str
    ndim: int
    out: bool = False

    @property
    def numba(self) -> str:
        return f"{self.kind}[{', '.join([':'] * (self.ndim - 1) + ['::1'])}]"

    @property
    def dtype(self) -> str:
        return {"f8": "float64", "i8": "int64", "i1": "int8", "b1": "bool"}[self.kind]

    def describe(self) -> str:
        return f"a C-contiguous{' writeable' if self.out else ''} {self.dtype} array of {self.ndim} dimension{'s' * (self.ndim > 1)}"


F8, I8, B1 = Scalar("f8"), Scalar("i8"), Scalar("b1")


def f8(ndim: int, out: bool = False) -> Array:
    return Array("f8", ndim, out)


def i8(ndim: int, out: bool = False) -> Array:
    return Array("i8", ndim, out)


@dataclass(frozen=True)
class Entry:
    """One exported function: ``module.name`` compiled for ``arguments`` (name, type) returning ``returns``.

    ``returns`` is None (nothing), one type, or a tuple of types.
    """

    name: str
    module: str
    arguments: tuple[tuple[str, Scalar | Array], ...]
    returns: Scalar | Array | tuple[Scalar | Array, ...] | None = None

    @property
    def signature(self) -> str:
        """numba's signature string, e.g. ``Tuple((i1[::1], i8))(f8[:, ::1], i8)``."""
        if self.returns is None:
            result = "void"
        elif isinstance(self.returns, tuple):
            result = f"Tuple(({', '.join(kind.numba for kind in self.returns)}))"
        else:
            result = self.returns.numba
        return f"{result}({', '.join(kind.numba for _, kind in self.arguments)})"


FILTER_TOLERANCES = (("theta", F8), ("sign", F8), ("parallel", F8), ("coincident", F8))
EXACT_TOLERANCES = (
    ("rank", F8), ("margin_gap", F8), ("condition_guard", F8), ("sigma_shift", F8), ("max_iterations", I8),
    ("step_fraction", F8),
)

ENTRY_POINTS: tuple[Entry, ...] = (
    # The chunk worker's filter: ranks in, each grasp's reason, the survivors and the counts out.
    Entry(
        "filter_chunk", "graspscan.filter.chunks",
        (("points", f8(2)), ("normals", f8(2)), ("ranks", i8(1)), ("start", I8), ("count", I8), ("offsets", i8(1)),
         ("neighbours", i8(1)), ("centres", f8(2)), ("span_limit", F8), *FILTER_TOLERANCES, ("test", B1)),
        (Array("i1", 1), i8(2), i8(1), i8(1)),
    ),
    # The unranker: (K,) ranks to their (K, 4) combinations.
    Entry("combinations_of_ranks", "graspscan.filter.chunks", (("ranks", i8(1)), ("n", I8)), i8(2)),
    # The library's filter on gathered grasps, their validation and scaling in the same pass.
    Entry(
        "filter_grasps", "graspscan.filter.chunks",
        (("points", f8(3)), ("normals", f8(3)), ("bound", F8), *FILTER_TOLERANCES),
        (I8, I8, F8, Array("i1", 1)),
    ),
    # graspscan check: the five tests' outcomes of one grasp, no early exit.
    Entry("outcomes_of_grasp", "graspscan.filter.grasp", (("points", f8(2)), ("normals", f8(2)), *FILTER_TOLERANCES),
          Array("b1", 1)),
    # Grasps validated and scaled in one pass (the exact stage's input).
    Entry(
        "prepare_grasps", "graspscan.grasp_arrays",
        (("points", f8(3)), ("normals", f8(3)), ("bound", F8), ("scaled_points", f8(3, True)),
         ("unit_normals", f8(3, True))),
        (I8, I8, F8),
    ),
    # The exact stage: the interior-point method and its proofs, a friction per grasp.
    Entry(
        "decide_grasps", "graspscan.exact.kernels",
        (("points", f8(3)), ("normals", f8(3)), ("mus", f8(1)), ("taus", f8(1)), *EXACT_TOLERANCES, ("want_margin", B1),
         ("verdict", Array("i1", 1, True)), ("t_lo", f8(1, True)), ("t_hi", f8(1, True)), ("forces", f8(2, True)),
         ("iterations", i8(1, True))),
    ),
    # Each force-closure grasp's critical friction, bracketed by proofs (the same per-grasp set-up).
    Entry(
        "critical_frictions", "graspscan.exact.critical_kernels",
        (("points", f8(3)), ("normals", f8(3)), ("mu", F8), ("run_forces", f8(2)), ("run_t", f8(1)), ("margin", F8),
         *EXACT_TOLERANCES, ("factor", F8), ("floor", F8), ("rounding", F8), ("max_solves", I8), ("hi_out", f8(1, True)),
         ("lo_out", f8(1, True)), ("status", Array("i1", 1, True)), ("solves", i8(1, True))),
    ),
    # Closest surface points of the robust copies of contacts.
    Entry(
        "closest_on_mesh", "graspscan.surface.closest",
        (("triangles", f8(3)), ("centroids", f8(2)), ("radii", f8(1)), ("centres", f8(2)), ("moved", f8(3)),
         ("starts", i8(1)), ("candidates", i8(1)), ("slack", F8), ("floor", F8), ("on", f8(3, True)),
         ("faces", i8(2, True))),
    ),
    # A hand's inverse-kinematics step: the bounded least-squares problem's active-set method.
    Entry(
        "active_set_step", "graspscan.hand.step_kernels",
        (("h", f8(2)), ("g", f8(1)), ("c", f8(2)), ("d", f8(1)), ("working", Array("b1", 1, True)), ("x", f8(1, True)),
         ("tolerance", F8), ("dependent", F8)),
        I8,
    ),
    # A hand's inverse-kinematics run towards its centres and pads, every step in the kernel.
    Entry(
        "solve_pose", "graspscan.hand.ik_kernels",
        (("start", f8(1)), ("targets", f8(2)), ("normals", f8(2)), ("body_ints", i8(2)), ("body_frames", f8(2)),
         ("joint_ints", i8(2)), ("joint_frames", f8(2)), ("tips", f8(2)), ("fingers", i8(1)), ("free_qpos", I8),
         ("free_dof", I8), ("active", i8(1)), ("dof_qpos", i8(1)), ("limits", f8(2)), ("coupling", f8(2)),
         ("coupling_limits", f8(2)), ("max_iterations", I8), ("pad_aim", F8), ("pad_met", F8), ("aim_centre", F8),
         ("pad_weight", F8), ("first_damping", F8), ("least_damping", F8), ("max_damping", F8), ("shrink", F8),
         ("goal_cost", F8), ("stall_steps", I8), ("stall_fraction", F8), ("patience", I8),
         ("active_set_tolerance", F8), ("dependent_rows", F8), ("qpos", f8(1, True))),
        (I8, B1, F8),
    ),
)

#: The files the compiled module is made of (relative to the folder that holds the package).
SOURCES = (
    "graspscan/codes.py",
    "graspscan/grasp_arrays.py",
    "graspscan/compiled/build.py",
    "graspscan/compiled/marks.py",
    "graspscan/compiled/registry.py",
    "graspscan/filter/vectors.py",
    "graspscan/filter/force.py",
    "graspscan/filter/torque_sets.py",
    "graspscan/filter/torque.py",
    "graspscan/filter/grasp.py",
    "graspscan/filter/chunks.py",
    "graspscan/exact/certificate_kernels.py",
    "graspscan/exact/kernels.py",
    "graspscan/exact/critical_kernels.py",
    "graspscan/surface/closest.py",
    "graspscan/hand/step_kernels.py",
    "graspscan/hand/box_step_kernels.py",
    "graspscan/hand/ik_kernels.py",
)


def source_modules() -> list[str]:
    """``SOURCES`` as module names (``graspscan.filter.torque``)."""
    return [path.removesuffix(".py").replace("/", ".") for path in SOURCES]


def source_digests(root: Path) -> dict[str, str]:
    """The sha256 of each of ``SOURCES`` under ``root`` (the folder holding ``graspscan/``); "" for a missing file."""
    digests = {}
    for path in SOURCES:
        try:
            digests[path] = hashlib.sha256((root / path).read_bytes()).hexdigest()
        except OSError:
            digests[path] = ""
    return digests
