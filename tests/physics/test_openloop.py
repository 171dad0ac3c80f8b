import csv
import math

import numpy as np
import pytest

from sitl import cli
from sitl.harness.openloop import CSV_COLUMNS

TABLE1 = "t,rpm,rudder_deg,elevator_deg\n0,0,0,0\n5,880,0,0\n15,880,5,0\n"


def test_openloop_command_writes_trajectory_figure_and_log(tmp_path, capsys):
    ev = tmp_path / "ev.csv"
    ev.write_text("# initial_depth_m = 30\n" + TABLE1)
    out = tmp_path / "out" / "traj.csv"
    assert cli.main(["openloop", str(ev), "--duration", "30", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for word in ("final position", "depth change", "heading change", "roll range", "mean speed"):
        assert word in printed
    rows = list(csv.reader(out.open()))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == 1 + 301
    last = dict(zip(rows[0], rows[-1]))
    assert float(last["t_s"]) == pytest.approx(30.0)
    yaw = np.degrees(np.unwrap(np.radians([float(r[rows[0].index("yaw_deg")]) for r in rows[1:]])))
    assert yaw[-1] > 30.0                     # +5° rudder turned it to starboard
    assert float(last["north_m"]) > 10.0      # and it moved forward
    assert float(rows[1][rows[0].index("depth_m")]) == pytest.approx(30.0)
    png = out.with_suffix(".png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert out.with_suffix(".mcap").stat().st_size > 1000


@pytest.mark.parametrize("args,expected", [
    (["--duration", "-5"], "--duration -5: must be > 0 s"),
    (["--vehicle", "nautilus"], "no such vehicle file"),
])
def test_openloop_bad_flags_are_one_line_errors(tmp_path, capsys, args, expected):
    ev = tmp_path / "ev.csv"
    ev.write_text(TABLE1)
    assert cli.main(["openloop", str(ev), "--out", str(tmp_path / "x.csv"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and expected in err


def test_openloop_bad_event_file_is_one_line_error(tmp_path, capsys):
    ev = tmp_path / "ev.csv"
    ev.write_text("t,rpm,rudder_deg,elevator_deg\n0,0,0,0\n3,880,x,0\n")
    assert cli.main(["openloop", str(ev), "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"auv-sitl openloop: error: {ev}:3: column 'rudder_deg': not a number: 'x'"


def test_openloop_unwritable_figure_is_one_line_error_and_the_log_is_closed(tmp_path, capsys):
    """The CSV and PNG are written by a child process (trajectory_files.write_in_background): its
    error reaches the user as the same one line, and the log the parent wrote is complete."""
    from sitl.log.reader import is_finished

    ev = tmp_path / "ev.csv"
    ev.write_text(TABLE1)
    out = tmp_path / "traj.csv"
    out.with_suffix(".png").mkdir()              # a directory where the figure should go
    assert cli.main(["openloop", str(ev), "--duration", "20", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"auv-sitl openloop: error: {out.with_suffix('.png')}: cannot write the figure")
    assert len(out.read_text().splitlines()) == 1 + 201           # the CSV came first and is whole
    assert is_finished(out.with_suffix(".mcap"))


def test_trajectory_files_are_the_same_from_the_child_and_in_process(tmp_path):
    from sitl.harness import trajectory_files as tf

    t = np.arange(50) * 0.1
    x = np.random.default_rng(3).normal(size=(50, 13))
    a = tf.TrajectoryArrays(t, x, np.degrees(x[:, 0:3]), x[:, 0:5])
    tf.write_files(a, tmp_path / "here.csv", None, "t")
    with tf.write_in_background(a, tmp_path / "child.csv", None, "t") as pending:
        pass
    assert pending.done()
    assert (tmp_path / "here.csv").read_bytes() == (tmp_path / "child.csv").read_bytes()
