"""Service logs are rotated by size: copied to .1 (older copies shifted), truncated in place."""

from __future__ import annotations

import subprocess
import sys
import time

from deploy.logs import open_log, rotate_log


def test_a_small_log_is_left_alone(tmp_path) -> None:
    log = tmp_path / "a.log"
    log.write_text("x" * 100)
    assert not rotate_log(log, max_bytes=100)
    assert not rotate_log(tmp_path / "missing.log", max_bytes=1)
    assert [p.name for p in tmp_path.iterdir()] == ["a.log"]


def test_rotation_keeps_a_fixed_number_of_copies(tmp_path) -> None:
    log = tmp_path / "a.log"
    for generation in range(5):
        log.write_text(f"generation {generation}\n" * 20)
        assert rotate_log(log, max_bytes=100, backups=3)
        assert log.stat().st_size == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["a.log", "a.log.1", "a.log.2", "a.log.3"]
    assert (tmp_path / "a.log.1").read_text().startswith("generation 4")
    assert (tmp_path / "a.log.3").read_text().startswith("generation 2")


def test_a_process_writing_to_its_log_goes_on_at_the_start_after_rotation(tmp_path) -> None:
    """The writer keeps its descriptor: O_APPEND puts its next line at the new end, so the file
    really shrinks (no hole of NULs where the old offset was)."""
    log = tmp_path / "service.log"
    writer = "import time\nfor i in range(400):\n    print('line', i, 'x' * 200, flush=True)\n" \
             "    time.sleep(0.005)\n"
    with open_log(log, fresh=True) as stream:
        process = subprocess.Popen([sys.executable, "-c", writer], stdout=stream)
    rotations = 0
    while process.poll() is None:
        rotations += rotate_log(log, max_bytes=8_000, backups=2)
        time.sleep(0.05)
    rotations += rotate_log(log, max_bytes=8_000, backups=2)
    assert process.returncode == 0 and rotations >= 3
    assert log.stat().st_size <= 8_000
    for path in (log, tmp_path / "service.log.1", tmp_path / "service.log.2"):
        assert "\0" not in path.read_text()
    assert "line" in (tmp_path / "service.log.2").read_text()
    assert not (tmp_path / "service.log.3").exists()


def test_a_fresh_log_starts_empty_and_an_old_one_is_appended_to(tmp_path) -> None:
    log = tmp_path / "a.log"
    log.write_text("before\n")
    with open_log(log, fresh=False) as stream:
        stream.write("after\n")
    assert log.read_text() == "before\nafter\n"
    with open_log(log, fresh=True) as stream:
        stream.write("new\n")
    assert log.read_text() == "new\n"
