"""A stranger on the graph's domain (issue 14): a flood of refused input cannot stall lockstep
(item 4), in one process or in separate ones, and plausible messages without the run token are
refused (item 1). The stranger publishes as fast as one Python process can from before the
bringup starts until 10 s after DDS matched it with the graph (a run can end before a new
participant is discovered on a loaded machine: the flood must reach it, docs/failure.md); the
run's metrics equal those of the same run without it, and the refusals were said."""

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
RUN = ('straighten', '--duration', '0.5', '--quiet')
LAYOUTS = {'single-process': ('--single-process',), 'separate-processes': ()}
"""The bringup's arguments of each layout: in separate processes the graph's own messages cross
a transport and share each reader's queue with the flood."""


def bringup(folder: Path, layout: str, kind: str = '', topics: tuple[str, ...] = (),
            extra: tuple[str, ...] = ()) -> tuple[dict[str, object], str, dict[str, Any]]:
    """The metrics, the output and the flooder's counts of a short lockstep run in ``layout``
    with ``extra`` arguments (flooded with ``kind`` on ``topics`` from before the bringup starts,
    if given)."""
    folder.mkdir()
    flooder = None
    process = None
    try:
        if kind:  # each topic's readers: its node's (two for a reference topic), the recorder's
            readers = [f'{topic}:{4 if topic == "/balance_setpoint" else 2}' for topic in topics]
            flooder = subprocess.Popen([sys.executable, '-P', str(FLOODER), str(FLOOD_SECONDS),
                                        kind, *readers], stdout=subprocess.PIPE, text=True)
            assert flooder.stdout is not None
            assert flooder.stdout.readline().strip() == 'flooding'
            flood_start = time.monotonic()
        process = subprocess.Popen(
            [sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.bringup', *RUN,
             *LAYOUTS[layout], *extra, '--bag', str(folder / 'bag'), '--json',
             str(folder / 'm.json')],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=folder)
        stdout, stderr = process.communicate(timeout=180)
        run_end = time.monotonic()
        sent: dict[str, Any] = {}
        if flooder is not None:  # the flood lasts its 10 s from discovery, however long the run
            sent = json.loads(flooder.communicate(timeout=FLOOD_SECONDS + 90)[0]
                              .splitlines()[-1])
            # The flood reached the graph only if the flooder saw every reader before the run
            # ended (in separate processes the recorder's alone is no flood of a node).
            matched = sent['all_matched']
            sent['matched_after_the_run'] = (matched is None
                                             or flood_start + float(matched) > run_end)
    finally:
        for child in (process, flooder):
            if child is not None and child.poll() is None:
                child.kill()
                child.wait()
    output = stdout + stderr
    assert process.returncode == 0, output
    metrics: dict[str, object] = json.loads((folder / 'm.json').read_text(encoding='utf-8'))
    return metrics, output, sent


CLEAN: dict[str, dict[str, object]] = {}
"""The metrics of the unflooded run of each layout, made once for the module."""


def clean_metrics(tmp_path_factory: pytest.TempPathFactory, layout: str) -> dict[str, object]:
    """The metrics of the run in ``layout`` without a flood (run once)."""
    if layout not in CLEAN:
        CLEAN[layout] = bringup(tmp_path_factory.mktemp('clean') / layout, layout)[0]
    return CLEAN[layout]


@pytest.mark.parametrize('layout', LAYOUTS)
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
        tmp_path: Path, tmp_path_factory: pytest.TempPathFactory, layout: str, kind: str,
        topics: tuple[str, ...], refused: tuple[str, ...]) -> None:
    clean = clean_metrics(tmp_path_factory, layout)
    flooded, output, sent = bringup(tmp_path / 'flooded', layout, kind, topics)
    assert flooded == clean
    if sent['matched_after_the_run']:
        # Nothing to judge: DDS matched the flooder (started before the bringup) with the graph
        # only once the run was over (docs/failure.md: seen 7-15 s after the flooder's start on a
        # loaded machine); the run was not flooded, so it says nothing either way.
        pytest.skip(f'the graph discovered the flooder only after the run: {sent}')
    for topic in topics:
        assert sent['readers'][topic] >= 2, sent  # the flood reached the graph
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
             *LAYOUTS['single-process'], '--no-bag'], capture_output=True, text=True,
            cwd=tmp_path, timeout=180, check=False)
    finally:
        flooder.kill()
        flooder.wait()
    assert 'another balancer graph' not in run.stderr, run.stderr
    assert run.returncode == 0, run.stderr
    assert 'no bag (--no-bag): 501 steps' in run.stdout, run.stdout


@pytest.mark.parametrize('layout', LAYOUTS)
def test_states_sent_again_leave_the_lockstep_result_bit_for_bit_unchanged(
        tmp_path: Path, layout: str) -> None:
    """The lockstep plant sends a waiting step's state again (``resend_after``, what undoes a
    message a flood pushed out of a queue): the sensors and the controller answer a repeat with
    their first answer. With a resend of nearly every step (after 0.1 ms of waiting in one
    process, 0.5 ms across processes, where a round trip takes longer), noisy encoders and
    observers (``--imperfect``: a second sample would draw new noise and step the observers
    again), the metrics are those of the run that never resends."""
    runs = {}
    often = 0.0001 if layout == 'single-process' else 0.0005  # with 1 ms, one process resent
    for name, after in (('never', 0.0), ('often', often)):  # 0 to 13 of 501 states
        params = tmp_path / f'{name}.yaml'
        params.write_text(f'plant:\n  ros__parameters:\n    resend_after: {after}\n',
                          encoding='utf-8')
        runs[name] = bringup(tmp_path / name, layout,
                             extra=('--imperfect', '--params', str(params)))
    assert 'sent again' not in runs['never'][1]
    resent = re.findall(rf'(\d+) states sent again after {often:g} s', runs['often'][1])
    assert resent, runs['often'][1][-3000:]
    assert int(resent[0]) >= 1, resent
    assert runs['often'][0] == runs['never'][0]
