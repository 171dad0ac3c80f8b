"""docker/Dockerfile's build-time warm-up (the kernel cache the image carries): each `auv-sitl`
command it runs is one this tree accepts — its flags parse and its mission is a shipped one — so
a renamed flag or mission fails here, not in someone's image build (no Docker engine here)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from sitl.cli import build_parser
from sitl.harness.missions import resolve_mission

DOCKERFILE = Path(__file__).resolve().parents[2] / "docker" / "Dockerfile"


def warm_up_commands() -> list[list[str]]:
    text = DOCKERFILE.read_text().replace("\\\n", " ")
    return [shlex.split(m) for m in re.findall(r"&& auv-sitl ([^>&]+)", text)]


def test_the_images_warm_up_commands_parse_and_fly_shipped_missions():
    commands = warm_up_commands()
    assert sorted(c[0] for c in commands) == ["openloop", "run"]   # the simulator's kernels; the trajectory kernel
    assert "ENV NUMBA_CACHE_DIR=" in DOCKERFILE.read_text()          # where the warmed cache lives, for every user
    for argv in commands:
        args = build_parser(argv[0]).parse_args(argv)
        mission = args.mission if argv[0] == "run" else args.file
        assert resolve_mission(mission).is_file(), argv
