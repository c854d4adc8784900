"""Figures of runs like the paper's Figs. 3-6 and 13-15, drawn from :class:`Trace` columns alone.

Matplotlib's object API with the Agg canvas: no pyplot state and no display, so it is safe in
scripts, tests and nodes alike. Angles are plotted in degrees, from the TRUE state.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from balancer_bringup_scripts.metrics import MetricsError, compute_metrics
from balancer_bringup_scripts.trace import Trace
from balancer_plant.errors import BalancerError

DPI = 120
SNAPSHOTS = 12
"""Stick-diagram poses drawn per run."""
Q1_COLOR, Q2_COLOR, TORQUE_COLOR, VOLTAGE_COLOR = 'tab:blue', 'tab:orange', 'tab:green', 'tab:red'
FALL_COLOR = 'tab:red'


class PlotError(BalancerError, ValueError):
    """A plot cannot be drawn as asked: a bad output path or nothing to plot."""


def plot_run(trace: Trace, path: Path, title: str = '') -> Path:
    """One run as a PNG: angles and command, hip torque (and voltage), a stick diagram (Fig. 3)."""
    path = _png_path(path)
    figure = Figure(figsize=(12.0, 6.4), dpi=DPI, layout='constrained')
    grid = figure.add_gridspec(2, 2, width_ratios=(1.45, 1.0))
    angles = figure.add_subplot(grid[0, 0])
    torque = figure.add_subplot(grid[1, 0], sharex=angles)
    stick = figure.add_subplot(grid[:, 1])
    figure.suptitle(title or _default_title(trace))
    if not len(trace):
        for axes in (angles, torque, stick):
            axes.text(0.5, 0.5, _empty_text(trace), ha='center', va='center',
                      transform=axes.transAxes, color=FALL_COLOR)
        stick.set_axis_off()
    else:
        _angle_panel(angles, trace)
        _torque_panel(torque, trace)
        _stick_panel(stick, trace)
    angles.set_ylabel('angle (deg)')
    torque.set_ylabel('hip torque (N m)')
    torque.set_xlabel('time (s)')
    _save(figure, path)
    return path


def plot_overlay(runs: list[tuple[str, Trace]], path: Path, title: str = '') -> Path:
    """Several runs on shared axes: q2, q1 and hip torque against time (Figs. 6, 13-15)."""
    if not runs:
        raise PlotError('plot_overlay: runs is empty; give at least one (label, trace)')
    path = _png_path(path)
    figure = Figure(figsize=(10.0, 8.4), dpi=DPI, layout='constrained')
    q2_axes, q1_axes, torque_axes = figure.subplots(3, 1, sharex=True)
    figure.suptitle(title or 'comparison of runs')
    reference = next((trace for _, trace in runs if len(trace)), None)
    if reference is not None:
        q2_axes.plot(reference.t, np.degrees(reference.q2_ref), color='black', ls='--', lw=1.2,
                     label='q2 command')
        q1_axes.plot(reference.t, np.degrees(reference.q1_ref), color='black', ls='--', lw=1.2,
                     label='q1 target')
    for index, (label, trace) in enumerate(runs):
        color = f'C{index % 10}'
        name = f'{label} (fell at {trace.fall_time:.2f} s)' if trace.fell else label
        for axes, column in ((q2_axes, np.degrees(trace.q2)), (q1_axes, np.degrees(trace.q1)),
                             (torque_axes, trace.hip_torque)):
            axes.plot(trace.t, column, color=color, lw=1.4, label=name)
            if trace.fell and len(trace):
                axes.plot(trace.t[-1], column[-1], 'x', color=color, ms=9, mew=2)
    q2_axes.set_ylabel('hip angle q2 (deg)')
    q1_axes.set_ylabel('passive joint q1 (deg)')
    torque_axes.set_ylabel('hip torque (N m)')
    torque_axes.set_xlabel('time (s)')
    for axes in (q2_axes, q1_axes, torque_axes):
        axes.grid(True, alpha=0.3)
    q2_axes.legend(loc='best', fontsize='small')
    _save(figure, path)
    return path


SuccessGrid = tuple[str, Sequence[float], Sequence[float], Sequence[Sequence[float]]]
"""One heatmap panel: title, the x levels, the y levels, success[x][y] (1, 0, nan: invalid)."""


def plot_success_grids(panels: Sequence[SuccessGrid], path: Path, *, xlabel: str, ylabel: str,
                       title: str) -> Path:
    """Heatmaps of success over a grid of two axes, one panel each (the robustness benchmark's
    basins of attraction, docs/robustness.md): green balanced, red not, grey no such robot."""
    if not panels:
        raise PlotError(f'{path}: no grid to plot')
    path = _png_path(path)
    columns = min(len(panels), 3)
    rows = -(-len(panels) // columns)
    figure = Figure(figsize=(4.2 * columns, 3.6 * rows + 0.4), dpi=DPI, layout='constrained')
    figure.suptitle(title)
    colormap = colormaps['RdYlGn'].with_extremes(bad='lightgrey')
    for index, (name, xs, ys, success) in enumerate(panels):
        axes = figure.add_subplot(rows, columns, index + 1)
        values = np.ma.masked_invalid(np.asarray(success, dtype=float).T)
        axes.pcolormesh(_cell_edges(xs), _cell_edges(ys), values, cmap=colormap, vmin=0.0,
                        vmax=1.0, shading='flat')
        axes.set_title(name, fontsize='medium')
        axes.set_xlabel(xlabel)
        axes.set_ylabel(ylabel)
    _save(figure, path)
    return path


def _cell_edges(levels: Sequence[float]) -> npt.NDArray[np.float64]:
    """Edges of the cells centred on ``levels`` (one level: a cell of width 1)."""
    centres = np.asarray(levels, dtype=float)
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    middle = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate(([2 * centres[0] - middle[0]], middle, [2 * centres[-1] - middle[-1]]))


def _angle_panel(axes: Axes, trace: Trace) -> None:
    """q1, q2, the q2 command and the q1 target (dashed) in degrees, as in Figs. 3-5."""
    mark = _marker(trace)
    axes.plot(trace.t, np.degrees(trace.q1), color=Q1_COLOR, marker=mark, lw=1.6, label='q1')
    axes.plot(trace.t, np.degrees(trace.q1_ref), color=Q1_COLOR, lw=1.0, ls='--',
              marker=mark, label='q1 target')
    axes.plot(trace.t, np.degrees(trace.q2), color=Q2_COLOR, marker=mark, lw=1.6, label='q2')
    axes.plot(trace.t, np.degrees(trace.q2_ref), color='black', lw=1.0, ls=':',
              marker=mark, label='q2 command')
    axes.grid(True, alpha=0.3)
    _mark_fall(axes, trace, text=True)
    axes.legend(loc='best', fontsize='small', ncol=2)


def _torque_panel(axes: Axes, trace: Trace) -> None:
    """Hip torque; the commanded torque if it differs, and motor voltage on a twin axis if any."""
    mark = _marker(trace)
    axes.plot(trace.t, trace.hip_torque, color=TORQUE_COLOR, lw=1.4, marker=mark,
              label='hip torque')
    if not np.array_equal(trace.torque, trace.hip_torque):
        axes.plot(trace.t, trace.torque, color='gray', lw=0.9, ls='--',
                  marker=mark, label='commanded torque')
    axes.grid(True, alpha=0.3)
    _mark_fall(axes, trace, text=False)
    handles, labels = axes.get_legend_handles_labels()
    if np.any(trace.voltage != 0.0):
        volts = axes.twinx()
        volts.plot(trace.t, trace.voltage, color=VOLTAGE_COLOR, lw=1.0, alpha=0.8,
                   marker=mark, label='motor voltage')
        volts.set_ylabel('motor voltage (V)', color=VOLTAGE_COLOR)
        volts.tick_params(axis='y', colors=VOLTAGE_COLOR)
        more_handles, more_labels = volts.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    axes.legend(handles, labels, loc='best', fontsize='small')


def _stick_panel(axes: Axes, trace: Trace) -> None:
    """Snapshots of both links at regular intervals, light to dark, over the ground and foot."""
    rows = _snapshot_rows(trace)
    l1, l2 = trace.link_lengths
    q1, q2 = trace.q1[rows], trace.q2[rows]
    hip_x, hip_y = l1 * np.cos(q1), l1 * np.sin(q1)  # RobotModel.joint_positions, vectorised
    tip_x, tip_y = hip_x + l2 * np.cos(q1 + q2), hip_y + l2 * np.sin(q1 + q2)
    times = trace.t[rows]
    shades = colormaps['Blues'](np.linspace(0.3, 1.0, len(rows)) if len(rows) > 1 else [1.0])
    for k, shade in enumerate(shades):
        axes.plot([0.0, hip_x[k], tip_x[k]], [0.0, hip_y[k], tip_y[k]], '-o', color=shade,
                  lw=2.2, ms=3.5, zorder=2 + k)
    margin = 0.08 * (l1 + l2)
    xs, ys = np.concatenate(([0.0], hip_x, tip_x)), np.concatenate(([0.0], hip_y, tip_y))
    left, right = float(xs.min()) - margin, float(xs.max()) + margin
    bottom, top = min(float(ys.min()), 0.0) - margin, float(ys.max()) + margin
    axes.axhline(0.0, color='saddlebrown', lw=2.0, zorder=1)
    axes.fill_between([left, right], bottom, 0.0, color='tan', alpha=0.5, zorder=0)
    axes.plot(0.0, 0.0, marker='^', color='black', ms=11, zorder=50)
    axes.set_xlim(left, right)
    axes.set_ylim(bottom, top)
    axes.set_aspect('equal')
    axes.set_xlabel('x (m)')
    axes.set_ylabel('y (m)')
    span = (f't = {times[0]:.2f} s (light) to {times[-1]:.2f} s (dark)' if len(rows) > 1
            else f't = {times[0]:.2f} s')
    poses = f'{len(rows)} poses' if len(rows) > 1 else '1 pose'
    axes.set_title(f'{poses}, {span}', fontsize='medium')
    if trace.fell:
        axes.text(0.02, 0.97, f'fell at t = {trace.fall_time:.2f} s', transform=axes.transAxes,
                  va='top', color=FALL_COLOR, fontweight='bold')


def _snapshot_rows(trace: Trace) -> npt.NDArray[np.intp]:
    """Row indices of the stick poses: regular times over the step's motion, or the whole run.

    With a settled step the span ends at 1.25 x the settling time (the motion is over by then);
    otherwise it is the step window (or the whole run), cut at the last sample.
    """
    start, end = float(trace.t[0]), float(trace.t[-1])
    if trace.step is not None and start <= trace.step.start <= end:
        start, end = trace.step.start, min(trace.step.end, end)
        try:
            settling = compute_metrics(trace).settling_time_s
        except MetricsError:  # e.g. a non-finite column: draw the whole window
            settling = None
        if settling is not None and settling > 0.0:
            end = min(end, start + 1.25 * settling)
    instants = np.linspace(start, end, SNAPSHOTS) if end > start else np.array([start])
    rows = np.searchsorted(trace.t, instants).clip(0, len(trace) - 1)
    return np.unique(rows)


def _mark_fall(axes: Axes, trace: Trace, *, text: bool) -> None:
    """A vertical line at the fall time, with a label if ``text``."""
    if trace.fall_time is None:
        return
    axes.axvline(trace.fall_time, color=FALL_COLOR, lw=1.5, ls='-.')
    if text:
        axes.text(trace.fall_time, 0.97, f' fell at {trace.fall_time:.2f} s\n {trace.fall_reason}',
                  transform=axes.get_xaxis_transform(), color=FALL_COLOR, va='top',
                  ha='right' if trace.fall_time > 0.6 * trace.t[-1] else 'left', fontsize='small',
                  bbox={'facecolor': 'white', 'edgecolor': 'none', 'alpha': 0.85})


def _marker(trace: Trace) -> str:
    """Dots for a trace too short to draw as a line (a robot that fell at once), else none."""
    return 'o' if len(trace) < 3 else ''


def _default_title(trace: Trace) -> str:
    parts = [trace.scenario or 'run', trace.controller]
    return ', '.join(part for part in parts if part)


def _empty_text(trace: Trace) -> str:
    if trace.fall_time is not None:
        return f'no samples: the robot fell at t = {trace.fall_time:.2f} s\n{trace.fall_reason}'
    return 'no samples'


def _png_path(path: Path) -> Path:
    path = Path(path)
    if path.suffix.lower() != '.png':
        raise PlotError(f'plot path must end in .png, got {str(path)!r}')
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _save(figure: Figure, path: Path) -> None:
    FigureCanvasAgg(figure)
    figure.savefig(path, format='png', dpi=DPI)

