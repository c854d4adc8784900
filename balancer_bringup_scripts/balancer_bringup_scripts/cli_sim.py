"""``balancer-sim``: run the paper's scenarios (or your own) offline, print metrics, write plots.

Thin over the library: the scenario loader, :func:`simulate`, the metrics and the plots.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from balancer_bringup_scripts.bag import write_trace_bag
from balancer_bringup_scripts.cli_common import (
    Progress,
    add_link_arguments,
    check_output_file,
    check_output_folder,
    link_parameters,
    run_handler,
    watchdog,
    write_output,
)
from balancer_bringup_scripts.fast_sim import ENGINES
from balancer_bringup_scripts.fields import ScenarioError, angle_value
from balancer_bringup_scripts.metrics import RunMetrics, compute_metrics, format_table
from balancer_bringup_scripts.robustness import cli as robustness_cli
from balancer_bringup_scripts.scenario import (
    Scenario,
    load_scenario,
    robot_parameters,
    shipped_scenarios,
)
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import Trace
from balancer_control.analysis import closed_loop_poles
from balancer_control.controllers.base import Reference
from balancer_control.gains import balance_coefficients
from balancer_control.registry import CONTROLLERS, controller_class, make_controller
from balancer_plant.errors import BalancerError
from balancer_plant.model import JointState, RobotModel

EPILOG = """\
examples:
  balancer-sim list
  balancer-sim run straighten            # Fig. 3: metrics table, out/straighten/straighten.png
  balancer-sim run straighten --bag out/straighten/bag   # ... and a rosbag2 MCAP bag
  balancer-sim run crouch --controller angular_momentum_2012 --json crouch.json
  balancer-sim run poles                       # Fig. 6: one run per pole, overlay plot
  balancer-sim run my_robot.yaml --pole 5 --duration 10
  balancer-sim compare straighten --controllers angular_momentum,angular_momentum_2012
  balancer-sim gains --q2d -90deg --pole 7
  balancer-sim run crouch --imperfect --bias-deg 1   # Fig. 12
  balancer-sim run straighten --link-delay 0.02 --link-loss 0.3   # late and lost commands
  balancer-sim run link_delay_sweep            # docs/failure.md: up to which delay it balances

Angles on the command line are in rad, or in degrees with a 'deg' suffix (-90deg).
The scenario file format is described in docs/scenarios.md.
"""


ANGLE_OPTIONS = ('--q2d',)
"""Options whose value may be a negative angle."""


def run_labelled(runs: Sequence[tuple[str, Scenario]], quiet: bool,
                 engine: str = 'auto') -> list[tuple[str, Trace]]:
    """Simulate each scenario, with progress on stderr for long runs."""
    traces = []
    for label, scenario in runs:
        long_run = scenario.duration / scenario.control_period > 20_000
        progress = Progress(f'{scenario.name} [{label}]', long_run and not quiet)
        traces.append((label, simulate(scenario, progress=progress, engine=engine)))
    return traces


def report(traces: list[tuple[str, Trace]], labels: list[Labels], args: argparse.Namespace,
           name: str) -> int:
    """Print the metrics table, write the plot (and JSON); exit code 1 if any run fell."""
    from balancer_bringup_scripts.plots import (  # noqa: PLC0415 (matplotlib is slow)
        plot_overlay,
        plot_run,
    )

    metrics = [(label, compute_metrics(trace)) for label, trace in traces]
    print(format_table(metrics))
    out = output_folder(args, name)
    png = out / f'{name}.png'
    if len(traces) == 1:
        plot_run(traces[0][1], png, title=f'{name}: {traces[0][0]}')
    else:
        plot_overlay(traces, png, title=name)
    print(f'plot: {png}')
    if args.json:
        write_json(Path(args.json), metrics, labels)
        print(f'metrics: {args.json}')
    if args.bag:
        for folder, (_, trace) in zip(bag_folders(args, traces), traces, strict=True):
            write_trace_bag(trace, folder)
            print(f'bag: {folder}')
    for label, trace in traces:
        if trace.fell:
            print(f'FELL [{label}] at t = {trace.fall_time:.3f} s: {trace.fall_reason}',
                  file=sys.stderr)
    return 1 if any(trace.fell for _, trace in traces) else 0


def bag_folders(args: argparse.Namespace, runs: Sequence[tuple[str, object]]) -> list[Path]:
    """Where --bag puts each run's bag: the folder itself, or one sub-folder per label."""
    if not args.bag:
        return []
    root = Path(args.bag)
    folders = [root] if len(runs) == 1 else [root / label for label, _ in runs]
    for folder in folders:
        check_output_folder(folder, '--bag', new=True)
    return folders


def output_folder(args: argparse.Namespace, name: str) -> Path:
    """The --out folder (default out/NAME), checked writable."""
    return check_output_folder(Path(args.out) if args.out else Path('out') / name, '--out')


def write_json(path: Path, metrics: list[tuple[str, RunMetrics]], labels: list[Labels]) -> None:
    """One JSON object for a single run; for several, a list of objects with their labels."""
    if len(metrics) == 1:
        payload: object = metrics[0][1].as_dict()
    else:
        payload = [{**label, **m.as_dict()} for label, (_, m) in zip(labels, metrics, strict=True)]
    write_output(path, json.dumps(payload, indent=2) + '\n', '--json')


def with_imperfections(scenario: Scenario, args: argparse.Namespace) -> Scenario:
    """Apply --imperfect (all of Sect. 7.2), --bias-deg (Sect. 7.3), --link-* to a scenario."""
    bias = None
    if args.bias_deg is not None:
        bias = angle_value(f'{args.bias_deg} deg', '--bias-deg')
    link = link_parameters(args)
    seconds = watchdog(args)  # its own errors name --watchdog
    try:
        return scenario.with_imperfections(imperfect=args.imperfect, passive_bias=bias,
                                           link=link, watchdog=seconds)
    except BalancerError as error:
        raise ScenarioError(f'--bias-deg: {error}') from None


Labels = dict[str, object]
"""What tells runs apart: the controller and any swept parameter, e.g. {'pole': 7.0}."""


def label_text(labels: Labels, others: Sequence[Labels]) -> str:
    """A short name for a run: the labels that differ between the runs (all, if alone)."""
    keys = [key for key in labels if len(others) == 1
            or any(other.get(key) != labels[key] for other in others)] or list(labels)
    return ' '.join(str(labels[k]) if k == 'controller' else f'{k}={labels[k]:g}'
                    for k in keys)


def variants(scenario: Scenario) -> list[tuple[Labels, Scenario]]:
    """The runs of a scenario: one per value of its sweep, each labelled with its controller."""
    return [({'controller': variant.controller, **labels}, variant)
            for labels, variant in scenario.sweep_variants()]


def command_run(args: argparse.Namespace) -> int:
    """``run``: one scenario (or its sweep), metrics table, plot, optional JSON."""
    scenario = with_imperfections(load_scenario(args.scenario).with_overrides(
        controller=args.controller, pole=args.pole, duration=args.duration), args)
    if args.pole is not None and scenario.sweep is not None and scenario.sweep[0] == 'pole':
        scenario = replace(scenario, sweep=None)  # --pole replaces a pole sweep
    return run_all(variants(scenario), args, scenario.name)


def command_compare(args: argparse.Namespace) -> int:
    """``compare``: the same scenario (and its sweep) with several controllers."""
    names = [name.strip() for name in args.controllers.split(',') if name.strip()]
    if not names:
        raise ScenarioError('--controllers: give at least one controller name')
    base = with_imperfections(load_scenario(args.scenario).with_overrides(
        duration=args.duration), args)
    runs: list[tuple[Labels, Scenario]] = []
    for name in names:
        takes_pole = any(spec.name == 'pole' for spec in controller_class(name).parameters)
        if args.pole is not None and not takes_pole:
            print(f'note: {name} has no pole parameter; --pole does not apply to it',
                  file=sys.stderr)
        runs += variants(base.with_overrides(controller=name,
                                             pole=args.pole if takes_pole else None))
    return run_all(runs, args, f'{base.name}_compare')


def run_all(runs: list[tuple[Labels, Scenario]], args: argparse.Namespace, name: str) -> int:
    """Simulate every run, then print, plot and save their results together."""
    all_labels = [labels for labels, _ in runs]
    named = [(label_text(labels, all_labels), scenario) for labels, scenario in runs]
    bag_folders(args, named)  # refuse an unusable output before the runs, not after
    output_folder(args, name)
    if args.json:
        check_output_file(Path(args.json), '--json')
    traces = run_labelled(named, args.quiet, args.engine)
    return report(traces, all_labels, args, name)


def command_list(args: argparse.Namespace) -> int:
    """``list``: shipped scenarios and controllers."""
    print('scenarios:')
    for name, path in sorted(shipped_scenarios().items()):
        print(f'  {name:22s} {load_scenario(str(path)).description}')
    print('controllers:')
    for name, cls in CONTROLLERS.items():
        params = ', '.join(f'{s.name}={s.default:g} {s.unit}' for s in cls.parameters)
        print(f'  {name:22s} {cls.summary} [{params}]')
    return 0


def cli_angle(text: str, where: str) -> float:
    """An angle typed on the command line: rad, or degrees with a 'deg' suffix (-90deg)."""
    stripped = text.strip()
    if stripped.endswith('deg'):
        return angle_value(f'{stripped[:-3].strip()} deg', where)
    try:
        number = float(stripped)
    except ValueError:
        raise ScenarioError(f'{where}: expected an angle in rad or as -90deg, '
                            f'got {text!r}') from None
    return angle_value(number, where)


def command_gains(args: argparse.Namespace) -> int:
    """``gains``: the balanced q1d, the gains and the closed-loop eigenvalues for a target."""
    q2d = cli_angle(args.q2d, '--q2d')
    model = RobotModel(robot_parameters(args.robot, '--robot'))
    params = {} if args.pole is None else {'pole': args.pole}
    controller = make_controller(args.controller, model, params)
    coeffs = balance_coefficients(model, q2d)
    poles = closed_loop_poles(model, controller, Reference(q2d))
    controller.torque(JointState(coeffs.q1d, q2d, 0.0, 0.0))
    print(f'controller: {args.controller} {controller.params}')
    print(f'target:     q2d = {q2d:.6f} rad ({math.degrees(q2d):.3f} deg)')
    print(f'balanced:   q1d = {coeffs.q1d:.6f} rad ({math.degrees(coeffs.q1d):.3f} deg)')
    print(f'eq (14):    K = {coeffs.K:.6g}, gamma2 = {coeffs.gamma2:.6g}, a = {coeffs.a:.6g}, '
          f'beta = {coeffs.beta:.6g}, gamma1 = {coeffs.gamma1:.6g}')
    internal = controller.report()
    skip = {'L', 'L_ref', 'X', 'X_dot', 'torque', 'q1d', 'q2d'}
    print('gains:      ' + ', '.join(f'{k} = {v:.6g}' for k, v in internal.items()
                                     if k not in skip))
    print('closed-loop eigenvalues (numerical Jacobian of the nonlinear loop):')
    for pole in poles:
        print(f'  {pole.real:+.4f} {pole.imag:+.4f}j')
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser, with one sub-command per job."""
    parser = argparse.ArgumentParser(
        prog='balancer-sim', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Simulate the 2D balancer offline (no ROS): the paper\'s experiments or '
                    'your own scenario files.', epilog=EPILOG)
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    def outputs(p: argparse.ArgumentParser) -> None:
        p.add_argument('--duration', type=float, metavar='S', help='override the duration (s)')
        p.add_argument('--pole', type=float, metavar='P',
                       help='override the controller\'s pole parameter (poles at -P, 1/s)')
        p.add_argument('--out', metavar='DIR', help='folder for the plot (default out/NAME)')
        p.add_argument('--json', metavar='FILE', help='also write the metrics as JSON')
        p.add_argument('--bag', metavar='DIR',
                       help='also write the run as a rosbag2 MCAP bag (a new folder; one '
                            'sub-folder per run for sweeps and comparisons)')
        p.add_argument('--quiet', action='store_true', help='no progress line on stderr')
        p.add_argument('--engine', choices=ENGINES, default='auto',
                       help='python: the reference loop; compiled: the same loop in numba '
                            '(every imperfection, bit-for-bit equal); auto (default): compiled '
                            'whenever numba is installed (docs/performance.md)')
        p.add_argument('--imperfect', action='store_true',
                       help='all imperfections of Sect. 7.2: delay, Table 1 estimated model, '
                            'encoders, observer, DC motor + servo (docs/imperfections.md)')
        p.add_argument('--bias-deg', type=float, metavar='B',
                       help='bias of B degrees on the passive-joint encoder (Sect. 7.3); '
                            'alone, everything else stays perfect (Fig. 14)')
        add_link_arguments(p)

    run = sub.add_parser('run', help='run a scenario, print metrics, write the plot',
                         description='Run a shipped scenario (see `list`) or a scenario file. '
                                     'Exit code 1 if the robot fell, 2 on bad input.')
    run.add_argument('scenario', metavar='SCENARIO', help='shipped name or path of a .yaml file')
    run.add_argument('--controller', metavar='NAME', help=f'one of {", ".join(CONTROLLERS)}')
    outputs(run)
    run.set_defaults(handler=command_run)

    compare = sub.add_parser('compare', help='run one scenario with several controllers',
                             description='Run the same scenario once per controller; one '
                                         'overlay plot, one table, JSON list with --json.')
    compare.add_argument('scenario', metavar='SCENARIO')
    compare.add_argument('--controllers', required=True, metavar='A,B,C',
                         help=f'comma-separated, from {", ".join(CONTROLLERS)}')
    outputs(compare)
    compare.set_defaults(handler=command_compare)

    listing = sub.add_parser('list', help='list shipped scenarios and controllers')
    listing.set_defaults(handler=command_list)

    gains = sub.add_parser('gains', help='gains and closed-loop eigenvalues at a target',
                           description='Print the balanced q1d, the gains, K and gamma2 of '
                                       'eq (14) and the closed-loop eigenvalues for a target.')
    gains.add_argument('--q2d', required=True, metavar='ANGLE',
                       help='target hip angle: rad, or degrees as -90deg')
    gains.add_argument('--pole', type=float, metavar='P', help='pole parameter (1/s)')
    gains.add_argument('--controller', default='angular_momentum', metavar='NAME',
                       help=f'one of {", ".join(CONTROLLERS)} (default angular_momentum)')
    gains.add_argument('--robot', default='table1_simulator', metavar='SET',
                       help='parameter set: table1_simulator (default) or table1_controller')
    gains.set_defaults(handler=command_gains)
    robustness_cli.add_parser(sub)
    return parser


def join_negative_angles(argv: Sequence[str]) -> list[str]:
    """Let ``--q2d -90deg`` through: argparse would take '-90deg' for an option."""
    joined: list[str] = []
    for arg in argv:
        if joined and joined[-1] in ANGLE_OPTIONS and arg[:1] == '-' and arg[1:2].isdigit():
            joined[-1] = f'{joined[-1]}={arg}'
        else:
            joined.append(arg)
    return joined


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, run, turn bad input into ``error: ...`` and exit code 2."""
    parser = build_parser()
    args = parser.parse_args(join_negative_angles(sys.argv[1:] if argv is None else argv))
    return run_handler(args)


if __name__ == '__main__':
    sys.exit(main())
