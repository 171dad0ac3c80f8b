"""The installed auv-sitl version, for `--version` on both console scripts."""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

DISTRIBUTION = "auv-sitl"


def package_version() -> str:
    """The version of the installed distribution (pyproject's), or "unknown" when run from a
    tree that is not installed."""
    from importlib import metadata   # ≈ 30 ms with the look-up: only when asked

    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "unknown"


class VersionAction(argparse.Action):
    """``--version``: prints "PROG VERSION" on stdout and exits 0, as argparse's ``version``
    action does, but looks the version up only when the flag is given (not for every run)."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help=kwargs.get("help", "show program's version number and exit"))

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> NoReturn:
        print(f"{parser.prog} {package_version()}", file=sys.stdout)
        parser.exit()
