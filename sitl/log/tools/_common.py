"""Shared CLI plumbing for the log tools: one-line errors, a standalone `main`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from sitl.log.reader import LogReadError
from sitl.log.writer import LogWriteError

EXIT_OK = 0
EXIT_FAIL = 1      # the tool ran and found a problem (divergence)
EXIT_ERROR = 2     # bad input: unreadable file, bad flag


def error(message: str) -> int:
    """Print a one-line error to stderr and return the error exit status."""
    print(f"auv-sitl: error: {message}", file=sys.stderr)
    return EXIT_ERROR


def guarded(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Wrap a tool's `run` so bad files become one-line errors, never tracebacks."""

    def wrapper(args: argparse.Namespace) -> int:
        try:
            return run(args)
        except (LogReadError, LogWriteError) as e:
            return error(str(e))
        except BrokenPipeError:
            return EXIT_OK
        except KeyboardInterrupt:
            print("", file=sys.stderr)
            return 130

    wrapper.__name__ = run.__name__
    wrapper.__doc__ = run.__doc__
    return wrapper


def standalone_main(
    prog: str, add_parser: Callable[[argparse._SubParsersAction], argparse.ArgumentParser],
    argv: Sequence[str] | None,
) -> int:
    """Parse `argv` for one tool as if it were `auv-sitl <prog> ...` and run it."""
    parser = argparse.ArgumentParser(prog="auv-sitl")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = parser.parse_args([prog, *(sys.argv[1:] if argv is None else list(argv))])
    return int(args.func(args))
