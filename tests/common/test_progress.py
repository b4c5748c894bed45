"""The progress line: rate and ETA, ten lines in a log, nothing when quiet."""

import io

from graspbo_common.progress import ProgressMeter, duration


def test_a_log_gets_a_first_line_and_one_per_tenth_with_rate_and_eta() -> None:
    out = io.StringIO()
    meter = ProgressMeter(200, "scan", unit="grasps", stream=out)
    for done in range(1, 201):
        meter.update(done)
    lines = out.getvalue().splitlines()
    assert len(lines) == 11  # the first, then one per tenth
    assert lines[1].startswith("scan: 20/200 grasps  ") and "grasps/s  ETA " in lines[1]
    assert lines[-1].startswith("scan: 200/200 grasps") and lines[-1].endswith("ETA 0 s")


def test_quiet_prints_nothing() -> None:
    out = io.StringIO()
    meter = ProgressMeter(5, "run", quiet=True, stream=out)
    for done in range(6):
        meter.update(done)
    meter.close()
    assert out.getvalue() == ""


def test_durations_read_as_a_person_says_them() -> None:
    assert [duration(s) for s in (4.4, 65, 3725)] == ["4 s", "1 min 05 s", "1 h 02 min"]
