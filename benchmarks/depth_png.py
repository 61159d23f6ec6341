"""Cost of the depth image on its way from the simulator to perception: encode (the capture
waits for it) and decode, and its size, with the encoder's settings (schemas/images.py) and
those before (libpng's filter search, Huffman coding alone), over the default orchard's views.

Every image is checked to decode to the millimetres it was made from. Compare the columns of
one run, not runs: the machine is shared.

    python benchmarks/depth_png.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import base64
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cli.world import DEFAULT_WORLD_SEED
from schemas.geometry import Pose2D
from schemas.images import decode_depth_png, encode_depth_png
from services.harvest.config import HarvestConfig
from services.sim.config import SimConfig
from services.sim.simulator import Simulator
from services.sim.worldgen import generate_world

BEFORE = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY,
          cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]


def encode_before(depth_m: np.ndarray) -> str:
    millimetres = np.clip(np.round(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    return base64.b64encode(cv2.imencode(".png", millimetres, BEFORE)[1].tobytes()).decode()


def depth_views(trees: int) -> list[np.ndarray]:
    world = generate_world(DEFAULT_WORLD_SEED)
    sim = Simulator(world, SimConfig(world=world.name, state_file=None))
    views = []
    for tree in world.trees[:trees]:
        stop = tree.nominal_stop
        for joints in HarvestConfig(world=world.name).look_joints:
            sim.robot.set_base(Pose2D(x=stop.x, y=stop.y, yaw=stop.yaw))
            sim.robot.set_arm(np.array(joints))
            views.append(sim.capture()[0].depth_m)
    sim.close()
    return views


def mean_ms(run, repeats: int) -> float:
    started = time.perf_counter()
    for _ in range(repeats):
        run()
    return 1e3 * (time.perf_counter() - started) / repeats


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--trees", type=int, default=2, help="trees whose nine views are used")
    args = parser.parse_args()
    views = depth_views(args.trees)
    print(f"{len(views)} depth images of the default orchard, {args.repeats} times each")
    print(f"{'encoder':8s} {'encode ms':>10s} {'decode ms':>10s} {'kB':>6s}")
    wrong = 0
    for name, encode in (("before", encode_before), ("now", encode_depth_png)):
        encode_s = decode_s = size = 0.0
        for depth in views:
            text = encode(depth)
            expected = np.clip(np.round(depth * 1000.0), 0, 65535) / 1000.0
            wrong += not np.array_equal(decode_depth_png(text), expected)
            encode_s += mean_ms(lambda d=depth, e=encode: e(d), args.repeats)
            decode_s += mean_ms(lambda t=text: decode_depth_png(t), args.repeats)
            size += len(text) / 1e3
        n = len(views)
        print(f"{name:8s} {encode_s / n:10.1f} {decode_s / n:10.1f} {size / n:6.0f}")
    print(f"images that decode wrong: {wrong}")
    return 1 if wrong else 0


if __name__ == "__main__":
    raise SystemExit(main())
