"""The robot's contacts during a mission as events, from the simulator's evaluation channel
(`sim/evaluation/contacts`, read by the judge alone).

The simulator publishes every contact point of the robot with each state while there is any
(25 a simulated second). An event is a contiguous run of contact between one robot link and one
body: it begins with the first message that has the pair and lasts while each next message
does; it ends at a message without the pair, or where the pair's messages are more than
MAX_GAP_S of sim time apart (no message at all while nothing touches, or a restarted simulator
whose clock went back). Each event keeps its first and last sim time, the link, the body, what
the body is (`kind`: wood, post, crate, fruit, foliage, edge) and its deepest penetration.
"""

from __future__ import annotations

import threading
from dataclasses import asdict, dataclass

from fabric.node import Node
from schemas.sim import Contacts

MAX_GAP_S = 0.1  # 2.5 of the simulator's state periods (25 Hz): one late message is no gap
# what stops a robot: a contact with one is a collision (fruit and leaves yield; the map's edge
# is the bumper refusing a step, not a body met)
NOT_COLLISIONS = frozenset({"fruit", "foliage", "edge"})


@dataclass
class ContactEvent:
    link: str
    body: str
    kind: str
    first_s: float
    last_s: float
    max_depth_m: float

    @property
    def collision(self) -> bool:
        return self.kind not in NOT_COLLISIONS

    def as_dict(self) -> dict:
        return asdict(self) | {"max_depth_m": round(self.max_depth_m, 4)}


class ContactEvents:
    """Events from Contacts messages given in the order of their sim time; thread-safe (a
    subscriber's callback adds, the judge reads)."""

    def __init__(self, max_gap_s: float = MAX_GAP_S) -> None:
        self.max_gap_s = max_gap_s
        self._events: list[ContactEvent] = []
        self._open: dict[tuple[str, str], ContactEvent] = {}
        self._lock = threading.Lock()

    def add(self, message: Contacts) -> None:
        touching: dict[tuple[str, str], tuple[str, float]] = {}
        for c in message.contacts:
            pair = (c.body_a, c.body_b)
            depth = max(c.penetration_m, touching.get(pair, ("", 0.0))[1])
            touching[pair] = (c.kind, depth)
        with self._lock:
            self._open = {pair: self._continued(pair, kind, depth, message.sim_time)
                          for pair, (kind, depth) in touching.items()}

    def _continued(self, pair: tuple[str, str], kind: str, depth: float,
                   t: float) -> ContactEvent:
        event = self._open.get(pair)
        if event is None or not 0.0 <= t - event.last_s <= self.max_gap_s:
            event = ContactEvent(pair[0], pair[1], kind, t, t, depth)
            self._events.append(event)
        event.last_s, event.max_depth_m = t, max(event.max_depth_m, depth)
        return event

    def events(self) -> list[ContactEvent]:
        with self._lock:
            return list(self._events)


def watch_contacts(node: Node) -> ContactEvents:
    """The events of every contact the simulator reports on `node`'s session from now on."""
    events = ContactEvents()
    node.subscribe(node.keys.contacts_truth, Contacts, events.add)
    return events


def contact_figures(events: list[ContactEvent]) -> dict:
    """`collisions`: events with wood, posts and crates (any obstacle); `foliage_contacts`:
    events with leaves; `fruit_contacts`: with fruits on the trees (the held one is not
    touched, the one the jaws close on neither); `contacts`: every event."""
    return {"collisions": sum(e.collision for e in events),
            "foliage_contacts": sum(e.kind == "foliage" for e in events),
            "fruit_contacts": sum(e.kind == "fruit" for e in events),
            "contacts": [e.as_dict() for e in events]}
