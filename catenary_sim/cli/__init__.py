"""The ``catenary-sim`` command line: one module per sub-command, each with ``add_parser`` and ``run``."""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from catenary_sim import __version__
from catenary_sim.cli import analytic, figures, modal, run, statics, validate
from catenary_sim.config import ConfigError
from catenary_sim.formfinding import FormFindingError
from catenary_sim.recording import RecordingError
from catenary_sim.runner import LockstepStalled
from catenary_sim.simulation import RunError
from catenary_sim.steppers import StepError

USER_ERRORS = (ConfigError, FormFindingError, RunError, StepError, LockstepStalled, RecordingError,
               FileExistsError)
"""Errors that are the input's, reported in one line (exit status 2) rather than as a traceback."""

SUBCOMMANDS = (run, validate, figures, statics, modal, analytic)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog='catenary-sim',
        description='Pantograph-catenary dynamics: dynamic runs, statics, modal and analytical models.')
    parser.add_argument('--version', action='version', version=f'catenary-sim {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    for module in SUBCOMMANDS:
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``catenary-sim`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except USER_ERRORS as error:
        print(f'catenary-sim: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('catenary-sim: interrupted', file=sys.stderr)
        return 130
