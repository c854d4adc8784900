"""Stage (a) of the loop: the plant, one control period at a time, with the delay of Sect. 7.2 i.

Timing (Ts = control period, t_k = k Ts): the sensors sample the plant at t_k and the controller
computes command u_k from those samples. Without delay, u_k drives the plant over
[t_k, t_{k+1}) (the perfect case of Sect. 7.1). With delay, u_k takes effect at t_{k+1} and is
held over [t_{k+1}, t_{k+2}); over [t_0, t_1) the plant gets its hold command (the torque, or
the hip velocity, that keeps the hip as it was at t_0).

Offline, an optional :class:`~balancer_plant.link_faults.CommandLink` in front generalises the
delay: link delay and loss as the real-time plant node sees them, with its command watchdog,
which switches the plant to its safe state (``switch_off``).

Beyond the paper, for an ideal torque source only (the robustness benchmark's actuator model):
a first-order torque response ``torque_response`` K, tau = tau_prev + K (tau_des - tau_prev)
each period (tau_prev starts at the hold torque), and then seeded Gaussian torque noise
(:class:`~balancer_plant.noise.TorqueNoise`). Order each period: link -> one-period delay ->
torque response -> torque noise -> the plant (a switched-off torque source applies zero).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from balancer_plant.errors import ParameterError
from balancer_plant.jit import jitable
from balancer_plant.link_faults import CommandLink
from balancer_plant.model import JointState, RobotModel
from balancer_plant.noise import TorqueNoise, check_torque_response
from balancer_plant.plant import TorquePlant


@jitable
def torque_lag(previous: float, desired: float, response: float) -> float:
    """The first-order torque response: tau = tau_prev + K (tau_des - tau_prev), 0 < K <= 1."""
    return previous + response * (desired - previous)


@dataclass(frozen=True)
class PeriodRecord:
    """What the plant did over one period [t_k, t_{k+1}), for the trace."""

    hip_torque: float
    """Mean torque applied at the hip joint (N m)."""
    voltage: float = 0.0
    """Mean motor voltage (V); zero without a motor."""
    current: float = 0.0
    """Motor current at t_k (A); zero without a motor."""
    saturated: bool = False
    """Whether the servo voltage was at its limit at any time in the period."""
    safe_state: bool = False
    """Whether the actuator was in its safe state (switched off by the watchdog)."""


class DrivenPlant(Protocol):
    """A plant that takes one command per period: a hip torque, or a hip velocity for a servo."""

    @property
    def model(self) -> RobotModel:
        """The true rigid-body model (with any actuator inertia)."""

    @property
    def state(self) -> JointState:
        """The true joint state now."""

    def hold_command(self) -> float:
        """The command that keeps the hip as it is now (used before the first delayed one)."""

    def advance(self, command: float, period: float) -> PeriodRecord:
        """Integrate one period (s) with the command held."""

    def switch_off(self) -> None:
        """The actuator's safe state from now on, whatever the command (latched)."""


class TorqueSource:
    """The robot driven by an ideal torque source (Sect. 7.1): the command is the hip torque."""

    def __init__(self, model: RobotModel, state: JointState, substeps: int = 1) -> None:
        self.plant = TorquePlant(model, state, substeps)
        self.off = False
        """Switched off (the safe state): zero hip torque whatever the command."""

    @property
    def model(self) -> RobotModel:
        """The rigid-body model being integrated."""
        return self.plant.model

    @property
    def state(self) -> JointState:
        """The true joint state now."""
        return self.plant.state

    def hold_command(self) -> float:
        """The hip torque that gives q2'' = 0 in the present state."""
        return self.plant.model.hip_torque_for_acceleration(self.plant.state, 0.0)

    def advance(self, command: float, period: float) -> PeriodRecord:
        """RK4 over one period with the torque (N m) held (zero once switched off)."""
        if self.off:
            self.plant.advance(0.0, period)
            return PeriodRecord(hip_torque=0.0, safe_state=True)
        self.plant.advance(command, period)
        return PeriodRecord(hip_torque=command)

    def switch_off(self) -> None:
        """Safe state of a torque source: zero hip torque from now on."""
        self.off = True


class PlantStage:
    """A driven plant behind an optional one-period computation delay (Sect. 7.2 i)."""

    def __init__(self, plant: DrivenPlant, *, delay: bool = False,
                 link: CommandLink | None = None, torque_response: float | None = None,
                 torque_noise: TorqueNoise | None = None) -> None:
        self.plant = plant
        self.delay = delay
        self.link = link
        self.torque_response = (None if torque_response is None
                                else check_torque_response(torque_response))
        self.torque_noise = torque_noise
        if (torque_response is not None or torque_noise is not None) and not isinstance(
                plant, TorqueSource):
            raise ParameterError('torque_response and torque_noise act on a torque command: '
                                 'they need the ideal torque source, not the servo actuator')
        self.switched_off = False
        """Whether the actuator is in its safe state (latched)."""
        self.pending = plant.hold_command() if delay else 0.0
        """The command that takes effect next period under the delay (the hold command first)."""
        self.applied = plant.hold_command() if torque_response is not None else 0.0
        """tau_prev of the torque response (N m): the torque the response last gave."""
        self._noise = torque_noise.generator() if torque_noise is not None else None

    @property
    def model(self) -> RobotModel:
        """The true rigid-body model."""
        return self.plant.model

    @property
    def state(self) -> JointState:
        """The true joint state at the present sample instant."""
        return self.plant.state

    def advance(self, command: float, period: float) -> PeriodRecord:
        """Apply the command computed now (or, with delay, the previous one) for one period."""
        if not period > 0.0:
            raise ParameterError(f'plant time step must be positive, got {period} s')
        if self.link is not None:
            command = self.link.transfer(command)
            if self.link.tripped and not self.switched_off:
                self.switch_off()
        if self.delay:
            command, self.pending = self.pending, command
        if self.torque_response is not None:
            self.applied = command = torque_lag(self.applied, command, self.torque_response)
        if self._noise is not None and self.torque_noise is not None:
            command = command + float(self._noise.standard_normal() * self.torque_noise.sigma)
        return self.plant.advance(command, period)

    def switch_off(self) -> None:
        """Put the actuator in its safe state for good (the command watchdog's action)."""
        self.switched_off = True
        self.plant.switch_off()

    @property
    def late_commands(self) -> int:
        """Offline behind a link: commands delivered after their step (0 without a link)."""
        return 0 if self.link is None else self.link.late

    @property
    def missing_commands(self) -> int:
        """Offline behind a link: steps integrated without their own command (0 without)."""
        return 0 if self.link is None else self.link.missing
