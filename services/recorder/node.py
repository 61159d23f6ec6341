"""The recorder on the fabric: every sample under the key expression into one MCAP file."""

from __future__ import annotations

import logging

from fabric.node import Node
from schemas.mission import RecordingStarted
from services.recorder.config import RecorderConfig
from services.recorder.files import log_counts, open_recording
from services.recorder.recorder import Recorder

log = logging.getLogger(__name__)


class RecorderService:
    """Owns the recording's file from construction to the end of `run`, which finishes it."""

    def __init__(self, node: Node, config: RecorderConfig) -> None:
        self._node, self._config = node, config
        writer, self._path = open_recording(config)
        try:
            self._recorder = Recorder(writer, config.flush_interval_s, config.queue_capacity,
                                      config.queue_capacity_bytes)
            # Raw bytes, not node.subscribe: the recorder keeps what was sent, valid or not.
            self._subscription = node.transport.subscribe(config.key, self._recorder.offer)
        except BaseException:
            writer.close()  # a service that failed to build is never run, so never closed
            raise

    def run(self) -> None:
        try:
            self._record()
        finally:
            self._recorder.writer.close()
            log_counts(self._path, self._recorder)

    def _record(self) -> None:
        try:
            self._node.announce()
            log.info("recording %s to %s", self._config.key, self._path)
            self._node.publish(self._node.keys.recording, RecordingStarted,
                               path=str(self._path.resolve()))
            self._recorder.run(self._node.shutdown)
        finally:
            self._subscription.close()
            self._recorder.drain()
