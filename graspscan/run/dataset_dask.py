"""A dataset's small objects as tasks on a Dask cluster (``--scheduler`` with several objects).

Each object is one task (``dataset_objects.run_object``) that loads and
samples its file on the worker. Where every worker sees the dataset folder
(a shared file system, probed when the executor starts: the driver writes a
file under ``_staging`` and asks every worker to read it back), a worker
writes the object's part and contacts under ``_staging`` itself and returns
only the counts and the names; the driver renames them into place. Where
some worker does not see it, the worker writes into a scratch folder of its
own and returns the two files' bytes, which the driver writes (the rows then
travel through the driver, as for a single object on a cluster). Either way
the files are those a local run writes.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterable, Iterator
from dataclasses import replace
from pathlib import Path

from ..errors import DistributedRunError
from .._version import __version__
from .dask import TASK_RETRIES, check_scheduler_address, import_distributed, worker_graspscan_version
from .dataset_objects import ObjectOutcome, ObjectTask, run_object


def _sees(path: str, token: str) -> bool:
    """On a worker: whether ``path`` holds ``token`` (the worker sees the driver's folder)."""
    try:
        return Path(path).read_text() == token
    except OSError:
        return False


def shared_folder(client, root: Path) -> bool:
    """Whether every worker of ``client``'s cluster sees ``root`` as the driver does (a probe file)."""
    staging = root / "_staging"
    staging.mkdir(parents=True, exist_ok=True)
    token = uuid.uuid4().hex
    probe = staging / f"probe-{token}"
    probe.write_text(token)
    try:
        seen = client.run(_sees, str(probe.resolve()), token)
    finally:
        probe.unlink(missing_ok=True)
    return bool(seen) and all(seen.values())


def _check_worker_versions(client) -> None:
    """Refuse a cluster whose workers run another graspscan (their parts would not be this version's)."""
    try:
        versions = client.run(worker_graspscan_version)
    except Exception as error:  # graspscan missing on a worker: unpickling the function fails
        raise DistributedRunError(f"the Dask workers cannot run graspscan ({error}); install graspscan {__version__} on every worker") from None
    wrong = sorted({version for version in versions.values() if version != __version__})
    if wrong:
        raise DistributedRunError(f"Dask workers run graspscan {', '.join(wrong)}, the driver {__version__}: install the same version everywhere")


class DaskObjects:
    """Runs object tasks on the cluster of ``scheduler``; outcomes come back as objects finish.

    ``shared`` (None: probed) says whether workers write into the dataset
    folder themselves (``shared_folder``).
    """

    def __init__(self, scheduler: str, root: Path, shared: bool | None = None):
        distributed = import_distributed()
        check_scheduler_address(scheduler)
        self.distributed = distributed
        try:
            self.client = distributed.Client(scheduler, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as error:
            raise DistributedRunError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
        try:
            self.client.wait_for_workers(1, timeout=30)
            _check_worker_versions(self.client)
            self.shared = shared_folder(self.client, Path(root)) if shared is None else shared
        except BaseException:
            self.client.close()
            raise
        self.run_id = uuid.uuid4().hex[:12]
        self.futures: list = []

    def run(self, tasks: Iterable[ObjectTask]) -> Iterator[ObjectOutcome]:
        self.futures = [
            self.client.submit(
                run_object, replace(task, source=task.source.resolve(), staging=task.staging.resolve(), carry_files=not self.shared),
                key=f"graspscan-object-{self.run_id}-{index}", pure=False, retries=TASK_RETRIES,
            )
            for index, task in enumerate(tasks)
        ]
        for future in self.distributed.as_completed(self.futures, loop=self.client.loop):
            try:
                yield future.result()
            except Exception as error:  # the task itself never raises: the cluster lost it for good
                raise DistributedRunError(f"the Dask cluster lost object task {future.key} ({type(error).__name__}: {error})") from None

    def close(self) -> None:
        try:
            pending = [future for future in self.futures if not future.done()]
            if pending:
                self.client.cancel(pending)
        finally:
            self.client.close()
