"""Encoders of Sects. 7.2 iii and 7.3: whole counts at the data-sheet resolution, rounding, bias."""

from __future__ import annotations

import math

import numpy as np
import pytest

from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.imperfections import parse_imperfections
from balancer_plant.encoders import HIP_MOTOR_ENCODER, PASSIVE_JOINT_ENCODER, Encoder
from balancer_plant.errors import ParameterError


def test_readings_are_whole_counts_at_the_papers_resolutions() -> None:
    """8192 counts per revolution on q1; 512 per motor revolution x 66 on q2 (Sect. 7.2 iii)."""
    angles = np.linspace(-0.2, 0.2, 20_001)
    for encoder, per_rev in ((PASSIVE_JOINT_ENCODER, 8192), (HIP_MOTOR_ENCODER, 66 * 512)):
        step = 2 * math.pi / per_rev
        readings = np.array([encoder.read(float(a)) for a in angles])
        counts = readings / step
        assert counts == pytest.approx(np.round(counts), abs=1e-6)
        assert np.max(np.abs(readings - angles)) <= step / 2 + 1e-12
        distinct = len(np.unique(np.round(counts)))
        assert distinct == pytest.approx(0.4 / step, abs=2)
        assert encoder.counts(0.25) == round(0.25 / step)


def test_rounding_not_truncation_leaves_no_mean_error() -> None:
    """Nearest count: the mean error over many angles is ~0, not minus half a count."""
    rng = np.random.default_rng(1)
    angles = rng.uniform(-1.0, 1.0, 50_000)
    errors = np.array([PASSIVE_JOINT_ENCODER.read(float(a)) - a for a in angles])
    half_count = math.pi / 8192
    assert abs(np.mean(errors)) < 0.02 * half_count
    assert np.max(errors) == pytest.approx(half_count, rel=1e-3)


def test_a_bias_shifts_the_zero_reference() -> None:
    """Sect. 7.3: +1 deg on the passive joint reads 1 deg high (to within half a count)."""
    biased = PASSIVE_JOINT_ENCODER.with_bias(math.radians(1.0))
    for angle in (0.3, 1.9296, 2.5):
        assert biased.read(angle) - angle == pytest.approx(math.radians(1.0),
                                                           abs=math.pi / 8192)
    exact = Encoder(bias=math.radians(1.0))
    assert exact.read(1.0) == 1.0 + math.radians(1.0)


def test_an_unquantised_encoder_reads_the_angle() -> None:
    assert Encoder().read(0.123456789) == 0.123456789
    assert not Encoder().quantised


@pytest.mark.parametrize('counts', [0, -8, 2.5, True])
def test_bad_resolutions_are_refused(counts: object) -> None:
    with pytest.raises(ParameterError, match='counts_per_rev'):
        Encoder(counts_per_rev=counts)  # type: ignore[arg-type]


def test_resolution_in_a_scenario_file_is_counts_per_revolution() -> None:
    parsed = parse_imperfections({'encoders': {'q1': {'counts_per_rev': 4096, 'bias': '0.5 deg'},
                                               'q2': {'counts_per_rev': None}}}, 0.001)
    assert parsed.encoders is not None
    q1, q2 = parsed.encoders
    assert q1.counts_per_joint_rev == 4096
    assert q1.bias == pytest.approx(math.radians(0.5))
    assert not q2.quantised
    paper = parse_imperfections({'encoders': True}, 0.001).encoders
    assert paper == (PASSIVE_JOINT_ENCODER, HIP_MOTOR_ENCODER)
    with pytest.raises(ScenarioError, match=r'imperfections\.encoders\.q1\.counts_per_rev'):
        parse_imperfections({'encoders': {'q1': {'counts_per_rev': 0}}}, 0.001)
    with pytest.raises(ScenarioError, match=r'imperfections\.encoders\.q2: unknown .*resolution'):
        parse_imperfections({'encoders': {'q2': {'resolution': 512}}}, 0.001)
