"""What every command-line tool of the project does the same way: exit codes and error output."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable

from balancer_plant.errors import BalancerError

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
