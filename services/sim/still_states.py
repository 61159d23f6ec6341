"""Which state messages a state tick sends while the loop runs fast.

Unpaced, the loop runs tens of times real time while the base drives or the arm moves, and every
state message at 25 Hz of sim time becomes hundreds a wall second, for every subscriber and the
recorder to decode, most of them saying again what the last one said (a still arm's joints while
the base drives, a still base's pose while the arm moves). Such a repeat goes out only every
`period_s` of sim time then. While idle or paced, or when what moves changes, every message goes:
a reader looking for the state at an image's time (perception) finds one as before.
"""

from __future__ import annotations


class StillStates:
    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._sent: dict[str, tuple[object, float]] = {}  # what each said last, and when

    def send(self, name: str, content: object, sim_time: float, thin: bool) -> bool:
        """Whether the `name` message with `content` goes out now (and if so, note it)."""
        last = self._sent.get(name)
        if (thin and last is not None and last[0] == content
                and sim_time - last[1] < self.period_s - 1e-9):
            return False
        self._sent[name] = (content, sim_time)
        return True
