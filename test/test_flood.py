"""A stranger on the graph's domain (issue 14): a flood of refused input cannot stall lockstep
(item 4), and plausible messages without the run token are refused (item 1). The stranger
publishes as fast as one Python process can from before the bringup starts until 10 s after DDS
matched it with the graph (a run can end before a new participant is discovered on a loaded
machine: the flood must reach it, docs/failure.md); the run's metrics equal those of the same run
without it, and the refusals were said."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.os_level]

FLOODER = Path(__file__).with_name('flooder.py')
FLOOD_SECONDS = 10.0
RUN = ('straighten', '--duration', '0.5', '--single-process', '--quiet')


def bringup(folder: Path, kind: str = '', topics: tuple[str, ...] = ()
            ) -> tuple[dict[str, object], str, dict[str, Any]]:
    """The metrics, the output and the flooder's counts of a short lockstep run (flooded with
    ``kind`` on ``topics`` from before the bringup starts, if given)."""
    folder.mkdir()
    flooder = None
    process = None
    try:
        if kind:
            flooder = subprocess.Popen([sys.executable, '-P', str(FLOODER), str(FLOOD_SECONDS),
                                        kind, *topics], stdout=subprocess.PIPE, text=True)
            assert flooder.stdout is not None
            assert flooder.stdout.readline().strip() == 'flooding'
            flood_start = time.monotonic()
        process = subprocess.Popen(
            [sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.bringup', *RUN,
             '--bag', str(folder / 'bag'), '--json', str(folder / 'm.json')],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=folder)
        stdout, stderr = process.communicate(timeout=180)
        run_end = time.monotonic()
        sent: dict[str, Any] = {}
        if flooder is not None:  # the flood lasts its 10 s from discovery, however long the run
            sent = json.loads(flooder.communicate(timeout=FLOOD_SECONDS + 90)[0]
                              .splitlines()[-1])
            # The flood reached the graph only if the flooder saw a reader before the run ended.
            first = sent['first_match']
            sent['matched_after_the_run'] = (first is None
                                             or flood_start + float(first) > run_end)
    finally:
        for child in (process, flooder):
            if child is not None and child.poll() is None:
                child.kill()
                child.wait()
    output = stdout + stderr
    assert process.returncode == 0, output
    metrics: dict[str, object] = json.loads((folder / 'm.json').read_text(encoding='utf-8'))
    return metrics, output, sent


@pytest.mark.parametrize(('kind', 'topics', 'refused'), [
    pytest.param('plausible', ('/hip_command', '/joint_states/estimated'),
                 ('plant/hip_command token', 'controller/joint_states/estimated token'),
                 id='plausible-commands-and-estimates-without-the-token'),
    pytest.param('refused', ('/hip_command', '/joint_states/estimated', '/joint_states'),
                 ('plant/hip_command token', 'controller/joint_states/estimated token',
                  'sensors/joint_states token'), id='refused-input-on-every-per-step-topic'),
    # Setpoints take no token (users command the robot with `ros2 topic pub`): the controller
    # refuses each NaN on its content, from before the start to the end of the run.
    pytest.param('refused', ('/balance_setpoint',), ('controller/balance_setpoint',),
                 id='refused-setpoints'),
])
def test_a_strangers_flood_leaves_the_lockstep_result_unchanged(
        tmp_path: Path, kind: str, topics: tuple[str, ...], refused: tuple[str, ...]) -> None:
    clean, _, _ = bringup(tmp_path / 'clean')
    flooded, output, sent = bringup(tmp_path / 'flooded', kind, topics)
    assert flooded == clean
    if sent['matched_after_the_run']:
        # Nothing to judge: DDS matched the flooder (started before the bringup) with the graph
        # only once the run was over (docs/failure.md: seen 7-15 s after the flooder's start on a
        # loaded machine); the run was not flooded, so it says nothing either way.
        pytest.skip(f'the graph discovered the flooder only after the run: {sent}')
    for topic in topics:
        assert sent['readers'][topic] >= 1, sent  # the flood reached the graph
        assert sent['sent'][topic] >= 10_000, sent
    for name in refused:  # and it was refused (for the token, or its content), and said so
        counts = re.findall(rf'rejected: {re.escape(name)} at .* \[(\d+) in a row\]',
                            output)
        assert counts, (name, output[-3000:])
        assert int(counts[0]) >= 256, counts


def test_a_stranger_publishing_joint_states_is_no_second_graph(tmp_path: Path) -> None:
    """A stranger that publishes /joint_states from before the bringup starts (CI saw it
    refuse such a run as "another balancer graph"): the bringup recognises another graph by its
    plant node, so this run goes ahead, and the stranger's messages are refused by the token."""
    flooder = subprocess.Popen([sys.executable, '-P', str(FLOODER), '30', 'refused',
                                '/joint_states'], stdout=subprocess.PIPE, text=True)
    try:
        assert flooder.stdout is not None
        assert flooder.stdout.readline().strip() == 'flooding'
        run = subprocess.run(
            [sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.bringup', *RUN,
             '--no-bag'], capture_output=True, text=True, cwd=tmp_path, timeout=180, check=False)
    finally:
        flooder.kill()
        flooder.wait()
    assert 'another balancer graph' not in run.stderr, run.stderr
    assert run.returncode == 0, run.stderr
    assert 'no bag (--no-bag): 501 steps' in run.stdout, run.stdout
