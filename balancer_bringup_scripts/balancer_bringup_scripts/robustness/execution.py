"""Running descriptions: through Dask (a LocalCluster, or a cluster at --scheduler), in batches,
with a cache of finished rows keyed by each description, and a progress bar with an ETA.

The rows depend on the descriptions alone (:mod:`.runs`): the same whatever the number of
workers or the order they finish in. The cache is a JSON-lines file appended as each batch comes
back, so a benchmark killed halfway resumes from the rows already written.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol

from balancer_bringup_scripts.robustness.runs import Row, RunDescription, execute_batch
from balancer_plant.errors import ParameterError

TASKS_PER_WORKER = 8
"""Batches per worker and round: small enough to balance the load, big enough to amortise the
per-task overhead (a few ms each with Dask) over runs of a few ms."""
MAX_BATCH = 256
"""Most runs in one task."""


class Executor(Protocol):
    """Runs batches of descriptions somewhere; yields each batch's rows as it finishes."""

    @property
    def workers(self) -> int:
        """How many runs go at once (to size the batches)."""
        ...

    def run(self, batches: Sequence[list[RunDescription]]) -> Iterator[list[Row]]:
        """Yield the rows of every batch, in the order they finish."""
        ...


class SerialExecutor:
    """In this process, one batch after the other (``--workers 0``: no Dask, e.g. to profile)."""

    @property
    def workers(self) -> int:
        """One: this process."""
        return 1

    def run(self, batches: Sequence[list[RunDescription]]) -> Iterator[list[Row]]:
        """Yield each batch's rows in turn."""
        for batch in batches:
            yield execute_batch(batch)


class DaskExecutor:
    """Batches as tasks of a dask.distributed Client: a LocalCluster or an existing scheduler."""

    def __init__(self, client: Any) -> None:
        self.client = client

    @property
    def workers(self) -> int:
        """Workers the scheduler has now (at least 1, to size the batches)."""
        return max(len(self.client.scheduler_info(n_workers=-1).get('workers', {})), 1)

    def run(self, batches: Sequence[list[RunDescription]]) -> Iterator[list[Row]]:
        """Submit every batch, yield their rows as they complete."""
        from distributed import as_completed  # noqa: PLC0415 (Dask loads only when used)

        futures = [self.client.submit(execute_batch, batch, pure=False) for batch in batches]
        for future in as_completed(futures):
            yield future.result()


@contextlib.contextmanager
def open_executor(scheduler: str | None, workers: int) -> Iterator[Executor]:
    """The executor for ``--scheduler`` (an address) or ``--workers`` N local processes.

    ``workers == 0`` runs in this process; a LocalCluster has one single-threaded worker process
    per core asked for (the runs hold the GIL), listening on 127.0.0.1 only, no dashboard.
    """
    if workers < 0:
        raise ParameterError(f'--workers must be 0 (in this process) or more, got {workers}')
    if scheduler is None and workers == 0:
        yield SerialExecutor()
        return
    try:
        from distributed import Client, LocalCluster  # noqa: PLC0415
    except ImportError:
        raise ParameterError('the robustness benchmark needs dask.distributed '
                             '(pip install distributed; see requirements.txt), or --workers 0'
                             ) from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout='10s')
        except (OSError, TimeoutError, ValueError) as error:
            raise ParameterError(f'--scheduler {scheduler}: cannot connect: {error}') from None
        with client:
            client.wait_for_workers(1, timeout=30)
            yield DaskExecutor(client)
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host='127.0.0.1', dashboard_address=None) as cluster, \
            Client(cluster) as client:
        yield DaskExecutor(client)


def batches_of(descriptions: Sequence[RunDescription], workers: int) -> list[list[RunDescription]]:
    """Split into about TASKS_PER_WORKER batches per worker, each at most MAX_BATCH runs.

    Consecutive descriptions (one controller, one study) cost alike, so batches are taken in
    stride (every n-th) to spread the slow runs (Python-engine laws) over the tasks.
    """
    if not descriptions:
        return []
    count = min(max(workers * TASKS_PER_WORKER, -(-len(descriptions) // MAX_BATCH)),
                len(descriptions))
    return [list(descriptions[i::count]) for i in range(count)]


class RunCache:
    """Finished rows by description key, in a JSON-lines file (``None``: no cache)."""

    def __init__(self, path: Path | None, fresh: bool = False) -> None:
        self.path = path
        self.rows: dict[str, Row] = {}
        self.loaded = 0
        """Rows read from the file at the start (finished by an earlier run)."""
        if path is None:
            return
        if fresh and path.exists():
            path.unlink()
        if path.exists():
            for line in path.read_text(encoding='utf-8').splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # the last line of a killed run may be cut
                    continue
                if isinstance(row, dict) and 'key' in row:
                    self.rows[row['key']] = row
        self.loaded = len(self.rows)

    def add(self, rows: list[Row]) -> None:
        """Keep ``rows`` and append them to the file at once (a kill loses no finished batch)."""
        for row in rows:
            self.rows[row['key']] = row
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open('a', encoding='utf-8') as stream:
            stream.writelines(json.dumps(row, sort_keys=True) + '\n' for row in rows)
            stream.flush()
            os.fsync(stream.fileno())


class ProgressBar:
    """``label [#####.....] done/total runs, elapsed, ETA`` on stderr, at most twice a second.

    On a terminal the line is rewritten in place; elsewhere (a CI log) at most every 10 %.
    """

    WIDTH = 30

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.in_place = sys.stderr.isatty()
        self.label = ''
        self.total = self.done = 0
        self.start = time.perf_counter()
        self._last = 0.0
        self._tenth = -1

    def phase(self, label: str, total: int) -> None:
        """Start a phase (the sweep, a bisection round) of ``total`` runs to compute."""
        self.label, self.total, self.done = label, total, 0
        self.start, self._tenth = time.perf_counter(), -1
        self._show(force=True)

    def advance(self, runs: int) -> None:
        """``runs`` more runs finished."""
        self.done += runs
        self._show(force=self.done >= self.total)

    def _show(self, force: bool) -> None:
        if not self.enabled or not self.total:
            return
        now = time.perf_counter()
        fraction = self.done / self.total
        tenth = int(fraction * 10)
        if not force and (now - self._last < 0.5 if self.in_place else tenth == self._tenth):
            return
        self._last, self._tenth = now, tenth
        elapsed = now - self.start
        eta = (f'{elapsed / self.done * (self.total - self.done):.0f} s' if self.done
               else '?')
        filled = round(fraction * self.WIDTH)
        text = (f'{self.label} [{"#" * filled}{"." * (self.WIDTH - filled)}] '
                f'{self.done}/{self.total} runs, {elapsed:.1f} s, ETA {eta}')
        end = '\n' if self.done >= self.total or not self.in_place else ''
        print(f'\r{text}' if self.in_place else text, end=end, file=sys.stderr, flush=True)
