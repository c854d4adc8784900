"""How much work a benchmark run does: the full run, or the tiny smoke run the test uses."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Config:
    """Sizes and repeats of every section."""

    name: str
    duration: float = 10.0
    """Simulated seconds of the timed runs (sections 1, 4)."""
    repeat: int = 5
    """Repeats of each fast timing; best and median are reported."""
    compiled_repeat: int = 20
    """Repeats of each compiled-engine timing (section 1): a run is a few ms, so one burst of the
    other sessions' load spoils many of 5 repeats, and 20 cost under a second per controller."""
    slow_repeat: int = 2
    """Repeats of the slow timings (solve_ivp with one call per period)."""
    reference_substeps: int = 100
    """RK4 substeps per 1 ms period of the reference the accuracies are measured against."""
    control_steps: int = 20_000
    """Controller calls per step-cost timing."""
    scaling_durations: tuple[float, ...] = (10.0, 100.0, 1000.0)
    """Simulated seconds of the scaling runs (each in its own process, for its peak memory)."""
    bag_durations: tuple[float, ...] = (10.0, 100.0)
    """Simulated seconds of the traces written to and read from bags."""
    peer_timeout: float = 600.0
    """Seconds the Drake subprocess may take."""


FULL = Config('full')
SMOKE = Config('smoke', duration=0.2, repeat=1, compiled_repeat=1, slow_repeat=1,
               reference_substeps=4, control_steps=200, scaling_durations=(0.1, 0.2),
               bag_durations=(0.1,), peer_timeout=120.0)
CONFIGS = {config.name: config for config in (FULL, SMOKE)}
"""The configurations by name (--config)."""
