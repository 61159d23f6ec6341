"""The localiser beside a simulator in a test that is about something else: started at the
world's robot start with no initial error, so the base's estimate begins at the truth."""

from __future__ import annotations

import threading
from pathlib import Path

from fabric.node import Node
from services.localise.config import LocaliseConfig
from services.localise.node import LocaliseService


def localiser_at_start(node: Node, world: Path) -> LocaliseService:
    """Built and run on a daemon thread until `node.shutdown` is set."""
    service = LocaliseService(node, LocaliseConfig(world=str(world), initial_error_m=0.0,
                                                   initial_error_rad=0.0))
    threading.Thread(target=service.run, name="localise-run", daemon=True).start()
    return service
