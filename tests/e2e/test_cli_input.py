"""Bad input to `orchard up` as a user types it: exit status 2, the argument named, and nothing
started (no router, no service, no log, no world, no recording) - issue 10 item 10."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import orchard

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize(("arguments", "named"), [
    (["--endpoint", "garbage"], "--endpoint"),
    (["--endpoint", "tcp/127.0.0.1:0"], "--endpoint"),
    (["--record", "/proc/orchard-no-such-dir/run.mcap"], "--record"),
])
def test_up_with_bad_input_exits_2_and_starts_nothing(tmp_path, arguments, named) -> None:
    run = orchard("up", *arguments, cwd=tmp_path, timeout=60)
    assert run.returncode == 2, run.stderr
    assert f"argument {named}" in run.stderr and "Traceback" not in run.stderr
    assert list(tmp_path.iterdir()) == []  # no run/logs, no run/worlds, no recordings/


def test_up_with_a_binary_world_exits_2_and_starts_nothing(tmp_path) -> None:
    world = tmp_path / "w.json"
    world.write_bytes(bytes(range(256)))
    run = orchard("up", "--world", str(world), cwd=tmp_path, timeout=60)
    assert run.returncode == 2, run.stderr
    assert "not a UTF-8 text file" in " ".join(run.stderr.split())
    assert "Traceback" not in run.stderr
    assert list(tmp_path.iterdir()) == [world]
