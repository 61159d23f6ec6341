"""A minimal real service: announces itself, then publishes a counter until shutdown.

Several heartbeats can run in one fleet: each announces under its `name` (the fleet's name for it).
`crash_after_s` makes it die abruptly (no clean close, as a segfault would) to exercise restarts;
`announce_delay_s` makes it slow to become ready, to exercise start timeouts; `chatter` makes it
log a long line on every beat, to exercise log rotation.
"""

from __future__ import annotations

import logging
import os
import time

from pydantic import Field

from fabric.node import Node
from fabric.service import run_service
from schemas.base import Message, Strict

log = logging.getLogger(__name__)

CRASH_EXIT_CODE = 3


class HeartbeatConfig(Strict):
    name: str = "heartbeat"
    rate_hz: float = Field(default=10.0, gt=0)
    crash_after_s: float | None = Field(default=None, ge=0)
    announce_delay_s: float = Field(default=0.0, ge=0)
    chatter: int = Field(default=0, ge=0, description="log a line this long on every beat")


class Beat(Message):
    """Test-only message: not part of the fabric's contract, so it lives here, not in schemas/."""

    count: int = Field(ge=0)
    uptime_s: float = Field(ge=0)


class HeartbeatService:
    def __init__(self, node: Node, config: HeartbeatConfig) -> None:
        self._node, self._config = node, config
        self._key = node.keys.of(config.name, "heartbeat")

    def run(self) -> None:
        node, config = self._node, self._config
        if node.shutdown.wait(config.announce_delay_s):
            return
        # Alive under the fleet's name for it, not node.announce(): one fleet runs several.
        token = node.transport.declare_token(node.keys.alive(config.name))
        started = time.monotonic()
        log.info("%s alive (pid %d)", config.name, os.getpid())
        try:
            self._beat(started)
        finally:
            token.close()

    def _beat(self, started: float) -> None:
        count = 0
        while not self._node.shutdown.wait(1.0 / self._config.rate_hz):
            uptime = time.monotonic() - started
            if self._config.crash_after_s is not None and uptime >= self._config.crash_after_s:
                log.error("crashing on purpose after %.2f s", uptime)
                os._exit(CRASH_EXIT_CODE)
            self._node.publish(self._key, Beat, count=count, uptime_s=uptime)
            if self._config.chatter:
                log.info("beat %d %s", count, "x" * self._config.chatter)
            count += 1


if __name__ == "__main__":
    raise SystemExit(run_service("heartbeat", HeartbeatConfig, HeartbeatService))
