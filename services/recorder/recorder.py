"""The recorder's loop: Zenoh threads enqueue samples, one writer thread drains them into MCAP."""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable

from services.recorder.writer import RecordingWriter

log = logging.getLogger(__name__)

Sample = tuple[str, bytes, int]
# How long the writer waits for a sample before it looks at the stop event and the flush clock,
# and how many it writes in a row before it looks again (so a flood still gets flushed).
_POLL_S = 0.1
_BATCH = 1000


class Recorder:
    def __init__(self, writer: RecordingWriter, flush_interval_s: float = 1.0,
                 capacity: int = 10_000, capacity_bytes: int = 256 * 1024 * 1024,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.writer = writer
        self.dropped = 0
        self._flush_interval_s = flush_interval_s
        self._clock = clock
        self._inbox: queue.Queue[Sample] = queue.Queue(capacity)
        # Bounded in bytes too: a backlog of camera frames must not eat the machine's memory.
        self._capacity_bytes = capacity_bytes
        self._queued_bytes = 0
        self._lock = threading.Lock()

    def offer(self, key: str, payload: bytes) -> None:
        """Called on Zenoh's threads: stamp the arrival and enqueue, never block, never write."""
        with self._lock:
            fits = self._queued_bytes + len(payload) <= self._capacity_bytes
            if fits:
                try:
                    self._inbox.put_nowait((key, payload, time.time_ns()))
                    self._queued_bytes += len(payload)
                except queue.Full:
                    fits = False
            if not fits:
                self.dropped += 1
            dropped = self.dropped
        if not fits and (dropped == 1 or dropped % 1000 == 0):
            log.warning("writer falling behind: %d samples dropped so far", dropped)

    def _write(self, sample: Sample) -> None:
        with self._lock:
            self._queued_bytes -= len(sample[1])
        self.writer.write(*sample)

    def run(self, stop: threading.Event) -> None:
        """Write samples as they come until `stop` is set, closing a chunk every interval."""
        next_flush = self._clock() + self._flush_interval_s
        while not stop.is_set():
            try:
                sample = self._inbox.get(timeout=_POLL_S)
            except queue.Empty:
                pass
            else:
                self._write(sample)
                self.drain(limit=_BATCH)
            if self._clock() >= next_flush:
                self.writer.flush()
                next_flush = self._clock() + self._flush_interval_s

    def drain(self, limit: int | None = None) -> int:
        """Write the samples queued now (at most `limit`), without waiting; the number written."""
        written = 0
        while limit is None or written < limit:
            try:
                sample = self._inbox.get_nowait()
            except queue.Empty:
                break
            self._write(sample)
            written += 1
        return written
