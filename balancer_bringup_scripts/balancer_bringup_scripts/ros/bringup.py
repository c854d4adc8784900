"""``balancer-bringup``: run a scenario on the ROS graph, record it, print the metrics, plot it.

Starts the plant, sensor, controller and reference nodes (each its own process, or all in this
one with ``--single-process``), records every topic into a rosbag2 MCAP bag from the moment the
graph is connected, starts the plant once the controller holds the whole reference, waits for
the run to end (or Ctrl-C with ``--duration 0``), stops everything, and reports from the bag,
with one line per input a node refused (from /diagnostics). With ``--link-delay``/``--link-loss``
(real-time mode) a relay node between the controller and the plant delays and drops commands.
Exit code 0, 1 if the robot fell, 2 on bad input, 3 if the graph failed (a node died, an input
went missing, the plant's command watchdog tripped, the controller refused part of the
scenario's reference).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from balancer_bringup_scripts.bag import read_rejections
from balancer_bringup_scripts.cli_common import (
    Progress,
    add_link_arguments,
    check_output_file,
    check_output_folder,
    link_parameters,
    watchdog,
)
from balancer_bringup_scripts.cli_sim import write_json
from balancer_bringup_scripts.command_timing import read_command_timing
from balancer_bringup_scripts.fields import ScenarioError, angle_value, read_text_file
from balancer_bringup_scripts.graph_params import (
    CONTROLLER,
    MODES,
    PLANT,
    GraphParams,
    graph_params,
    merged,
    read_params_yaml,
)
from balancer_bringup_scripts.metrics import RunMetrics, compute_metrics, format_table
from balancer_bringup_scripts.priority import (
    FIFO_RANGE,
    NICE_RANGE,
    REALTIME_FIFO,
    REALTIME_NICE,
    raise_priority,
    realtime_priority,
    run_normally,
)
from balancer_bringup_scripts.ros.graph import NodeInputError, RunResult, link_summary, run_graph
from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_plant.errors import BalancerError
from balancer_plant.watchdog import TRIPPED

BRINGUP_EPILOG = """\
examples (run ROS processes through tools/loopback-run, which keeps DDS on loopback):
  balancer-bringup straighten                         # Fig. 3 on the graph, bag + plot + metrics
  balancer-bringup crouch --imperfect --bias-deg 1    # Fig. 12
  balancer-bringup straighten --single-process        # the same nodes in one process, faster
  balancer-bringup straighten --mode realtime         # on the wall clock at 1 kHz
  balancer-bringup straighten --duration 0            # until Ctrl-C; drive it with balancer-cmd
  balancer-bringup straighten --single-process --link-delay 0.01 --link-loss 0.2   # real time

Exit code 0, 1 if the robot fell, 2 on bad input, 3 if the graph failed (a node died, an input
went missing, the plant's command watchdog put the actuator in its safe state). Topics,
parameters and the protocol: docs/ros_graph.md; failure behaviour: docs/failure.md.
"""


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    parser = argparse.ArgumentParser(
        prog='balancer-bringup', description=__doc__.split('\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=BRINGUP_EPILOG)
    parser.add_argument('scenario', help='shipped scenario name or scenario file')
    parser.add_argument('--controller', help='registry name of the control law')
    parser.add_argument('--mode', choices=MODES,
                        help='lockstep (default): the plant steps when the command arrives, '
                             'deterministic, equal to balancer-sim; realtime: on the wall clock '
                             '(the default with --link-delay or --link-loss)')
    parser.add_argument('--imperfect', action='store_true', help='all imperfections of Sect. 7.2')
    parser.add_argument('--bias-deg', type=float, help='q1 encoder bias (deg), Sect. 7.3')
    parser.add_argument('--bag', help='bag folder to record (default out/NAME/bag-TIME)')
    parser.add_argument('--no-bag', action='store_true',
                        help='record nothing (no metrics, no plot): the graph alone, faster')
    parser.add_argument('--params', help='ROS params file laid over the scenario\'s parameters')
    parser.add_argument('--duration', type=float, help='simulated time (s); 0 runs until Ctrl-C')
    parser.add_argument('--single-process', action='store_true',
                        help='all nodes in this process, one EventsExecutor')
    parser.add_argument('--fifo', type=int, metavar='P',
                        help=f'real time: run the graph under the real-time policy SCHED_FIFO '
                             f'at priority P ({FIFO_RANGE[0]}..{FIFO_RANGE[1]}; default '
                             f'{REALTIME_FIFO}), ahead of every normal process, so that other '
                             f'busy processes do not delay the loop (needs CAP_SYS_NICE or a '
                             f'limits.conf rtprio entry, else a warning and --nice alone); 0: '
                             f'not; the report after the run runs at the normal policy')
    parser.add_argument('--nice', type=int, metavar='N',
                        help=f'scheduling priority of the graph (Linux nice, '
                             f'{NICE_RANGE[0]}..{NICE_RANGE[1]}; lower runs first): real time '
                             f'asks for {REALTIME_NICE} by default, the fallback where '
                             f'SCHED_FIFO is not allowed (needs CAP_SYS_NICE, else a warning); '
                             f'lockstep leaves it as it is')
    parser.add_argument('--json', metavar='FILE', help='also write the metrics as JSON')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    add_link_arguments(parser)
    return parser


def prepare(args: argparse.Namespace) -> tuple[Scenario, GraphParams, Path | None]:
    """The scenario, the graph's parameters and the bag folder from the command line."""
    forever = args.duration is not None and args.duration == 0
    scenario = load_scenario(args.scenario).with_overrides(
        controller=args.controller, duration=None if forever else args.duration)
    if scenario.sweep is not None:
        raise ScenarioError(f'{scenario.name} sweeps {scenario.sweep[0]} over '
                            f'{len(scenario.sweep[1])} values: a sweep is an offline experiment '
                            f'(balancer-sim run {args.scenario}); the graph runs one scenario')
    bias = None if args.bias_deg is None else angle_value(f'{args.bias_deg} deg', '--bias-deg')
    scenario = scenario.with_imperfections(imperfect=args.imperfect, passive_bias=bias,
                                           link=link_parameters(args), watchdog=watchdog(args))
    mode = args.mode or ('realtime' if scenario.imperfections.link is not None else 'lockstep')
    params = graph_params(scenario, mode=mode, run_forever=forever)
    if args.params:
        path = Path(args.params)
        text = read_text_file(path, '--params')
        overrides = read_params_yaml(text, f'--params {path}')
        check_overrides(overrides, str(params[CONTROLLER]['controller']), f'--params {path}')
        params = merged(params, overrides)
    if not math.isfinite(float(params[PLANT]['duration'])):
        raise ScenarioError('--duration must be finite')
    if args.no_bag and args.bag:
        raise ScenarioError('--bag and --no-bag exclude each other')
    if args.nice is not None and not NICE_RANGE[0] <= args.nice <= NICE_RANGE[1]:
        raise ScenarioError(f'--nice must be in {NICE_RANGE[0]}..{NICE_RANGE[1]}, got {args.nice}')
    if args.fifo is not None and args.fifo != 0 and not FIFO_RANGE[0] <= args.fifo <= FIFO_RANGE[1]:
        raise ScenarioError(f'--fifo must be 0 (off) or in {FIFO_RANGE[0]}..{FIFO_RANGE[1]}, '
                            f'got {args.fifo}')
    if args.fifo and mode != 'realtime':
        raise ScenarioError('--fifo is for --mode realtime: lockstep waits for every answer, so '
                            'other processes only slow it down')
    stamp = time.strftime('%Y%m%d-%H%M%S')
    bag = Path(args.bag) if args.bag else Path('out') / scenario.name / f'bag-{stamp}'
    if args.json:
        check_output_file(Path(args.json), '--json')
    if args.no_bag:
        return scenario, params, None
    check_output_folder(bag, '--bag', new=True)
    return scenario, params, bag


def check_overrides(overrides: GraphParams, controller: str, where: str) -> None:
    """Refuse a --params entry a node does not declare, or a value its range refuses, before any
    node starts (a node would refuse it at start, and the run would end with exit 3)."""
    from balancer_bringup_scripts.ros.param_docs import node_parameters  # noqa: PLC0415

    tables = node_parameters(controller)
    for node, values in overrides.items():
        declared = {param.name: param for param in tables[node]}
        for name, value in values.items():
            if name == 'use_sim_time':
                continue
            if name not in declared:
                raise ScenarioError(f'{where}: node {node} has no parameter {name!r} '
                                    f'(the node\'s --help and docs/ros_graph.md list them)')
            reason = declared[name].problem(value)
            if reason:
                raise ScenarioError(f'{where}: {node}: {reason}')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``balancer-bringup``."""
    args = build_parser().parse_args(argv)
    try:
        scenario, params, bag = prepare(args)
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    realtime = params[PLANT]['mode'] == 'realtime'
    # Before rclpy starts: its threads and every node process inherit the priority.
    warnings = []
    if realtime:
        warnings = realtime_priority(REALTIME_FIFO if args.fifo is None else args.fifo,
                                     REALTIME_NICE if args.nice is None else args.nice)
    elif args.nice is not None:
        warnings = [raise_priority(args.nice)]
    for warning in filter(None, warnings):
        print(f'warning: {warning}', file=sys.stderr)
    fifo_refused = realtime and args.fifo != 0 and os.sched_getscheduler(0) != os.SCHED_FIFO
    long_run = scenario.duration / scenario.control_period > 2000 and not args.quiet
    label = f'{scenario.name} [{params[CONTROLLER]["controller"]}, {params[PLANT]["mode"]}]'
    try:
        result = run_graph(scenario, params, bag, single_process=args.single_process,
                           progress=Progress(label) if long_run else None)
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return 3
    finally:
        run_normally()  # the graph has stopped: the report must not run ahead of everything
    try:
        return report(result, scenario, str(params[CONTROLLER]['controller']),
                      Path(args.json) if args.json else None, fifo_refused=fifo_refused)
    except NodeInputError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return 3
    except OSError as error:  # the plot or the JSON after the run: e.g. the disk filled up
        print(f'error: cannot write the results: {error.strerror or error} '
              f'({error.filename or "?"})', file=sys.stderr)
        return 3


def overload_hint(fault: str, scenario: Scenario, fifo_refused: bool = False) -> str:
    """What to try when the command watchdog tripped on a link without faults: the graph did
    not keep up with the wall clock ('' for any other fault, or a link that loses or delays);
    first of all SCHED_FIFO, if it was asked for and refused."""
    link = scenario.imperfections.link
    if not fault.startswith(TRIPPED) or (link is not None and (link.delay or link.loss)):
        return ''
    fifo = ('allowing SCHED_FIFO (as root, or with a limits.conf rtprio entry for your user), '
            if fifo_refused else '')
    return (f'no link fault was asked for: the graph itself did not answer in time at '
            f'{1.0 / scenario.control_period:g} Hz on this machine; try {fifo}--single-process, '
            f'a lower control rate, a longer --watchdog, or fewer other busy processes '
            f'(docs/performance.md, section 4b)')


def report(result: RunResult, scenario: Scenario, controller: str,
           json_path: Path | None = None, *, fifo_refused: bool = False) -> int:
    """Metrics table, command counts and plot from the bag (and JSON); the exit code.
    ``fifo_refused``: the graph ran in real time without the SCHED_FIFO it asked for."""
    trace = result.trace
    for rejection in ([] if result.bag is None else read_rejections(result.bag)):
        print(f'rejected: {rejection.line()}', file=sys.stderr)
    if result.bag is None:
        print(f'no bag (--no-bag): {result.steps} steps')
    else:
        print(f'bag: {result.bag} ({len(trace)} steps)')
        for topic, missing in (result.gaps or {}).items():
            print(f'warning: the bag lacks {missing} of the plant\'s {result.steps} steps on '
                  f'{topic} (in /run_info: recording_gaps)', file=sys.stderr)
    if 'ignored_messages' in trace.extra:  # not the plant's steps: foreign or refused
        print(f'ignored (not the plant\'s own): {trace.extra["ignored_messages"]}',
              file=sys.stderr)
    if result.stepping_s > 0 and result.steps:
        print(f'stepped in {result.stepping_s:.2f} s wall '
              f'({result.real_time_factor(scenario.control_period):.2f}x real time)')
    metrics: RunMetrics | None = None
    if len(trace) and result.bag is not None:
        try:
            metrics = compute_metrics(trace)
        except BalancerError as error:
            # e.g. a real-time run whose first command never came: report the fault and the
            # fall below, not a metric's complaint about the missing command.
            print(f'no metrics: {error}', file=sys.stderr)
    if metrics is not None and result.bag is not None:
        print(format_table([(controller, metrics)]))
        print(command_summary(metrics, len(trace), result.link, scenario))
        timing = read_command_timing(result.bag).describe()
        if timing:
            print(f'command {timing}')
        from balancer_bringup_scripts.plots import plot_run  # noqa: PLC0415 (matplotlib is slow)

        png = plot_run(trace, result.bag.parent / f'{result.bag.name}.png',
                       title=f'{scenario.name}: {controller} (ROS graph)')
        print(f'plot: {png}')
        if json_path is not None:
            write_json(json_path, [(controller, metrics)], [{}])
            print(f'metrics: {json_path}')
    if result.fault:
        print(f'error: {result.fault}', file=sys.stderr)
        hint = overload_hint(result.fault, scenario, fifo_refused)
        if hint:
            print(f'hint: {hint}', file=sys.stderr)
    if trace.fell:
        print(f'FELL at t = {trace.fall_time:.3f} s: {trace.fall_reason}', file=sys.stderr)
    return 3 if result.fault else 1 if trace.fell else 0


def command_summary(metrics: RunMetrics, steps: int, link: dict[str, int] | None,
                    scenario: Scenario) -> str:
    """The plant's late and missing counts, and with a link relay its own counts."""
    text = (f'commands: {metrics.late_commands} late, {metrics.missing_commands} missing of '
            f'{steps} steps (the plant\'s counts)')
    if link is not None and scenario.imperfections.link is not None:
        text += f'\nlink: {scenario.imperfections.link.describe()}: {link_summary(link)}'
    return text


if __name__ == '__main__':
    raise SystemExit(main())
