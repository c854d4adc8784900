"""Joint encoders of Sects. 7.2 iii and 7.3: whole counts at a given resolution, plus a zero bias.

An encoder is described the way a data sheet does: counts per revolution of its own shaft, and
how many shaft revolutions one joint revolution makes (1 on the passive joint; the gear ratio,
66, for the hip encoder on the motor). A reading is the NEAREST count to the true angle plus
the bias, counted from the joint's zero (q = 0 of the project's convention), times the angle
of one count. Rounding, not truncation: a truncating counter would read half a count low on
average, a zero-reference error that calibration removes; the bias models what remains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from balancer_plant.checks import check_number
from balancer_plant.errors import ParameterError
from balancer_plant.jit import jitable


@jitable
def encoder_reading(angle: float, bias: float, resolution: float) -> float:
    """The angle (rad) an encoder reports: the nearest count of ``angle + bias`` times the
    angle of one count ``resolution`` (rad), or ``angle + bias`` when ``resolution`` is 0."""
    if resolution == 0.0:
        return angle + bias
    return math.floor((angle + bias) / resolution + 0.5) * resolution


@dataclass(frozen=True)
class Encoder:
    """One joint's encoder; ``counts_per_rev`` None means an exact (unquantised) reading."""

    counts_per_rev: int | None = None
    """Counts per revolution of the encoder's shaft (after quadrature decoding)."""
    gear_ratio: float = 1.0
    """Encoder-shaft revolutions per joint revolution (66 for the hip motor's encoder)."""
    bias: float = 0.0
    """Zero-reference error (rad at the joint): the encoder reads the true angle plus this."""
    name: str = field(default='encoder', compare=False)
    """Used in error messages, e.g. 'encoders.q1'; not part of equality."""

    def __post_init__(self) -> None:
        if self.counts_per_rev is not None:
            value = self.counts_per_rev
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f'{self.name}.counts_per_rev must be a whole number of '
                                     f'counts, got {value!r}')
            if value < 1:
                raise ParameterError(f'{self.name}.counts_per_rev must be at least 1 count '
                                     f'per revolution, got {value}')
        check_number(f'{self.name}.gear_ratio', self.gear_ratio, minimum=0.0,
                     exclusive_minimum=True)
        check_number(f'{self.name}.bias', self.bias, minimum=-math.pi, maximum=math.pi,
                     unit='rad')

    @property
    def quantised(self) -> bool:
        """Whether readings are whole counts."""
        return self.counts_per_rev is not None

    @property
    def counts_per_joint_rev(self) -> int | float:
        """Counts per joint revolution (66 x 512 on the hip); inf when unquantised."""
        if self.counts_per_rev is None:
            return math.inf
        return self.counts_per_rev * self.gear_ratio

    @property
    def resolution(self) -> float:
        """Joint angle of one count (rad); zero when unquantised."""
        return 2.0 * math.pi / self.counts_per_joint_rev

    def counts(self, angle: float) -> int:
        """The whole count the encoder reports for a true joint angle (rad)."""
        if self.counts_per_rev is None:
            raise ParameterError(f'{self.name} is not quantised: it has no counts')
        return math.floor((angle + self.bias) / self.resolution + 0.5)

    def read(self, angle: float) -> float:
        """The joint angle (rad) the encoder reports for a true joint angle (rad)."""
        return encoder_reading(angle, self.bias, self.resolution)

    def with_bias(self, bias: float) -> Encoder:
        """The same encoder with another zero bias (rad)."""
        return replace(self, bias=bias)


PASSIVE_JOINT_ENCODER = Encoder(counts_per_rev=8192, gear_ratio=1.0, name='encoders.q1')
"""Sect. 7.2 iii: 8192 counts per revolution on the passive joint."""

HIP_MOTOR_ENCODER = Encoder(counts_per_rev=512, gear_ratio=66.0, name='encoders.q2')
"""Sect. 7.2 iii: 512 counts per motor revolution behind the 66:1 gearbox (33 792 per joint rev)."""
