"""The run and overlay figures: valid PNGs of the expected size, with something drawn on them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from matplotlib import image

from balancer_bringup_scripts.plots import DPI, PlotError, plot_overlay, plot_run
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import Trace

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
RUN_SIZE = (round(6.4 * DPI), round(12.0 * DPI))
OVERLAY_SIZE = (round(8.4 * DPI), round(10.0 * DPI))
FALL_RED = np.array([214, 39, 40]) / 255  # matplotlib's tab:red, the fall marker's colour


@pytest.fixture(scope='module')
def straighten() -> Trace:
    return simulate(load_scenario('straighten'))


@pytest.fixture(scope='module')
def fallen() -> Trace:
    trace = simulate(load_scenario('straighten').with_overrides(pole=1.0))
    assert trace.fell  # poles at -1 are too slow to catch the crouched robot
    return trace


def read_png(path: Path) -> npt.NDArray[np.float64]:
    """The image as rows x columns x RGB(A) floats in 0..1, after checking the PNG signature."""
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    return np.asarray(image.imread(path), dtype=np.float64)


def assert_drawn(pixels: npt.NDArray[np.float64], size: tuple[int, int]) -> None:
    assert pixels.shape[:2] == size
    rgb = pixels[..., :3]
    assert rgb.std() > 0.05
    assert np.mean(rgb.min(axis=2) < 0.9) > 0.02  # at least 2 % of pixels are not near-white


def red_pixels(pixels: npt.NDArray[np.float64]) -> int:
    return int(np.count_nonzero(np.all(np.abs(pixels[..., :3] - FALL_RED) < 0.08, axis=2)))


def test_run_figure(straighten: Trace, tmp_path: Path) -> None:
    path = plot_run(straighten, tmp_path / 'figs' / 'straighten.png', 'Fig. 3')
    assert path == tmp_path / 'figs' / 'straighten.png'
    pixels = read_png(path)
    assert_drawn(pixels, RUN_SIZE)
    stick = pixels[:, int(0.62 * RUN_SIZE[1]):, :3]  # the stick diagram's column
    assert np.mean(stick.min(axis=2) < 0.5) > 0.005
    assert red_pixels(pixels) < 50  # no fall marker


def test_fallen_run_figure_marks_the_fall(fallen: Trace, tmp_path: Path) -> None:
    pixels = read_png(plot_run(fallen, tmp_path / 'fell.png'))
    assert_drawn(pixels, RUN_SIZE)
    assert red_pixels(pixels) > 500


@pytest.mark.parametrize('samples', [0, 1])
def test_robot_that_fell_at_once(straighten: Trace, tmp_path: Path, samples: int) -> None:
    trace = straighten.head(samples)
    trace.fall_time, trace.fall_reason = 0.0, 'the hip touched the ground'
    pixels = read_png(plot_run(trace, tmp_path / 'at_once.png'))
    assert pixels.shape[:2] == RUN_SIZE
    assert red_pixels(pixels) > 100  # the fall is written on the figure


def test_overlay(straighten: Trace, fallen: Trace, tmp_path: Path) -> None:
    runs = [('pole -7', straighten), ('pole -1', fallen), ('empty', straighten.head(0))]
    pixels = read_png(plot_overlay(runs, tmp_path / 'overlay.png', 'Fig. 6'))
    assert_drawn(pixels, OVERLAY_SIZE)


def test_bad_requests_raise_plot_errors(straighten: Trace, tmp_path: Path) -> None:
    with pytest.raises(PlotError, match='runs'):
        plot_overlay([], tmp_path / 'none.png')
    with pytest.raises(PlotError, match=r'run\.pdf'):
        plot_run(straighten, tmp_path / 'run.pdf')
