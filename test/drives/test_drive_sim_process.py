"""``DriveSimProcess``: drive_sim as a child process (the soak and benchmarks use it)."""

from __future__ import annotations

from feeddrive_ros.drives.drive_sim import READY, DriveSimProcess


def test_ready_line_then_a_clean_stop_with_its_last_lines():
    drive = DriveSimProcess('--interface', 'virtual', '--channel', 'drive_sim_process_test')
    try:
        assert drive.wait_ready(60), drive.lines
        assert sum(READY in ln for ln in drive.lines) == 1
    finally:
        code = drive.stop()
    assert code == 0, drive.lines
    assert drive.lines[-1] == '[drive_sim] answered 0 SYNCs'


def test_a_process_that_ends_without_the_ready_line_is_not_ready():
    drive = DriveSimProcess('--interface', 'virtual', '--axes', 'x,q')   # q: no such file
    assert not drive.wait_ready(60)
    assert drive.stop() == 2, drive.lines
    assert any('invalid configuration' in ln for ln in drive.lines), drive.lines
