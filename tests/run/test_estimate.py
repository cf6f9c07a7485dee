"""The run's estimate is timed on the executor the run then uses: its pool, its workers, the machine's load.

Regression: it was timed in the calling process and divided by the number of
workers, without the pool's start (1.4 to 14 times low under load). Nothing
here asserts a duration: only where the sample ran and what the line says.
"""

from __future__ import annotations

import numpy as np
import pytest

from graspscan.constants import DEFAULT_MU
from graspscan.run import enumeration
from graspscan.run.executors import InProcessExecutor, ProcessPoolExecutor
from graspscan.record import run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX


class Recording:
    """An executor that remembers every task it was given."""

    def __init__(self, executor):
        self.executor, self.tasks, self.closed = executor, [], False

    def run(self, tasks):
        def seen():
            for task in tasks:
                self.tasks.append(task)
                yield task

        return self.executor.run(seen())

    def close(self) -> None:
        self.closed = True
        self.executor.close()


@pytest.fixture
def executors(monkeypatch) -> list[Recording]:
    made = []

    def recording(*args, **kwargs):
        made.append(Recording(real(*args, **kwargs)))
        return made[-1]

    real = enumeration.make_executor
    monkeypatch.setattr(enumeration, "make_executor", recording)
    return made


@pytest.mark.subprocess
@pytest.mark.parametrize(("workers", "kind"), [(2, ProcessPoolExecutor), (1, InProcessExecutor)])
def test_the_estimates_sample_runs_on_the_runs_own_executor_which_then_runs_the_chunks(tmp_path, executors, workers, kind,
                                                                                      monkeypatch):
    monkeypatch.setattr(enumeration, "ONE_PROCESS_SECONDS", 0.0)  # this small run on the pool all the same
    estimates = []
    request = run_record(output=tmp_path / "box.parquet", mu=DEFAULT_MU, mesh=BOX, n=20, chunk_size=500, workers=workers)
    summary = run_enumerate(request, on_estimate=estimates.append)
    assert len(executors) == 1 and isinstance(executors[0].executor, kind)  # one executor: the estimate's is the run's
    if kind is ProcessPoolExecutor:
        assert executors[0].executor.workers == workers
    tasks = executors[0].tasks
    sample = [task for task in tasks if isinstance(task, np.ndarray)]  # the sample: arrays of random ranks
    chunks = [task for task in tasks if not isinstance(task, np.ndarray)]
    assert sample and tasks[: len(sample)] == sample  # all of it before the first chunk
    assert chunks == [(a, min(a + 500, 4845)) for a in range(0, 4845, 500)]
    (estimate,) = estimates
    assert estimate.workers == workers and 0 < estimate.sampled <= sum(len(task) for task in sample)
    assert estimate.grasps == summary.total == 4845 and estimate.startup_s > 0
    assert summary.counts.grasps == 4845  # the sample's grasps are not counted as the run's
    assert executors[0].closed


def test_a_run_refused_after_its_estimate_stops_the_pool_it_started(tmp_path, executors):
    """More than 1e12 grasps without --yes: the estimate's executor is closed, nothing is written."""
    from graspscan.errors import InvalidInputError

    request = run_record(output=tmp_path / "big.parquet", mu=DEFAULT_MU, mesh=BOX, n=3000, workers=1)
    with pytest.raises(InvalidInputError, match="about .* on 1 worker"):
        run_enumerate(request, on_estimate=lambda estimate: None)
    assert len(executors) == 1 and executors[0].closed and list(tmp_path.iterdir()) == []
