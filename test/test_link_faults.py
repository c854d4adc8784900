"""Late and lost commands and the command watchdog without ROS: the libraries, the offline story.

The link model (balancer_plant.link_faults) is the one the ROS relay node runs; the watchdog
(balancer_plant.watchdog) the one the real-time plant node runs; the offline simulator puts both
between the controller and the plant, so its sweep (docs/failure.md) is the graph's answer.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.metrics import RunMetrics, compute_metrics
from balancer_bringup_scripts.scenario import Scenario, load_scenario, parse_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_plant.actuated_plant import ServoPlant
from balancer_plant.errors import ParameterError
from balancer_plant.link_faults import CommandLink, LinkFaults, LinkParameters
from balancer_plant.model import TABLE1_SIMULATOR, JointState, RobotModel
from balancer_plant.motor import ActuatorParameters
from balancer_plant.plant_stage import PlantStage, TorqueSource
from balancer_plant.watchdog import COMMAND_WATCHDOG, CommandWatchdog, watchdog_steps

MS = 1_000_000
"""One millisecond in ns."""
LARGEST_BALANCING_DELAY_MS = 39
"""docs/failure.md: the largest link delay at which the straightening still settles (10 s)."""
FIRST_FALLING_DELAY_MS = 43
"""docs/failure.md: the smallest swept delay at which the robot falls."""


# --- LinkFaults -------------------------------------------------------------------------------
def test_every_message_is_delivered_exactly_its_delay_later_in_order() -> None:
    link: LinkFaults[int] = LinkFaults(LinkParameters(delay=0.007))
    for k in range(20):
        assert link.send(k * MS, k)
    delivered = {}
    for now in range(0, 40 * MS, MS // 4):
        for item in link.deliver(now):
            delivered[item] = now
    assert delivered == {k: k * MS + 7 * MS for k in range(20)}
    assert list(delivered) == list(range(20))  # first in, first out
    assert link.counts() == {'sent': 20, 'dropped': 0, 'delivered': 20, 'pending': 0}


def test_nothing_is_delivered_before_its_time() -> None:
    link: LinkFaults[str] = LinkFaults(LinkParameters(delay=0.0025))
    link.send(1000, 'a')
    assert link.deliver(1000 + 2_500_000 - 1) == []
    assert link.pending == 1
    assert link.deliver(1000 + 2_500_000) == ['a']


def lost(loss: float, seed: int, count: int = 10_000) -> set[int]:
    link: LinkFaults[int] = LinkFaults(LinkParameters(loss=loss, seed=seed))
    return {k for k in range(count) if not link.send(k, k)}


def test_loss_is_seeded_bernoulli_nested_across_losses_and_never_or_always_at_the_ends() -> None:
    assert lost(0.3, seed=5) == lost(0.3, seed=5)  # deterministic
    assert lost(0.3, seed=5) != lost(0.3, seed=6)
    assert abs(len(lost(0.3, seed=5)) / 10_000 - 0.3) < 5 * math.sqrt(0.3 * 0.7 / 10_000)
    assert lost(0.1, seed=5) <= lost(0.3, seed=5) <= lost(0.9, seed=5)  # one draw per message
    assert lost(0.0, seed=5) == set()
    assert lost(1.0, seed=5) == set(range(10_000))
    draws = random.Random(5)  # the documented draw: Python's Mersenne Twister from the seed
    assert lost(0.3, seed=5) == {k for k in range(10_000) if draws.random() < 0.3}


@pytest.mark.parametrize('bad', [{'delay': -0.001}, {'delay': math.nan}, {'loss': 1.5},
                                 {'loss': -0.1}, {'seed': -1}, {'seed': 1.5}])
def test_bad_link_parameters_are_refused_by_name(bad: dict[str, float]) -> None:
    with pytest.raises(ParameterError, match='link'):
        LinkParameters(**bad)  # type: ignore[arg-type]


# --- CommandLink: the real-time plant's view, offline ----------------------------------------
def through(link: CommandLink, commands: list[float]) -> list[float]:
    return [link.transfer(value) for value in commands]


@pytest.mark.parametrize(('delay_ms', 'shift'), [(0.0, 0), (0.4, 1), (1.0, 1), (2.5, 3), (3.0, 3)])
def test_a_delay_shifts_the_commands_by_whole_periods_and_every_shifted_one_counts(
        delay_ms: float, shift: int) -> None:
    link = CommandLink(LinkParameters(delay=delay_ms * 1e-3), 0.001, hold=-9.0, watchdog=1.0)
    commands = [float(k) for k in range(50)]
    assert through(link, commands) == [-9.0] * shift + commands[:50 - shift]
    assert link.missing == (50 if shift else 0)  # no step gets its own command in time
    assert link.late == (50 - shift if shift else 0)


def test_a_lost_command_is_missing_and_the_last_one_is_held() -> None:
    parameters = LinkParameters(loss=0.4, seed=2)
    link = CommandLink(parameters, 0.001, hold=-9.0, watchdog=1.0)
    commands = [float(k) for k in range(200)]
    got = through(link, commands)
    dropped = sorted(lost(0.4, seed=2, count=200))
    assert link.missing == len(dropped) == link.dropped
    assert link.late == 0
    for k in range(200):
        kept = [j for j in range(k + 1) if j not in dropped]
        assert got[k] == (commands[kept[-1]] if kept else -9.0)


# --- the command watchdog --------------------------------------------------------------------
def test_the_watchdog_trips_limit_plus_one_steps_after_the_last_fresh_command_and_latches() -> None:
    watchdog = CommandWatchdog()
    for k in range(100):  # one fresh command per step
        assert not watchdog.observe(k, k, limit=50)
    for k in range(100, 150):  # the command of step 99 held: a stalled controller
        assert not watchdog.observe(k, 99, limit=50)
    assert watchdog.observe(150, 99, limit=50)
    assert watchdog.tripped_at == 150
    assert watchdog.observe(151, 151, limit=50)  # a fresh command does not re-arm it
    assert 'arrived at step 99' in watchdog.reason(0.001, 0.05)
    assert 'from step 150' in watchdog.reason(0.001, 0.05)


def test_a_late_but_fresh_command_keeps_the_watchdog_quiet_and_it_is_armed_from_the_start() -> None:
    watchdog = CommandWatchdog()
    assert all(not watchdog.observe(k, k - 30, limit=50) for k in range(30, 500))
    silent = CommandWatchdog()
    assert not any(silent.observe(k, None, limit=50) for k in range(51))
    assert silent.observe(51, None, limit=50)
    assert 'no command at all' in silent.reason(0.001, 0.05)
    assert watchdog_steps(COMMAND_WATCHDOG, 0.001) == 50
    assert watchdog_steps(1e-6, 0.001) == 1


def test_a_switched_off_torque_source_applies_zero_torque_whatever_the_command() -> None:
    model = RobotModel(TABLE1_SIMULATOR)
    stage = PlantStage(TorqueSource(model, JointState(model.balanced_q1(-1.0), -1.0, 0.0, 0.0)),
                       delay=True)
    assert stage.advance(0.7, 0.001).hip_torque != 0.0  # the hold command, before
    stage.switch_off()
    record = stage.advance(0.7, 0.001)
    assert (record.hip_torque, record.safe_state) == (0.0, True)


def test_servo_off_puts_zero_volts_on_the_motor_whose_back_emf_brakes_the_hip() -> None:
    state = JointState(RobotModel(TABLE1_SIMULATOR).balanced_q1(-1.0), -1.0, 0.0, 2.0)
    plant = ServoPlant(TABLE1_SIMULATOR, ActuatorParameters(), state)
    plant.switch_off()
    records = [plant.advance(5.0, 0.001) for _ in range(3)]  # a command it must ignore
    assert all(r.voltage == 0.0 and r.safe_state and not r.saturated for r in records)
    # the shorted motor: i -> -Ke phi' / R within L/R = 56 us, a joint torque against q2'
    motor, ratio = plant.actuator.motor, plant.actuator.gearbox.ratio
    speed = ratio * plant.state.q2_dot
    assert plant.current == pytest.approx(-motor.back_emf_constant * speed / motor.resistance,
                                          rel=0.02)
    assert plant.state.q2_dot > 0.0 > records[-1].hip_torque


# --- offline: the same model between controller and plant ------------------------------------
def straighten(duration: float, **link: float) -> Scenario:
    return load_scenario('straighten').with_overrides(duration=duration).with_imperfections(
        link=LinkParameters(**link))  # type: ignore[arg-type]


def test_offline_a_3_ms_link_applies_each_torque_three_periods_late() -> None:
    trace = simulate(straighten(0.5, delay=0.003))
    np.testing.assert_array_equal(trace.hip_torque[3:], trace.torque[:-3])
    assert trace.missing_commands[-1] == len(trace)
    assert trace.late_commands[-1] == len(trace) - 3


def test_offline_loss_counts_as_the_plant_counts_and_a_perfect_link_changes_nothing() -> None:
    trace = simulate(straighten(1.0, loss=0.25, seed=4))
    assert trace.missing_commands[-1] == len(lost(0.25, seed=4, count=len(trace)))
    assert trace.late_commands[-1] == 0
    perfect = simulate(load_scenario('straighten').with_overrides(duration=1.0))
    np.testing.assert_array_equal(simulate(straighten(1.0)).q2, perfect.q2)


def delay_run(delay_ms: float) -> RunMetrics:
    return compute_metrics(simulate(straighten(10.0, delay=delay_ms * 1e-3)))


def test_the_delay_sweep_degrades_gracefully_up_to_the_documented_threshold() -> None:
    runs = {d: delay_run(d) for d in (0, 20, 30, 35, LARGEST_BALANCING_DELAY_MS,
                                      LARGEST_BALANCING_DELAY_MS + 1, FIRST_FALLING_DELAY_MS, 50)}
    balanced = [d for d, m in runs.items() if not m.fell and m.settling_time_s is not None]
    assert balanced == [0, 20, 30, 35, LARGEST_BALANCING_DELAY_MS]
    overshoot = [runs[d].overshoot_q2_deg for d in balanced]
    assert overshoot == sorted(v for v in overshoot if v is not None)  # more delay, more of it
    assert runs[0].settling_time_s == pytest.approx(runs[30].settling_time_s, abs=0.05)
    beyond = runs[LARGEST_BALANCING_DELAY_MS + 1]
    assert not beyond.fell  # still up, but oscillating
    assert beyond.settling_time_s is None
    assert runs[FIRST_FALLING_DELAY_MS].fell
    assert runs[50].fell


def test_heavy_loss_trips_the_watchdog_before_the_law_gives_up() -> None:
    kept = compute_metrics(simulate(straighten(3.0, loss=0.8, seed=1)))
    assert not kept.fell
    assert kept.safe_state_time_s is None
    tripped = compute_metrics(simulate(straighten(3.0, loss=0.9, seed=1)))
    assert tripped.safe_state_time_s is not None
    assert tripped.fall_time_s is not None
    assert tripped.fall_time_s > tripped.safe_state_time_s
    patient = simulate(straighten(3.0, loss=0.9, seed=1).with_imperfections(watchdog=10.0))
    assert not patient.fell  # the law alone rides out 90 % loss


def test_the_link_section_of_a_scenario_file_is_checked() -> None:
    base = {'duration': 1.0, 'command': [{'at': 0.0, 'step': 0.0}]}
    scenario = parse_scenario({**base, 'imperfections': {
        'link': {'delay': 0.01, 'loss': 0.2, 'seed': 3}, 'watchdog': 0.5}})
    assert scenario.imperfections.link == LinkParameters(delay=0.01, loss=0.2, seed=3)
    assert scenario.imperfections.command_watchdog == 0.5
    assert 'link delay 10 ms, loss 20 % (seed 3)' in scenario.imperfections.describe()
    default = parse_scenario({**base, 'imperfections': {'link': {'delay': 0.01}}})
    assert default.imperfections.command_watchdog == pytest.approx(COMMAND_WATCHDOG + 0.01)
    for bad, where in (({'loss': 2.0}, 'loss'), ({'seed': 0.5}, 'seed'),
                       ({'jitter': 1.0}, 'jitter')):
        with pytest.raises(ScenarioError, match=where):
            parse_scenario({**base, 'imperfections': {'link': bad}})
