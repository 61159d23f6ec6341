"""What the integration tests share: raw requests no model would produce, and route waits."""

from __future__ import annotations

from fabric.node import Node


class RawRequest:
    """A request whose JSON is given verbatim, to send what no model would produce."""

    def __init__(self, text: str) -> None:
        self.text = text

    def model_dump_json(self) -> str:
        return self.text


def wait_for_queryable(node: Node, key: str, attempts: int = 50) -> None:
    """Until a query on `key` gets any reply: a new session needs a moment to find a route."""
    for _ in range(attempts):
        if node.transport.query(key, b"", timeout=0.2):
            return
    raise AssertionError(f"no queryable on {key}")
