"""Speed figures of the fabric, each against a baseline measured in the same run.

  typed pub/sub: Node.publish (header + pydantic JSON) -> Node.subscribe (validate), vs raw Zenoh
  typed query:   Node.request -> Node.serve round trip, vs a raw Zenoh get/reply round trip

Prints a table and, with --json, a JSON line. Numbers are for this machine and this moment:
compare the ratio, not the absolute figures, between machines.
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time

from fabric.config import ROUTER_CONFIG, free_endpoint, zenoh_config
from fabric.node import Node
from fabric.transport import Reply, ZenohTransport
from schemas.geometry import Pose2D, Twist2D
from schemas.sim import BaseState, CameraRequest


def pubsub_rate(sender: Node, receiver: Node, count: int, typed: bool) -> float:
    key = sender.keys.base_state
    done, got = threading.Event(), [0]

    def count_one(*_: object) -> None:
        got[0] += 1
        if got[0] == count:
            done.set()

    if typed:
        handle = receiver.subscribe(key, BaseState, count_one)
    else:
        handle = receiver.transport.subscribe(key, count_one)
    time.sleep(0.3)  # let the route form before timing
    payload = b'{"raw": true}' * 20
    start = time.perf_counter()
    for _ in range(count):
        if typed:
            sender.publish(key, BaseState, sim_time=1.0, pose=Pose2D(x=1, y=2, yaw=0.3),
                           velocity=Twist2D(linear=0.5, angular=0.1))
        else:
            sender.transport.publish(key, payload)
    done.wait(30)
    elapsed = time.perf_counter() - start
    handle.close()
    return got[0] / elapsed


def query_latency_ms(server: Node, client: Node, count: int, typed: bool) -> float:
    key = server.keys.camera_capture
    if typed:
        handle = server.serve(key, CameraRequest, lambda req: req)
    else:
        handle = server.transport.serve(key, lambda k, p: Reply(k, p, ok=True))
    time.sleep(0.3)
    samples = []
    for _ in range(count):
        start = time.perf_counter()
        if typed:
            client.request(key, CameraRequest(), CameraRequest, timeout=2)
        else:
            client.transport.query(key, b'{"include_depth": true}', timeout=2)
        samples.append((time.perf_counter() - start) * 1000)
    handle.close()
    return statistics.median(samples)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=20000)
    parser.add_argument("--queries", type=int, default=300)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    endpoint = free_endpoint()
    router = ZenohTransport(zenoh_config(ROUTER_CONFIG, listen=[endpoint]))
    transports = [ZenohTransport(zenoh_config(connect=[endpoint])) for _ in range(2)]
    a, b = (Node(n, "bench", t) for n, t in zip(("a", "b"), transports, strict=True))
    try:
        figures = {
            "pubsub_raw_msgs_per_s": pubsub_rate(a, b, args.messages, typed=False),
            "pubsub_typed_msgs_per_s": pubsub_rate(a, b, args.messages, typed=True),
            "query_raw_median_ms": query_latency_ms(a, b, args.queries, typed=False),
            "query_typed_median_ms": query_latency_ms(a, b, args.queries, typed=True),
        }
    finally:
        for node, transport in zip((a, b), transports, strict=True):
            node.close()
            transport.close()
        router.close()
    figures["pubsub_typed_over_raw"] = figures["pubsub_typed_msgs_per_s"] / \
        figures["pubsub_raw_msgs_per_s"]
    figures["query_typed_over_raw"] = figures["query_typed_median_ms"] / \
        figures["query_raw_median_ms"]
    for name, value in figures.items():
        print(f"{name:28s} {value:12.3f}")
    if args.json:
        print(json.dumps({k: round(v, 4) for k, v in figures.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
