"""The README stays true: its example controller works as it says."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_control import registry
from balancer_control.controllers.base import Controller

README = Path(__file__).resolve().parents[1] / 'README.md'


def test_readme_starts_with_the_two_set_up_commands() -> None:
    text = README.read_text(encoding='utf-8')
    first_block = re.search(r'```sh\n(.*?)```', text, re.DOTALL)
    assert first_block is not None
    commands = [line.split('#')[0].strip() for line in first_block.group(1).splitlines()]
    assert commands[:2] == ['make demo', 'make test']
    ci = (README.parent / '.ci' / 'run').read_text(encoding='utf-8')
    assert 'make test' in ci


def test_write_your_own_controller_example(monkeypatch: pytest.MonkeyPatch) -> None:
    text = README.read_text(encoding='utf-8')
    example = re.search(r'### Write your own controller.*?```python\n(.*?)```', text, re.DOTALL)
    assert example is not None
    namespace: dict[str, object] = {}
    exec(compile(example.group(1), 'README.md', 'exec'), namespace)
    cls = namespace['HipPd']
    assert isinstance(cls, type)
    assert issubclass(cls, Controller)
    monkeypatch.setitem(registry.CONTROLLERS, 'hip_pd', cls)
    trace = simulate(load_scenario('straighten').with_overrides(controller='hip_pd',
                                                                duration=1.0))
    assert trace.controller == 'hip_pd'
    assert len(trace) > 0
