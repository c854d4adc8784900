"""A bag whose recorder was killed: what was flushed stays readable; repair rebuilds the rest."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from balancer_bringup_scripts.bag import BagError, read_trace_bag, write_trace_bag
from balancer_bringup_scripts.bag.repair import repair_bag, salvage_mcap
from balancer_bringup_scripts.metrics import compute_metrics
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate

WRITER = '''
import sys
from pathlib import Path
from balancer_bringup_scripts.bag import write_trace_bag
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
import rosbags.rosbag2.writer as w

trace = simulate(load_scenario('straighten').with_overrides(duration=2.0))
real_write = w.Writer.write
count = 0
def write(self, connection, timestamp, data):
    global count
    real_write(self, connection, timestamp, data)
    count += 1
    if count == 12000:           # mid-run: say so, then wait to be killed
        print('killed here', flush=True)
        sys.stdin.read()
w.Writer.write = write
write_trace_bag(trace, Path(sys.argv[1]))
'''


def test_a_truncated_bag_is_repaired_with_every_complete_message(tmp_path: Path) -> None:
    trace = simulate(load_scenario('straighten').with_overrides(duration=3.0))
    bag = write_trace_bag(trace, tmp_path / 'bag')  # several chunks: all but the cut one survive
    mcap = next(bag.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 7 // 10])  # power cut: no summary, no footer
    (bag / 'metadata.yaml').unlink()
    salvaged = salvage_mcap(mcap)
    assert salvaged.stopped
    assert len(salvaged.messages) > 0
    report = repair_bag(bag)
    assert 'kept' in report
    assert (bag / 'metadata.yaml').is_file()
    assert (bag / f'{mcap.name}.damaged').is_file()
    repaired = read_trace_bag(bag)  # readable again, run description included
    assert repaired.scenario == 'straighten'
    assert 0 < len(repaired) < len(trace)
    assert repaired.q2 == pytest.approx(trace.q2[: len(repaired)])


@pytest.mark.os_level
def test_a_recorder_killed_with_sigkill_leaves_a_repairable_bag(tmp_path: Path) -> None:
    bag = tmp_path / 'killed'
    child = subprocess.Popen([sys.executable, '-c', WRITER, str(bag)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == 'killed here'
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()  # the writer never closed the bag
    repair_bag(bag)
    repaired = read_trace_bag(bag)
    metrics = compute_metrics(repaired)
    assert len(repaired) > 100  # what had been flushed before the kill
    assert metrics.peak_torque_nm is not None


def test_repair_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='no such bag folder'):
        repair_bag(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match=r'expected one \.mcap file'):
        repair_bag(tmp_path / 'empty')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'x.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='nothing to recover'):
        repair_bag(tmp_path / 'junk')
