"""``balancer-bag``: inspect rosbag2 bags of balancer runs, measure and plot them, export CSV.

Works on bags written from an offline run (``balancer-bag write``) and on bags recorded from the
ROS graph alike: both have the topics of :mod:`balancer_plant.topics`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from balancer_bringup_scripts.bag import bag_info, export_csv, read_trace_bag, write_trace_bag
from balancer_bringup_scripts.bag.repair import repair_bag
from balancer_bringup_scripts.cli_common import (
    check_output_file,
    check_output_folder,
    run_handler,
    write_output,
)
from balancer_bringup_scripts.command_timing import read_command_timing
from balancer_bringup_scripts.metrics import compute_metrics, format_table

EPILOG = """\
examples:
  balancer-bag write straighten out/straighten_bag --duration 2   # simulate, save as a bag
  balancer-bag info out/straighten_bag
  balancer-bag metrics out/straighten_bag --json out/straighten_bag.json
  balancer-bag plot out/straighten_bag --out out/plots            # out/plots/straighten_bag.png
  balancer-bag export out/straighten_bag --csv out/straighten_csv  # one CSV per topic
  balancer-bag repair out/killed_bag                              # after a recorder died

A bag is a rosbag2 folder (metadata.yaml and an .mcap file), as `ros2 bag record` writes it.
"""


def command_info(args: argparse.Namespace) -> int:
    """``info``: files, size, storage, duration, start and end, the run, topics and counts, and
    for a recorded run the command latencies the plant measured."""
    print(bag_info(Path(args.bag)))
    timing = read_command_timing(Path(args.bag)).describe()
    if timing:
        print(f'commands:  {timing}')
    return 0


def command_metrics(args: argparse.Namespace) -> int:
    """``metrics``: the run's metrics table from the bag (and JSON with --json)."""
    bag = Path(args.bag)
    if args.json:
        check_output_file(Path(args.json), '--json')
    trace = read_trace_bag(bag)
    metrics = compute_metrics(trace)
    print(format_table([(trace.controller or bag.name, metrics)]))
    if 'ignored_messages' in trace.extra:
        print(f'ignored (not the plant\'s own): {trace.extra["ignored_messages"]}')
    if args.json:
        path = Path(args.json)
        write_output(path, json.dumps(metrics.as_dict(), indent=2) + '\n', '--json')
        print(f'metrics: {path}')
    return 0


def command_plot(args: argparse.Namespace) -> int:
    """``plot``: the run figure (angles, torque, stick diagram) of the bag as a PNG."""
    from balancer_bringup_scripts.plots import plot_run  # noqa: PLC0415 (matplotlib is slow)

    bag = Path(args.bag)
    out = check_output_folder(Path(args.out) if args.out else bag.parent, '--out')
    trace = read_trace_bag(bag)
    png = plot_run(trace, out / f'{bag.resolve().name}.png',
                   title=f'{bag.resolve().name}: {trace.scenario or "?"} [{trace.controller}]')
    print(f'plot: {png}')
    return 0


def command_export(args: argparse.Namespace) -> int:
    """``export``: one CSV per topic, message fields flattened, with a header row."""
    for path in export_csv(Path(args.bag), check_output_folder(Path(args.csv), '--csv')):
        print(path)
    return 0


def command_write(args: argparse.Namespace) -> int:
    """``write``: simulate a scenario offline and save its trace as a bag."""
    # Imported here: scipy and matplotlib take a second, and only plot and write need them.
    from balancer_bringup_scripts.scenario import load_scenario  # noqa: PLC0415
    from balancer_bringup_scripts.sim import simulate  # noqa: PLC0415

    scenario = load_scenario(args.scenario).with_overrides(duration=args.duration)
    check_output_folder(Path(args.bag), 'BAG', new=True)
    trace = simulate(scenario)
    print(f'bag: {write_trace_bag(trace, Path(args.bag))} ({len(trace)} rows)')
    return 0


def command_repair(args: argparse.Namespace) -> int:
    """``repair``: rebuild a bag whose recorder died from what its MCAP file still holds."""
    print(repair_bag(Path(args.bag)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser, with one sub-command per job."""
    parser = argparse.ArgumentParser(
        prog='balancer-bag', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Inspect, measure, plot and export rosbag2 bags of 2D balancer runs '
                    '(no ROS install needed). Exit code 2 on bad input.', epilog=EPILOG)
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    def bag_command(name: str, help_text: str,
                    handler: Callable[[argparse.Namespace], int]) -> argparse.ArgumentParser:
        command = sub.add_parser(name, help=help_text, description=help_text)
        command.add_argument('bag', metavar='BAG', help='rosbag2 bag folder')
        command.set_defaults(handler=handler)
        return command

    bag_command('info', 'summarise a bag: storage, duration, topics and message counts',
                command_info)
    metrics = bag_command('metrics', 'print the run metrics of a bag (as balancer-sim does)',
                          command_metrics)
    metrics.add_argument('--json', metavar='FILE', help='also write the metrics as JSON')
    plot = bag_command('plot', 'plot a bag: angles, torque and a stick diagram (PNG)',
                       command_plot)
    plot.add_argument('--out', metavar='DIR',
                      help='folder for BAG_NAME.png (default: the folder holding the bag)')
    export = bag_command('export', 'export every topic of a bag as a CSV file', command_export)
    export.add_argument('--csv', required=True, metavar='DIR', help='folder for the CSV files')

    bag_command('repair', 'rebuild a bag left by a killed recorder: keep every complete '
                'message, write a new .mcap and metadata.yaml', command_repair)

    write = sub.add_parser('write', help='simulate a scenario and save it as a bag',
                           description='Run a scenario offline (as balancer-sim run does) and '
                                       'write its trace as a new bag folder.')
    write.add_argument('scenario', metavar='SCENARIO', help='shipped name or path of a .yaml file')
    write.add_argument('bag', metavar='BAG', help='new bag folder to create')
    write.add_argument('--duration', type=float, metavar='S', help='override the duration (s)')
    write.set_defaults(handler=command_write)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, run, turn bad input into ``error: ...`` and exit code 2."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    return run_handler(args)


if __name__ == '__main__':
    sys.exit(main())
