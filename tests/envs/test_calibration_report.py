"""The calibration verdict: a move stopped by a joint limit is the range, not the tracking."""

from __future__ import annotations

from xembody.envs.calibration import CalibrationReport, CalibrationRow


def _report(*rows: CalibrationRow) -> CalibrationReport:
    return CalibrationReport("arm", rows, 0.0, 0.0, 100, 10.0, 1.0)


def test_a_move_measured_the_other_way_passes_on_its_error() -> None:
    row = CalibrationRow("arm", "pitch", -28.65, -28.5, -23.0, 0.1, 0.1, ("+pitch: j4 upper",))
    assert not row.stopped and _report(row).passed
    off = CalibrationRow("arm", "pitch", -28.65, -20.0, -15.0, 0.1, 0.1, ("+pitch: j4 upper",))
    assert _report(off).failures == ["pitch: error -30.2% > 10%"]


def test_axes_stopped_both_ways_fail_once_per_limit() -> None:
    stop = ("+{a}: j6 upper", "-{a}: j6 upper")
    rows = [
        CalibrationRow("arm", a, 0.1, 0.01, 0.01, 1.0, 5.0, tuple(s.format(a=a) for s in stop))
        for a in ("x", "y")
    ]
    free = CalibrationRow("arm", "z", 0.1, 0.1, 0.1, 0.0, 0.0)
    report = _report(*rows, free)
    assert rows[0].stopped and not report.passed
    # no error or drift lines for a stopped move: it measured nothing
    assert report.failures == ["x, y: both directions stopped at the j6 upper limit"]
