"""Runs of any size: chunks made lazily, exact 64-bit unranking, --ranks, --yes, uint32 ids, no import circle."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Iterator
from math import comb
from types import SimpleNamespace

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.cli import app
from graspscan.ranks import (
    MAX_CONTACTS,
    ChunkPlan,
    _binomial_table,
    chunk_ranges,
    combinations_from_ranks,
    grasp_count,
    ranks_from_combinations,
)
from graspscan.constants import DEFAULT_MU
from graspscan.contacts import Contacts
from graspscan.io.contacts_file import write_contacts_parquet
from graspscan.run.enumeration import GraspEnumeration, RunEstimate, duration_text, enumerate_grasps, grasps_text
from graspscan.errors import InvalidInputError
from graspscan.run.pair_run import LARGE_RUN_GRASPS, check_run_size
from tests.common import BOX, ROOT, find_cycle, import_graph, reachable, runner


def sphere_contacts(n: int, seed: int = 0) -> Contacts:
    """n random contacts on the unit sphere, normals pointing to its centre."""
    points = np.random.default_rng(seed).normal(size=(n, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    return Contacts(points, -points)


def unrank_reference(rank: int, n: int) -> tuple[int, ...]:
    """The lexicographic rank-th 4-combination of range(n), in Python integers: each contact by bisection.

    With ``left`` contacts still to choose from first..n-1, the combinations
    whose next contact is below x number C(n - first, left) - C(n - x, left).
    """
    combo, first = [], 0
    for left in range(4, 0, -1):
        lo, hi = first, n - left  # the largest x whose earlier combinations number at most rank
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if comb(n - first, left) - comb(n - mid, left) <= rank:
                lo = mid
            else:
                hi = mid - 1
        rank -= comb(n - first, left) - comb(n - lo, left)
        combo.append(lo)
        first = lo + 1
    return tuple(combo)


# --- chunks are made, never listed --------------------------------------------


def test_chunk_ranges_is_an_iterator_even_for_4e18_grasps():
    chunks = chunk_ranges(grasp_count(100_000), 50_000)
    assert isinstance(chunks, Iterator)
    assert next(chunks) == (0, 50_000) and next(chunks) == (50_000, 100_000)


def test_a_chunk_plan_computes_any_chunk_from_its_index():
    plan = ChunkPlan(7, 7 + 1000, 64)
    listed = list(plan.ranges())
    assert len(listed) == len(plan) == 16 and listed[0] == (7, 71) and listed[-1] == (967, 1007)
    assert all(a < b == c for (a, b), (c, _) in zip(listed, listed[1:]))
    assert [plan.chunk(i) for i in range(len(plan))] == listed
    assert list(plan.ranges(13)) == listed[13:]
    huge = ChunkPlan(0, grasp_count(100_000), 50_000)
    last = len(huge) - 1
    assert next(huge.ranges(last)) == huge.chunk(last) and huge.chunk(last)[1] == grasp_count(100_000)


def test_a_full_space_run_is_planned_in_constant_memory():
    """C(1000, 4) / 50,000 = 828,343 chunks: planned without listing one (a list of them was ~100 MB)."""
    contacts = sphere_contacts(1000)
    tracemalloc.start()
    try:
        enumeration = GraspEnumeration(contacts, DEFAULT_MU, workers=2)
        tasks = enumeration.tasks()
        first = next(tasks)
        last = next(enumeration.tasks(enumeration.chunk_count - 1))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert isinstance(tasks, Iterator) and enumeration.chunk_count == 828_343
    assert first == (0, 50_000) and last[1] == grasp_count(1000)
    assert peak < 2_000_000, f"planning took {peak / 1e6:.1f} MB"


def test_a_huge_n_run_over_a_small_rank_range_uses_little_memory_and_writes_uint32_ids():
    """n = 70,000 (C(n, 4) ~ 1e18) over ranks [A, A + 400): the chunks of that range only, uint32 ids."""
    contacts = sphere_contacts(70_000)
    start = grasp_count(70_000) - 1_000_000  # near the end: every contact id is above 65,535
    tracemalloc.start()
    try:
        run = enumerate_grasps(contacts, DEFAULT_MU, workers=1, chunk_size=150, ranks=range(start, start + 400))
        table = run.table()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20_000_000, f"peak {peak / 1e6:.1f} MB"
    assert run.counts.grasps == 400 and run.chunk_count == 3 and table.num_rows == run.counts.force_closure > 0
    assert all(str(table.schema.field(c).type) == "uint32" for c in "ijkl")
    combos = np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)
    ranks = ranks_from_combinations(combos, 70_000)
    assert (np.diff(ranks) > 0).all() and ranks.min() >= start and ranks.max() < start + 400
    assert combos.min() > 65_535


def test_a_resumed_rank_range_run_evaluates_only_the_chunks_left():
    run = enumerate_grasps(sphere_contacts(30), DEFAULT_MU, workers=1, chunk_size=100, ranks=range(250, 700))
    assert run.chunk_count == 5
    indices = [(index, result.start, result.stop) for index, result in run.results(first_chunk=3)]
    assert indices == [(3, 550, 650), (4, 650, 700)] and run.counts.grasps == 150


def test_a_chunk_is_evaluated_in_bounded_slices_with_the_same_result(monkeypatch):
    """A chunk of more than EVALUATION_BATCH grasps gives the rows and counts of evaluating it whole."""
    from graspscan.run import chunk as pipeline

    evaluator = pipeline.ChunkEvaluator(sphere_contacts(20), DEFAULT_MU)
    whole_range, whole_array = evaluator(100, 1900), evaluator.evaluate(np.arange(100, 1900, 3))
    monkeypatch.setattr(pipeline, "EVALUATION_BATCH", 250)
    for task, whole in (((100, 1900), whole_range), (np.arange(100, 1900, 3), whole_array)):
        sliced = pipeline.evaluate_task(evaluator, task)
        assert (sliced.start, sliced.stop, sliced.counts) == (whole.start, whole.stop, whole.counts)
        np.testing.assert_array_equal(sliced.combinations, whole.combinations)
        np.testing.assert_array_equal(sliced.margins, whole.margins)
    assert whole_range.counts.force_closure > 0


def test_sliced_chunks_keep_their_certificates_and_labels(monkeypatch):
    """The optional columns (forces, reasons, verdicts) survive the slicing of a chunk."""
    from graspscan.run import chunk as pipeline

    from graspscan.record import RowOptions, WorkOptions

    evaluator = pipeline.ChunkEvaluator(sphere_contacts(20), DEFAULT_MU, WorkOptions(certificates=True), RowOptions(labelled=1.0))
    whole = evaluator(100, 1900)
    monkeypatch.setattr(pipeline, "EVALUATION_BATCH", 250)
    sliced = pipeline.evaluate_task(evaluator, (100, 1900))
    assert len(sliced.combinations) == len(whole.combinations) == 1800  # labelled: every grasp is a row
    for name in ("reasons", "verdicts"):
        np.testing.assert_array_equal(getattr(sliced, name), getattr(whole, name))
    assert sliced.forces.shape == (1800, 12)
    np.testing.assert_array_equal(np.isnan(sliced.forces), np.isnan(whole.forces))


@pytest.mark.parametrize("ranks", [range(5, 5), range(0, 10, 2), range(0, grasp_count(30) + 1), range(-1, 3)])
def test_a_bad_rank_range_is_refused(ranks):
    with pytest.raises(InvalidInputError, match="rank range"):
        GraspEnumeration(sphere_contacts(30), DEFAULT_MU, workers=1, ranks=ranks)


def test_more_contacts_than_64_bit_ranks_can_number_are_refused_in_one_line():
    with pytest.raises(InvalidInputError, match=f"at most {MAX_CONTACTS:,} contacts"):
        GraspEnumeration(sphere_contacts(MAX_CONTACTS + 1), DEFAULT_MU, workers=1)
    assert grasp_count(MAX_CONTACTS) < 2**63 <= grasp_count(MAX_CONTACTS + 1)


def test_an_old_run_closes_checkpoint_segments_after_a_share_of_its_age(tmp_path, monkeypatch):
    """A run of 1e6 s (11 days) closes a segment after 1,000 s, not every 10 s: its segments grow as log(age)."""
    import pyarrow as pa

    from graspscan.run import checkpoint
    from graspscan.io.schema import grasp_schema
    from graspscan.record import Counts

    clock = [0.0]
    monkeypatch.setattr(checkpoint, "time", SimpleNamespace(monotonic=lambda: clock[0]))
    schema = grasp_schema(10)
    empty = pa.RecordBatch.from_pylist([], schema=schema)
    for interval, closes_after in ((10.0, 1000.0), (0.0, 0.0)):
        record = checkpoint.Checkpoint.start(tmp_path / f".{interval}", {"a": 1}, schema, resume=False, interval_s=interval)
        clock[0] = 1e6
        record.record(0, empty, Counts(grasps=1))
        clock[0] += 20
        record.record(1, empty, Counts(grasps=1))
        assert len(record.segments) == (2 if closes_after == 0 else 0)
        clock[0] += closes_after
        record.record(2, empty, Counts(grasps=1))
        assert record.segments[-1].stop == 3 and record.finished_counts.grasps == 3
        record.remove()
    assert checkpoint.SEGMENT_SHARE_OF_RUN * 1e6 == 1000.0


# --- exact unranking up to 100,000 contacts -----------------------------------


@pytest.mark.parametrize("n", [65_537, 100_000, MAX_CONTACTS])
def test_unranking_is_exact_for_large_n(n):
    """Against Python-integer unranking, at both ends, near block boundaries and at random ranks."""
    total = grasp_count(n)
    rng = np.random.default_rng(n)
    boundaries = [total - comb(n - x, 4) for x in (1, 2, n // 2, n - 5)]  # first ranks of i = 1, 2, ...
    ranks = [0, 1, total - 2, total - 1] + [b + d for b in boundaries for d in (-1, 0, 1)]
    ranks += [int(r) for r in rng.integers(0, total, 20, dtype=np.int64)]
    table = _binomial_table(n)
    assert [int(table[m, x]) for m in range(5) for x in (0, 3, n)] == [comb(x, m) for m in range(5) for x in (0, 3, n)]
    got = combinations_from_ranks(np.array(ranks, dtype=np.int64), n)
    assert [tuple(map(int, row)) for row in got] == [unrank_reference(r, n) for r in ranks]
    assert ranks_from_combinations(got, n).tolist() == ranks


# --- the estimate and the --yes refusal -----------------------------------------


def test_estimate_scales_a_timed_sample_to_the_run():
    enumeration = GraspEnumeration(sphere_contacts(60), DEFAULT_MU, workers=1, chunk_size=1000)
    estimate = enumeration.estimate(min_seconds=0.0)  # the first timed round is long enough: one round
    try:
        assert estimate.grasps == grasp_count(60) and 0 < estimate.sampled <= 1000 and estimate.workers == 1
        assert estimate.trusted and estimate.startup_s > 0
        assert estimate.seconds == pytest.approx(estimate.startup_s + estimate.grasps * estimate.seconds_per_grasp)
        assert estimate.describe().startswith(f"{grasps_text(grasp_count(60))} grasps, about ")
        assert estimate.describe().endswith("on 1 worker at this machine's rate")
        untimed = enumeration.estimate(min_seconds=1e9, max_share=0.001)  # never long enough, nor allowed to grow
        assert not untimed.trusted and untimed.sampled <= 0.001 * grasp_count(60)
        assert untimed.describe() == f"{grasps_text(grasp_count(60))} grasps on 1 worker: too quick to time well"
    finally:
        enumeration.close()


def test_run_estimate_reads_as_grasps_and_a_rounded_duration():
    estimate = RunEstimate(grasps=3_374_999_250_000, seconds_per_grasp=7.4e-6, sampled=4000, workers=2)
    assert estimate.describe() == "3,374,999,250,000 grasps, about 290 days on 2 workers at this machine's rate"
    assert [duration_text(s) for s in (0.42, 12.3, 2280, 11_880, 5e13)] == [
        "0.42 s", "12 s", "38 min", "3.3 h", "1,600,000 years"
    ]
    # every digit, as the summary line counts them (the estimate said 6.5e07 where the summary said 64,684,950)
    assert grasps_text(3_921_225) == "3,921,225" and grasps_text(64_684_950) == "64,684,950"
    assert grasps_text(4_166_416_671_249_975_000) == "4,166,416,671,249,975,000"


def test_a_run_over_1e12_grasps_is_refused_in_one_line_without_yes(tmp_path):
    out = tmp_path / "big.parquet"
    result = runner.invoke(app, ["enumerate", str(BOX), "-n", "3000", "-o", str(out), "--workers", "1"])
    assert result.exit_code == 1
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and "3,368,254,124,250 grasps, about" in lines[0] and "--yes" in lines[0], result.output
    assert list(tmp_path.iterdir()) == []  # no output, no checkpoint
    assert grasp_count(3000) > LARGE_RUN_GRASPS >= grasp_count(1000)


def test_yes_lets_a_large_run_past_the_size_check(monkeypatch):
    big = GraspEnumeration(sphere_contacts(3000), DEFAULT_MU, workers=1)
    check_run_size(big.total, True)  # confirmed: no error
    with pytest.raises(InvalidInputError, match="give --yes"):
        check_run_size(big.total, False)


def test_ranks_option_runs_part_of_a_large_space_and_records_it(tmp_path):
    """-n 3000 --ranks A:B needs no --yes (3000 grasps); the estimate line comes before the first chunk."""
    out = tmp_path / "part.parquet"
    start = grasp_count(3000) // 2
    result = runner.invoke(
        app, ["enumerate", str(BOX), "-n", "3000", "--ranks", f"{start}:{start + 3000}", "-o", str(out), "--workers", "1"]
    )
    assert result.exit_code == 0, result.output
    assert "3,000 grasps on 1 worker: too quick to time well" in result.output  # a sample of 5% of 3,000 takes no time
    meta = json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])
    assert meta["ranks"] == [start, start + 3000] and meta["counts"]["grasps"] == 3000


@pytest.mark.parametrize("text", ["12", "a:b", "1:2:3"])
def test_a_malformed_ranks_option_is_a_usage_error(text):
    result = runner.invoke(app, ["enumerate", str(BOX), "-n", "10", "--ranks", text])
    assert result.exit_code == 2 and "--ranks takes A:B" in result.output


def test_a_contacts_file_of_70000_writes_uint32_ids(tmp_path):
    source = tmp_path / "c70k.parquet"
    write_contacts_parquet(sphere_contacts(70_000), source)
    out = tmp_path / "g.parquet"
    result = runner.invoke(
        app, ["enumerate", "--contacts", str(source), "--ranks", "0:500", "-o", str(out), "--workers", "1", "-q"]
    )
    assert result.exit_code == 0, result.output
    grasps = pq.read_table(out)
    assert grasps.num_rows > 0 and all(str(grasps.schema.field(c).type) == "uint32" for c in "ijkl")
    assert str(pq.read_schema(tmp_path / "g.contacts.parquet").field("id").type) == "uint32"


def test_graspscan_modules_import_each_other_without_a_circle():
    graph = import_graph()
    assert {"graspscan.run.chunk", "graspscan.run.dask", "graspscan.run.checkpoint"} <= set(graph)
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))
    # the chunk worker knows no executor: the executors depend on it
    assert not reachable(graph, "graspscan.run.chunk") & {"graspscan.run.dask", "graspscan.run.executors"}
    assert "graspscan.run.chunk" in graph["graspscan.run.dask"] and "graspscan.run.chunk" in graph["graspscan.run.executors"]


def test_the_cycle_finder_finds_a_circle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]


@pytest.mark.subprocess
@pytest.mark.long  # the default run has test_dask's install-hint test on the same unimportable dask
def test_the_core_imports_and_runs_with_dask_unimportable():
    """With dask and distributed blocked, every core module imports and a run works, and none tries to import them."""
    script = (
        "import sys\n"
        "attempts = []\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('dask', 'distributed'):\n"
        "            attempts.append(name)\n"
        "            raise ImportError(name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import graspscan.run.chunk, graspscan.run.enumeration, graspscan.run.executors, graspscan.run.driver, graspscan.run.checkpoint\n"
        "import graspscan, graspscan.cli, numpy as np\n"
        "graspscan.cli.app(['enumerate', '--help'], standalone_mode=False)\n"
        "p = np.random.default_rng(0).normal(size=(8, 3)); p /= np.linalg.norm(p, axis=1, keepdims=True)\n"
        "table = graspscan.enumerate_grasps(graspscan.Contacts(p, -p), 0.3, workers=1).table()\n"
        "print(table.num_rows, attempts, sorted(m for m in sys.modules if m.startswith('graspscan.dask')))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1].split(" ", 1)[1] == "[] []"


# --- examples/peak_memory.sh passes signals on -------------------------------------


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.subprocess
def test_peak_memory_script_passes_signals_to_the_command(tmp_path, signum):
    """A signal to the script stops the command it runs (which, started plainly in the background, it would not)."""
    marker = tmp_path / "pid"
    child = f"import os, time; open({str(marker)!r}, 'w').write(str(os.getpid())); time.sleep(60)"
    script = subprocess.Popen(
        ["bash", str(ROOT / "examples" / "peak_memory.sh"), sys.executable, "-c", child],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as started from a terminal
    )
    deadline = time.monotonic() + 30
    while not (marker.exists() and marker.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    pid = int(marker.read_text())
    script.send_signal(signum)
    try:
        _, stderr = script.communicate(timeout=20)
    finally:
        if script.poll() is None:
            script.kill()
    alive = True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        alive = False
    if alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive, "the command outlived the script"
    assert script.returncode == 128 + signum and "peak resident memory" in stderr
