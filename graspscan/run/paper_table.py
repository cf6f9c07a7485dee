"""The paper's Table 1 experiment (§7.2) on this machine.

For each object: sample n contacts with the paper's facet scheme, take a
seeded random sample of G distinct grasps (or all C(n, 4)), and run the
unfiltered pipeline (exact test on every grasp) and the filtered pipeline
(filter, then the exact test on the survivors) on exactly the same grasps
with the same workers. The two must find the identical set of force-closure
grasps; the table reports times, speedup, #solution, #FP and specificity as
the paper does, plus the per-query cost of the filter and the exact test.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from .._version import __version__
from ..ranks import grasp_count, ranks_from_combinations
from .enumeration import GraspEnumeration
from ..errors import InvalidInputError
from ..surface.objects import is_cloud, load_object, sample_object
from ..record import Counts, SamplingOptions, WorkOptions

#: Grasps per object in a default run: the whole six-object run then takes
#: about two minutes on 2 cores (exact test ~60 us per grasp per core).
DEFAULT_BENCH_GRASPS = 200_000

#: The bundled objects of meshes/ (paper Figure 13 in spirit) and their normals.
BUNDLED_OBJECTS = (
    ("box", "face"),
    ("triangular_prism", "face"),
    ("l_prism", "face"),
    ("star_prism", "face"),
    ("stepped_cross", "face"),
    ("torus", "smooth"),  # the curved object: true surface normals, as the paper's parametric sampling
)

#: The paper's Table 1, for the side-by-side view.
PAPER_TIME_PER_QUERY_MS = {"filter": 0.0056, "exact": 3.6783}


@dataclass(frozen=True)
class BenchObject:
    name: str
    path: Path
    normals: str = "face"


@dataclass
class ObjectResult:
    """One row of the table; times in seconds of wall time."""

    name: str
    grasps: int
    unfiltered_s: float
    filtered_s: float
    speedup: float
    solutions: int
    false_positives: int
    specificity: float
    filter_us_per_query: float
    exact_us_per_query: float
    mismatches: int
    rejected_by_filter: int
    filtered_exact_checks: int
    unfiltered_solutions: int
    #: The filtered run again with ``--exact clarabel`` (Clarabel on every survivor), and each
    #: method's exact-stage CPU time per survivor (summed over the workers); ``to_clarabel``: the
    #: share of survivors the compiled method left to Clarabel in the filtered run.
    filtered_clarabel_s: float = math.nan
    exact_us_per_survivor: float = math.nan
    exact_us_per_survivor_clarabel: float = math.nan
    to_clarabel: float = math.nan
    clarabel_mismatches: int = 0


def bundled_meshes_folder() -> Path:
    """The folder that holds the six bundled meshes: the package data ``graspscan/meshes/``.

    The same folder in a wheel, an editable install and a source checkout (the
    repository's top-level ``meshes`` is a link to it). The current folder
    plays no part.

    Raises
    ------
    InvalidInputError
        The folder does not hold all six (a broken install).
    """
    folder = Path(str(resources.files("graspscan") / "meshes"))
    if all((folder / f"{name}.stl").is_file() for name, _ in BUNDLED_OBJECTS):
        return folder
    raise InvalidInputError(f"bundled meshes not found in {folder} (a broken install?): reinstall graspscan or name meshes explicitly")


def bundled_objects(meshes_dir: Path | None = None) -> list[BenchObject]:
    """The six bundled objects, from ``meshes_dir`` or ``bundled_meshes_folder()``."""
    folder = Path(meshes_dir) if meshes_dir is not None else bundled_meshes_folder()
    missing = [name for name, _ in BUNDLED_OBJECTS if not (folder / f"{name}.stl").is_file()]
    if missing:
        raise InvalidInputError(f"bundled meshes not found in {folder}: no {missing[0]}.stl")
    return [BenchObject(name, folder / f"{name}.stl", normals) for name, normals in BUNDLED_OBJECTS]


def object_for_path(path: Path, normals: str = "face") -> BenchObject:
    """A bench object for a mesh given on the command line.

    ``normals="auto"``: the bundled objects' own choice (smooth for the
    torus), face normals for any other mesh.
    """
    bundled = dict(BUNDLED_OBJECTS)
    name = path.name.split(".")[0]
    return BenchObject(name, path, bundled.get(name, "face") if normals == "auto" else normals)


def _run(enumeration: GraspEnumeration, on_chunk) -> tuple[np.ndarray, float]:
    """Run a pipeline; return the ranks of its force-closure grasps and the wall time."""
    started = time.perf_counter()
    found = []
    for batch in enumeration:
        combos = np.stack([batch.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)
        found.append(ranks_from_combinations(combos, len(enumeration.contacts)))
        if on_chunk:
            on_chunk(enumeration.counts)
    return np.concatenate(found) if found else np.zeros(0, np.int64), time.perf_counter() - started


def bench_object(
    item: BenchObject,
    *,
    n: int,
    mu: float,
    seed: int,
    grasps: int | None,
    workers: int | None,
    on_start: Callable[[str, int], None] | None = None,
    on_chunk: Callable[[Counts], None] | None = None,
    work: WorkOptions | None = None,
) -> ObjectResult:
    """Both pipelines on the same grasps of one object (``grasps=None``: all C(n, 4)).

    ``work``: what both compute (e.g. verdicts only, ``margin=False``; the filter is each pipeline's own).
    The contacts are the paper's facet scheme on a mesh (fps on a cloud), drawn from the generator of
    ``seed`` that then picks the grasps.
    """
    rng = np.random.default_rng(seed)
    obj = load_object(item.path)
    sampling = SamplingOptions(n=n, seed=seed, sampler=None if is_cloud(obj) else "facet", normals=item.normals)
    contacts = sample_object(obj, sampling, rng=rng)
    total = grasp_count(n)
    ranks = None if grasps is None or grasps >= total else np.sort(rng.choice(total, size=grasps, replace=False))
    work = WorkOptions() if work is None else work
    runs = {}
    for label, options in (
        ("unfiltered", replace(work, use_filter=False)),
        ("filtered", replace(work, use_filter=True)),
        ("filtered, clarabel", replace(work, use_filter=True, exact_method="clarabel")),
    ):
        if label == "filtered, clarabel" and work.exact_method == "clarabel":
            runs[label] = runs["filtered"]
            continue
        enumeration = GraspEnumeration(contacts, mu, workers=workers, ranks=ranks, work=options)
        if on_start:
            on_start(f"{item.name} {label}", enumeration.total)
        found, seconds = _run(enumeration, on_chunk)
        runs[label] = (enumeration, found, seconds)
    (plain, plain_found, plain_s), (filtered, filtered_found, filtered_s) = runs["unfiltered"], runs["filtered"]
    clarabel_run, clarabel_found, clarabel_s = runs["filtered, clarabel"]
    count = plain.total
    counts = filtered.counts
    rejected = counts.rejected_force + counts.rejected_torque
    non_closure = count - plain.counts.force_closure
    return ObjectResult(
        name=item.name,
        grasps=count,
        unfiltered_s=plain_s,
        filtered_s=filtered_s,
        speedup=plain_s / filtered_s if filtered_s > 0 else math.inf,
        solutions=counts.force_closure,
        false_positives=counts.exact_checks - counts.force_closure,
        specificity=rejected / non_closure if non_closure else 1.0,
        filter_us_per_query=filtered.timing.filter_s / count * 1e6,
        exact_us_per_query=plain.timing.exact_s / count * 1e6,
        mismatches=int(np.setxor1d(plain_found, filtered_found).size),
        rejected_by_filter=rejected,
        filtered_exact_checks=counts.exact_checks,
        unfiltered_solutions=plain.counts.force_closure,
        filtered_clarabel_s=clarabel_s,
        exact_us_per_survivor=filtered.timing.exact_s / max(counts.exact_checks, 1) * 1e6,
        exact_us_per_survivor_clarabel=clarabel_run.timing.exact_s / max(counts.exact_checks, 1) * 1e6,
        to_clarabel=counts.clarabel / max(counts.exact_checks, 1),
        clarabel_mismatches=int(np.setxor1d(clarabel_found, filtered_found).size),
    )


def average_row(results: list[ObjectResult]) -> dict:
    """Column means (the paper's "Avg." row); counts as means too."""
    rows = [asdict(r) for r in results]
    return {key: float(np.mean([row[key] for row in rows])) for key in rows[0] if key != "name"}


def machine_info(workers: int) -> dict:
    import clarabel

    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "workers": workers,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "clarabel": clarabel.__version__,
        "graspscan": __version__,
    }


def bench_report(results: list[ObjectResult], parameters: dict, workers: int) -> dict:
    """Every figure, as ``graspscan bench --json`` writes it."""
    return {
        "machine": machine_info(workers),
        "parameters": parameters,
        "objects": [asdict(r) for r in results],
        "average": average_row(results),
    }


TABLE_COLUMNS = (
    ("Object", "name", "{}"),
    ("Grasps", "grasps", "{:,.0f}"),
    ("Unfiltered (s)", "unfiltered_s", "{:,.2f}"),
    ("Filtered (s)", "filtered_s", "{:,.2f}"),
    ("Speedup", "speedup", "{:.2f}"),
    ("#Solution", "solutions", "{:,.0f}"),
    ("#FP", "false_positives", "{:,.0f}"),
    ("Specificity", "specificity", "{:.3f}"),
    ("Filter us/query", "filter_us_per_query", "{:.3f}"),
    ("Exact us/query", "exact_us_per_query", "{:.1f}"),
    ("Mismatches", "mismatches", "{:,.0f}"),
    ("Filtered, Clarabel only (s)", "filtered_clarabel_s", "{:,.2f}"),
    ("Exact us/survivor", "exact_us_per_survivor", "{:.1f}"),
    ("Clarabel us/survivor", "exact_us_per_survivor_clarabel", "{:.1f}"),
    ("To Clarabel", "to_clarabel", "{:.2%}"),
)


def table_rows(report: dict) -> list[list[str]]:
    """The table's cells, objects then the average row, formatted."""
    rows = []
    for row in report["objects"] + [{"name": "Avg.", **report["average"]}]:
        rows.append([fmt.format(row[key]) for _, key, fmt in TABLE_COLUMNS])
    return rows


def markdown_table(report: dict) -> str:
    header = [title for title, _, _ in TABLE_COLUMNS]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in table_rows(report)]
    machine = report["machine"]
    lines.append("")
    lines.append(
        f"Machine: {machine['cpu']}, {machine['cores']} cores, {machine['workers']} workers; Python {machine['python']}, "
        f"numpy {machine['numpy']}, Clarabel {machine['clarabel']}, graspscan {machine['graspscan']}."
    )
    return "\n".join(lines) + "\n"
