"""What every command-line tool of the project does the same way: exit codes and error output."""

from __future__ import annotations

import argparse
import os
import sys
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
