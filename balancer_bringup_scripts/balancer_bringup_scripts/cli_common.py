"""What every command-line tool of the project does the same way: exit codes and error output."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from balancer_plant.checks import check_number
from balancer_plant.errors import BalancerError
from balancer_plant.link_faults import LinkParameters
from balancer_plant.watchdog import MAX_WATCHDOG

EXIT_BAD_INPUT = 2
"""Exit code for input the tool refused (with an ``error: ...`` line on stderr)."""
EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C, as a shell reports SIGINT."""


def run_handler(args: argparse.Namespace) -> int:
    """Call ``args.handler(args)``; bad input becomes ``error: ...`` and exit code 2."""
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        return handler(args)
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print('interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): stop quietly, as Unix tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """--link-delay, --link-loss, --link-seed: faults between controller and plant (issue 6);
    --watchdog: the plant's command watchdog."""
    parser.add_argument('--link-delay', type=float, metavar='SECONDS',
                        help='fixed delay of every command from the controller to the plant')
    parser.add_argument('--link-loss', type=float, metavar='FRACTION',
                        help='probability (0..1) that a command is lost, drawn per command')
    parser.add_argument('--link-seed', type=int, metavar='N',
                        help='seed of the loss draws (default 0): the same seed loses the '
                             'same commands')
    parser.add_argument('--watchdog', type=float, metavar='SECONDS',
                        help='the plant\'s command watchdog: sim time without a fresh command '
                             'before the actuator goes to its safe state (default 0.05 s plus '
                             'the link delay; real time, or offline behind a faulty link)')


def link_parameters(args: argparse.Namespace) -> LinkParameters | None:
    """The link faults the options ask for; None when neither a delay nor a loss is given."""
    if args.link_delay is None and args.link_loss is None:
        if args.link_seed is not None:
            raise BalancerError('--link-seed needs --link-loss (or --link-delay)')
        return None
    return LinkParameters(delay=0.0 if args.link_delay is None else args.link_delay,
                          loss=0.0 if args.link_loss is None else args.link_loss,
                          seed=0 if args.link_seed is None else args.link_seed)


def watchdog(args: argparse.Namespace) -> float | None:
    """--watchdog, checked: a positive number of seconds (at most an hour), or None."""
    if args.watchdog is None:
        return None
    return check_number('--watchdog', args.watchdog, minimum=0.0, exclusive_minimum=True,
                        maximum=MAX_WATCHDOG, unit='s')


def _probe(folder: Path, option: str) -> None:
    """Create ``folder`` (and parents) and write a probe file in it, or BalancerError."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix='.write-probe-') as probe:
            probe.write(b'x')
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as error:
        raise BalancerError(f'{option}: cannot write in {folder}: '
                            f'{error.strerror or error}') from None


def check_output_folder(path: Path, option: str, *, new: bool = False) -> Path:
    """Check before a run that ``path`` is (or can become) a writable folder; ``new``: that it
    does not exist yet and its parent is writable (a bag folder). Creates the parent folders."""
    if new:
        if path.exists() or path.is_symlink():
            raise BalancerError(f'{option}: {path} exists already; choose a new folder')
        _probe(path.parent, option)
        return path
    if path.exists() and not path.is_dir():
        raise BalancerError(f'{option}: {path} exists and is not a folder')
    _probe(path, option)
    return path


def check_output_file(path: Path, option: str) -> Path:
    """Check before a run that ``path`` is a regular file that can be written (or can be
    created): not a folder, not a device such as /dev/full. Creates the parent folders."""
    if path.is_dir():
        raise BalancerError(f'{option}: {path} is a folder, not a file')
    if path.exists() and not path.is_file():
        raise BalancerError(f'{option}: {path} is not a regular file')
    if path.exists() and not os.access(path, os.W_OK):
        raise BalancerError(f'{option}: {path} is not writable')
    _probe(path.parent, option)
    return path


def write_output(path: Path, text: str, option: str) -> None:
    """Write a result file; a failure (disk full, ...) is BalancerError naming the option."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding='utf-8')
    except OSError as error:
        raise BalancerError(f'{option}: cannot write {path}: {error.strerror or error}') from None


class Progress:
    """A progress line on stderr, at most every 10 %, for runs long enough to make a person wait.

    On a terminal the line is rewritten in place; elsewhere (a CI log) each report is a line.
    """

    def __init__(self, label: str, enabled: bool = True) -> None:
        self.label = label
        self.enabled = enabled
        self.start = time.perf_counter()
        self._shown = -1
        self._in_place = sys.stderr.isatty()

    def __call__(self, fraction: float) -> None:
        """Report the fraction done (0..1)."""
        tenth = int(fraction * 10)
        if not self.enabled or tenth == self._shown:
            return
        self._shown = tenth
        text = f'{self.label}: {fraction * 100:3.0f} % ({time.perf_counter() - self.start:.1f} s)'
        if self._in_place:
            print(f'\r{text}', end='\n' if fraction >= 1.0 else '', file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)
