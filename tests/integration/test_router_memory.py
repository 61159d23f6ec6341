"""Client sessions that send big queries leave no memory behind in the router (shared memory
off in deploy/zenoh: with it on, each such session mapped another pool, +6 MB per session)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from fabric.config import free_endpoint, zenoh_config
from fabric.transport import Reply, ZenohTransport

pytestmark = pytest.mark.integration

SESSIONS = 10
REPO = Path(__file__).resolve().parents[2]
ROUTER = """
import sys, threading
from fabric.config import ROUTER_CONFIG, zenoh_config
from fabric.transport import Reply, ZenohTransport
router = ZenohTransport(zenoh_config(ROUTER_CONFIG, listen=[sys.argv[1]]))
served = router.serve("bench/q", lambda key, payload: Reply(key, b"ok", ok=True))
print("ready", flush=True)
sys.stdin.read()
"""


def resident_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmRSS for {pid}")


def test_client_sessions_with_10_kb_queries_leave_the_routers_memory_flat() -> None:
    endpoint = free_endpoint()
    router = subprocess.Popen([sys.executable, "-c", ROUTER, endpoint], cwd=REPO, text=True,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert router.stdout.readline().strip() == "ready"
        _sessions(endpoint, 1)  # the first session's one-off allocations
        time.sleep(0.5)
        before = resident_mb(router.pid)
        _sessions(endpoint, SESSIONS)
        time.sleep(0.5)
        grown = resident_mb(router.pid) - before
    finally:
        router.communicate("", timeout=10)
    assert grown < 8.0, f"the router grew {grown:.1f} MB over {SESSIONS} sessions"


def _sessions(endpoint: str, count: int) -> None:
    for _ in range(count):
        client = ZenohTransport(zenoh_config(connect=[endpoint]))
        try:
            replies: list[Reply] = []
            for _ in range(10):
                replies = client.query("bench/q", b"x" * 10_000, timeout=2.0)
            assert replies and replies[0].ok
        finally:
            client.close()
