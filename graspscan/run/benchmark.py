"""``graspscan bench`` as a whole: its options checked, every object benched, the report written.

``paper_table`` holds the experiment (one object's unfiltered and filtered
pipelines on the same grasps, the table); this module turns a command's
options into a ``BenchRequest`` and runs it over the objects.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InvalidInputError, OptionConflictError
from ..io.files import write_atomically
from ..io.paths import check_outputs_are_not_inputs
from ..io.writer import check_lone_output
from ..surface.mesh import check_object_input
from ..validation import check_not_both, friction_angle_deg
from .paper_table import DEFAULT_BENCH_GRASPS, ObjectResult, bench_object, bench_report, bundled_objects, markdown_table, object_for_path
from ..record import Counts, ExecutionOptions, Friction, SamplingOptions, WorkOptions
from .enumeration import worker_count

#: ``--normals`` of bench: the bundled objects' own choice (smooth for the torus), or one for every mesh.
BENCH_NORMALS = ("auto", "face", "smooth")


@dataclass(frozen=True)
class BenchRequest:
    """Everything ``graspscan bench`` was asked to do (``None``: not given, the default applies).

    meshes : tuple of Path
        The objects; empty for the six bundled ones.
    n, seed : int or None
        Contacts per object and their sampling seed (``SamplingOptions``).
    mu : float
        Coulomb friction coefficient.
    grasps : int or None
        Random distinct grasps per object (None: ``DEFAULT_BENCH_GRASPS``);
        ``full`` takes all C(n, 4) instead.
    workers : int or None
        Worker processes (None: all cores).
    normals : {"auto", "face", "smooth"}
    margin : bool
        False: verdicts only, as ``enumerate --no-margin``.
    exact_method : {"auto", "clarabel"}
    json_path, markdown_path : Path or None
        Where to write every figure as JSON, the table as Markdown.
    """

    mu: float
    meshes: tuple[Path, ...] = ()
    n: int | None = None
    seed: int | None = None
    grasps: int | None = None
    full: bool = False
    workers: int | None = None
    normals: str = "auto"
    margin: bool = True
    exact_method: str = "auto"
    json_path: Path | None = None
    markdown_path: Path | None = None
    # the record's parts these options make, each checked once, here
    friction: Friction = field(init=False, repr=False)
    sampling: SamplingOptions = field(init=False, repr=False)
    execution: ExecutionOptions = field(init=False, repr=False)
    work: WorkOptions = field(init=False, repr=False)

    def __post_init__(self):
        check_not_both("--grasps", self.grasps, "--full", self.full)
        if self.normals not in BENCH_NORMALS:
            raise OptionConflictError("--normals must be auto, face or smooth")
        object.__setattr__(self, "friction", Friction(self.mu))
        object.__setattr__(self, "sampling", SamplingOptions.given(n=self.n, seed=self.seed).for_grasps())
        if self.grasps is not None and self.grasps < 1:
            raise InvalidInputError(f"--grasps must be >= 1, got {self.grasps}")
        object.__setattr__(self, "execution", ExecutionOptions(workers=self.workers))
        object.__setattr__(self, "work", WorkOptions(margin=self.margin, exact_method=self.exact_method))

    @property
    def sample(self) -> int | None:
        """Grasps per object, None for all of them."""
        return None if self.full else (self.grasps or DEFAULT_BENCH_GRASPS)


@dataclass(frozen=True)
class BenchRun:
    """A finished bench: the report (``bench_report``), each object's result, the workers it ran on."""

    request: BenchRequest
    report: dict
    results: list[ObjectResult]
    workers: int

    @property
    def mismatches(self) -> int:
        """Grasps on which the pipelines disagree: unfiltered vs filtered, auto vs Clarabel (0 when sound)."""
        return sum(r.mismatches + r.clarabel_mismatches for r in self.results)


def run_bench(
    request: BenchRequest,
    on_start: Callable[[int], None] | None = None,
    on_chunk: Callable[[Counts], None] | None = None,
) -> BenchRun:
    """Bench every object of ``request`` and write its JSON and Markdown files if asked for.

    ``on_start(total)`` is called before each pipeline with its grasp count,
    ``on_chunk(counts)`` after each of its chunks.

    Raises
    ------
    OutputError
        A JSON or Markdown file cannot be written: refused before any object
        is benched (``io.writer.check_lone_output``).
    """
    check_bench_paths(request)
    objects = [object_for_path(p, request.normals) for p in request.meshes] if request.meshes else bundled_objects()
    sampling, workers = request.sampling, worker_count(request.execution)
    results = [
        bench_object(
            item, n=sampling.n, mu=request.mu, seed=sampling.seed, grasps=request.sample, workers=workers,
            on_start=(lambda label, total: on_start(total)) if on_start else None, on_chunk=on_chunk,
            work=request.work,
        )
        for item in objects
    ]
    parameters = {
        "n": sampling.n, "mu": request.mu, "friction_angle_deg": friction_angle_deg(request.mu), "seed": sampling.seed,
        "grasps": "full" if request.full else request.sample, "meshes": [str(o.path) for o in objects],
        "margin": request.margin, "exact": request.exact_method,
    }
    report = bench_report(results, parameters, workers)
    if request.json_path:
        _write_text(request.json_path, json.dumps(report, indent=2) + "\n")
    if request.markdown_path:
        _write_text(request.markdown_path, markdown_table(report))
    return BenchRun(request, report, results, workers)


def check_bench_paths(request: BenchRequest) -> None:
    """Refuse, before any work, a mesh that is no readable file, then a JSON or Markdown path no file may be
    written to (or both the same file).

    Raises
    ------
    MeshError
        A mesh is missing, a folder, a fifo... (said first).
    OutputError
        One line naming the path.
    """
    for mesh in request.meshes:
        check_object_input(mesh)
    inputs = {f"mesh {index + 1}": path for index, path in enumerate(request.meshes)}
    outputs = {"JSON file": request.json_path, "Markdown file": request.markdown_path}
    for what, path in outputs.items():
        if path is not None:
            check_lone_output(path, inputs, what)
    check_outputs_are_not_inputs(outputs, {})


def _write_text(path: Path, text: str) -> None:
    write_atomically(path, lambda handle: handle.write(text.encode()))
