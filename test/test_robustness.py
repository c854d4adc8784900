"""The robustness benchmark (issue 16): bisection, the axes table, the cache's resume, --quick's
JSON, the same results for 1 and 2 workers, and a real Dask scheduler with two workers."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from balancer_bringup_scripts.cli_sim import main
from balancer_bringup_scripts.robustness.axes import AXES, BALANCE_BAND_DEG, STUDIES
from balancer_bringup_scripts.robustness.benchmark import Benchmark, Config
from balancer_bringup_scripts.robustness.execution import (
    ProgressBar,
    RunCache,
    SerialExecutor,
)
from balancer_bringup_scripts.robustness.outputs import write_rows
from balancer_bringup_scripts.robustness.runs import (
    RUN_ONLY_COLUMNS,
    Row,
    RunDescription,
    execute_run,
    variant,
)
from balancer_bringup_scripts.robustness.search import Bracket, bisect_boundary, sweep_side
from balancer_bringup_scripts.scenario import load_scenario

BIN = Path(sys.executable).parent


def test_bisection_finds_the_boundary_of_a_monotone_predicate() -> None:
    calls: list[float] = []

    def below(value: float) -> bool:
        calls.append(value)
        return value <= 0.3721

    bracket = bisect_boundary(below, 0.0, 1.0, 0.01)
    assert bracket.good <= 0.3721 < bracket.bad
    assert bracket.bad - bracket.good <= 0.01
    assert len(calls) <= math.ceil(math.log2(1.0 / 0.01))
    downward = bisect_boundary(lambda v: v >= -0.25, 0.0, -1.0, 0.001)
    assert downward.bad < -0.25 <= downward.good
    assert downward.good - downward.bad <= 0.001
    periods = bisect_boundary(lambda v: v <= 42.5, 0.0, 100.0, 1.0, integer=True)
    assert (periods.good, periods.bad) == (42.0, 43.0)


def test_a_sweep_brackets_the_first_failure_walking_out_from_the_nominal() -> None:
    outcomes = [(-0.4, False), (-0.2, True), (0.0, True), (0.2, True), (0.4, False)]
    high = sweep_side(outcomes, 0.0, True, 0.01)
    low = sweep_side(outcomes, 0.0, False, 0.01)
    assert high.bracket == Bracket(0.2, 0.4, 0.01)
    assert not high.censored
    assert low.bracket == Bracket(-0.2, -0.4, 0.01)
    edge = sweep_side([(0.0, True), (0.2, True), (0.4, None)], 0.0, True, 0.01)
    assert edge.bracket is None
    assert edge.boundary == 0.2
    assert edge.censored
    assert sweep_side([(0.0, False), (0.2, True)], 0.0, True, 0.01).boundary is None


def test_the_axes_make_the_variants_they_say() -> None:
    scenario = load_scenario('crouch')
    for axis in AXES.values():
        assert axis.levels, axis.name
        assert axis.quick_levels, axis.name
        assert axis.resolution > 0, axis.name
    assert len(AXES['model_m2'].levels) >= 11
    assert len(AXES['q1_offset'].levels) == 41
    heavier = AXES['model_m2'].apply(scenario, 0.2)
    assert heavier.robot.m2 == pytest.approx(1.2 * scenario.robot.m2)
    assert heavier.controller_model == scenario.controller_model  # the controller keeps its model
    late = AXES['delay'].apply(scenario, 7)
    assert late.imperfections.link is not None
    assert late.imperfections.link.delay == pytest.approx(7 * scenario.control_period)
    coarse = AXES['resolution_q1'].apply(scenario, 1.0)
    assert coarse.imperfections.encoders is not None
    assert coarse.imperfections.encoders[0].counts_per_rev == 360
    assert AXES['target'].nominal(scenario) == pytest.approx(-90.0)
    assert not AXES['pole'].applies_to('lqr')
    assert AXES['pole'].applies_to('angular_momentum')


def test_a_run_is_balanced_nominally_and_fails_with_a_large_bias() -> None:
    nominal = execute_run(RunDescription('straighten', 'angular_momentum', ()))
    assert nominal['outcome'] == 'balanced'
    assert nominal['fell'] is False
    assert abs(nominal['steady_state_error_q2_deg']) < BALANCE_BAND_DEG
    biased = execute_run(RunDescription('straighten', 'angular_momentum', (('bias_q1', 3.0),)))
    assert biased['outcome'] in ('off_target', 'fell')
    no_robot = RunDescription('straighten', 'lqr', (('model_lc2', 0.5),))  # lc2 > l2
    assert execute_run(no_robot)['outcome'] == 'invalid'
    loss = RunDescription('straighten', 'lqr', (('loss', 0.3),), seed=5)
    link = variant(loss).imperfections.link
    assert link is not None
    assert link.seed == 5  # seeded by the run, not by whoever runs it


class InterruptAfter:
    """A serial executor interrupted (as by Ctrl-C) after ``batches`` batches; counts runs."""

    def __init__(self, batches: int | None) -> None:
        self.batches = batches
        self.computed = 0

    @property
    def workers(self) -> int:
        return 1

    def run(self, batches: Sequence[list[RunDescription]]) -> Iterator[list[Row]]:
        for index, rows in enumerate(SerialExecutor().run(batches)):
            if self.batches is not None and index == self.batches:
                raise KeyboardInterrupt
            self.computed += len(rows)
            yield rows


def test_an_interrupted_benchmark_resumes_from_the_finished_rows(tmp_path: Path) -> None:
    config = Config(scenarios=('straighten',), controllers=('angular_momentum',),
                    studies=('model_m2', 'pole'), quick=True)
    cache_path = tmp_path / 'cache.jsonl'
    first = InterruptAfter(batches=3)
    with pytest.raises(KeyboardInterrupt):
        Benchmark(config, first, RunCache(cache_path), ProgressBar(False)).run()
    finished = len(cache_path.read_text(encoding='utf-8').splitlines())
    assert finished == first.computed > 0
    with cache_path.open('a', encoding='utf-8') as stream:
        stream.write('{"key": "cut in the mid')  # a kill may cut the last line
    resumed = InterruptAfter(batches=None)
    cache = RunCache(cache_path)
    assert cache.loaded == finished
    benchmark = Benchmark(config, resumed, cache, ProgressBar(False))
    results = benchmark.run()
    fresh = InterruptAfter(batches=None)
    again = Benchmark(config, fresh, RunCache(None), ProgressBar(False)).run()
    total = fresh.computed
    assert benchmark.cached == finished
    assert resumed.computed == total - finished
    assert [r.as_dict() for r in results] == [r.as_dict() for r in again]


def comparable(out: Path) -> list[dict[str, str]]:
    """runs.csv without the columns that say where and how fast each run went."""
    with (out / 'runs.csv').open(encoding='utf-8') as stream:
        return [{k: v for k, v in row.items() if k not in RUN_ONLY_COLUMNS}
                for row in csv.DictReader(stream)]


def rows_of(out: Path) -> list[dict[str, str]]:
    with (out / 'runs.csv').open(encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def robustness(out: Path, *args: str) -> list[dict[str, Any]]:
    """balancer-sim robustness in a process of its own (a LocalCluster's helper processes, e.g.
    multiprocessing's resource tracker, end with it, not with pytest); the JSON it wrote."""
    done = subprocess.run(
        [sys.executable, '-P', '-m', 'balancer_bringup_scripts.cli_sim', 'robustness', '--out',
         str(out), '--json', str(out / 'r.json'), '--quiet', *args],
        capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    result: list[dict[str, Any]] = json.loads((out / 'r.json').read_text(encoding='utf-8'))
    return result


@pytest.fixture(scope='module')
def quick_two(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict[str, Any]]]:
    out = tmp_path_factory.mktemp('quick2')
    return out, robustness(out, '--quick', '--workers', '2')


@pytest.mark.dask
@pytest.mark.slow
def test_quick_json_has_the_keys_and_sane_values(
        quick_two: tuple[Path, list[dict[str, Any]]]) -> None:
    out, results = quick_two
    controllers = {r['controller'] for r in results}
    assert controllers == {'angular_momentum', 'lqr'}
    by = {(r['controller'], r['axis']): r for r in results}
    for entry in results:
        assert {'controller', 'axis', 'boundary', 'success_fraction', 'runs'} <= entry.keys()
        assert 0.0 <= entry['success_fraction'] <= 1.0
        assert entry['runs'] > 0
    assert set(by) == {(c, s) for c in controllers for s in STUDIES
                       if STUDIES[s].applies_to(c)}
    rows = rows_of(out)
    nominal = [r for r in rows if r['controller'] == 'angular_momentum' and not r['values']]
    assert len(nominal) == 1
    assert nominal[0]['outcome'] == 'balanced'
    biased = [r for r in rows if r['controller'] == 'angular_momentum' and
              r['values'] == 'bias_q1=2']
    assert len(biased) == 1
    assert biased[0]['outcome'] != 'balanced'
    delay = by['angular_momentum', 'delay']
    assert 20 <= delay['boundary'] < 80  # 20 periods balance and 80 do not, in the quick sweep
    bias = by['angular_momentum', 'bias_q1']
    assert bias['boundary_low'] < 0.0 < bias['boundary'] < 2.0
    for name in ('basin_straighten.png', 'model_m2_x_delay_straighten.png'):
        assert (out / name).read_bytes()[:4] == b'\x89PNG'


@pytest.mark.os_level
@pytest.mark.dask
@pytest.mark.slow
def test_the_results_are_the_same_on_one_worker_and_on_two(
        quick_two: tuple[Path, list[dict[str, Any]]], tmp_path: Path) -> None:
    out_two, two = quick_two
    one = robustness(tmp_path, '--quick', '--workers', '1')
    assert one == two
    assert comparable(tmp_path) == comparable(out_two)
    assert len({row['worker'] for row in rows_of(out_two)}) == 2


def wait_for(predicate: Any, what: str, timeout: float = 60.0) -> None:
    """Poll ``predicate`` until true (a process coming up), failing after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out waiting for {what}')
        time.sleep(0.1)


@pytest.mark.os_level
@pytest.mark.dask
@pytest.mark.slow
def test_a_real_dask_scheduler_and_two_workers_give_the_local_result(tmp_path: Path) -> None:
    scheduler_file = tmp_path / 'scheduler.json'
    processes: list[subprocess.Popen[bytes]] = []
    logs = [(tmp_path / f'{name}.log').open('wb') for name in ('scheduler', 'w1', 'w2')]
    try:
        processes.append(subprocess.Popen(
            [str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', '0',
             '--no-dashboard', '--scheduler-file', str(scheduler_file)],
            stdout=logs[0], stderr=subprocess.STDOUT))
        wait_for(scheduler_file.exists, 'the scheduler file')
        wait_for(lambda: 'address' in json.loads(scheduler_file.read_text() or '{}'),
                 'the scheduler address')
        address = json.loads(scheduler_file.read_text())['address']
        for log in logs[1:]:
            processes.append(subprocess.Popen(
                [str(BIN / 'dask'), 'worker', address, '--nthreads', '1', '--no-nanny',
                 '--dashboard-address', '127.0.0.1:0', '--host', '127.0.0.1'],
                stdout=log, stderr=subprocess.STDOUT))
        from distributed import Client  # noqa: PLC0415 (only this test talks to a cluster)

        with Client(address, timeout='20s') as client:
            client.wait_for_workers(2, timeout=60)
        args = ('--quick', '--axes', 'delay,basin')
        remote = robustness(tmp_path / 'remote', *args, '--scheduler', address)
        local = robustness(tmp_path / 'local', *args, '--workers', '2')
        assert remote == local
        assert comparable(tmp_path / 'remote') == comparable(tmp_path / 'local')
        workers = {row['worker'].rsplit(':', 1)[1] for row in rows_of(tmp_path / 'remote')}
        assert workers == {str(p.pid) for p in processes[1:]}  # both did work, nobody else
        assert str(os.getpid()) not in workers
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in reversed(processes):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for log in logs:
            log.close()


@pytest.mark.parametrize(('args', 'message'), [
    (['--controllers', 'nope'], '--controllers: unknown controller'),
    (['--axes', 'delay,nope'], '--axes: unknown nope'),
    (['--workers', '-1'], '--workers must be 0'),
    (['--seed', '-3'], '--seed must be'),
    (['--scheduler', 'tcp://127.0.0.1:1', '--workers', '2'], 'not with --scheduler'),
])
def test_bad_options_are_refused_by_name(args: list[str], message: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    code = main(['robustness', '--out', str(tmp_path), '--axes', 'delay', *args])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / 'cache.jsonl').exists()


def test_every_run_is_written_as_csv_and_parquet_when_pyarrow_is_there(tmp_path: Path) -> None:
    rows = [execute_run(RunDescription('straighten', 'lqr', values, duration=1.0))
            for values in ((), (('delay', 3.0),), (('model_lc2', 0.5),))]
    written = write_rows(tmp_path, rows)
    table = rows_of(tmp_path)
    assert [row['key'] for row in table] == sorted(row['key'] for row in rows)
    assert {row['outcome'] for row in table} >= {'invalid'}
    assert written[0] == tmp_path / 'runs.csv'
    parquet = pytest.importorskip('pyarrow.parquet')
    assert written[1] == tmp_path / 'runs.parquet'
    assert parquet.read_table(written[1]).num_rows == len(rows)
