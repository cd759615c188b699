"""`vlmnav-app console-perf --width W --height H`: the camera size reaches the console that is
measured (the paper's 1920x1080 can be timed), and half a size is a one-line error."""

import pytest

from vlmnav_app.testing.browser import chromium_path

from tests.conftest import run_cli


def test_width_without_height_is_a_one_line_error():
    result = run_cli("console-perf", "--width", "1920")
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "--width and --height" in lines[0], result.stderr


@pytest.mark.browser
@pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
def test_the_measured_console_renders_at_the_given_size():
    result = run_cli("console-perf", "--steps", "2", "--width", "320", "--height", "180", timeout=300)
    assert result.returncode == 0, result.stderr
    assert "camera 320x180" in result.stdout, result.stdout
    assert "click -> images in parts" in result.stdout and "browser decode + paint" in result.stdout


def test_the_parts_of_click_to_images_add_up_to_it():
    from vlmnav_app.bench.console_perf import PARTS, _parts

    marks = {"job_start": 100.010, "view": 100.060, "action_end": 100.055, "panels_drawn": 100.090, "panels_sent": 100.091}
    parts = _parts([100_000.0, 100_120.0, 100_150.0], marks)  # click, new src, painted (ms)
    assert list(parts) == list(PARTS)
    assert sum(parts.values()) == pytest.approx(150.0)
    assert parts["server step"] == pytest.approx(45.0) and parts["browser decode + paint"] == pytest.approx(30.0)
