"""`orchard calibrate camera|hand-eye`: calibrate the wrist camera against the simulator alone
(offline: no fleet). What each runs is in cli/calibration_run.py, imported only when asked for:
its procedure and scoring (OpenCV, SciPy) cost every other command 0.6 s of start.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path


def add_parsers(subparsers) -> None:
    calibrate = subparsers.add_parser("calibrate", help="calibrate the wrist camera in the "
                                      "simulator (offline: no fleet)")
    which = calibrate.add_subparsers(dest="what", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    common.add_argument("--seed", type=int, default=0, help="the simulator's seed (its camera)")
    camera = which.add_parser("camera", parents=[common],
                              help="intrinsics by Zhang's method; writes a ROS camera_info YAML")
    camera.add_argument("--views", type=_at_least(15), default=None,
                        help="board poses (>= 15; default: the procedure's)")
    camera.add_argument("--out", type=Path, default=Path("camera_info.yaml"))
    camera.set_defaults(handler=_run("camera"))
    hand_eye = which.add_parser("hand-eye", parents=[common],
                                help="camera-in-tcp from a fixed board and arm poses")
    hand_eye.add_argument("--method", choices=("tsai", "daniilidis"), default=None,
                          help="report one method (default: both)")
    hand_eye.add_argument("--views", type=_at_least(10), default=12, help="arm poses (>= 10)")
    hand_eye.add_argument("--camera-info", type=Path, default=None,
                          help="intrinsics to PnP with, as `calibrate camera` wrote them for "
                               "this --seed (default: calibrate them first, as it does)")
    hand_eye.add_argument("--camera-views", type=_at_least(15), default=None,
                          help="board poses for those intrinsics, without --camera-info "
                               "(default: the procedure's)")
    hand_eye.add_argument("--out", type=Path, default=Path("hand_eye.json"),
                          help="the camera-in-tcp JSON perception reads (services/perception/"
                               "mount_file.py); the scores go to the report, not the file")
    hand_eye.set_defaults(handler=_run("hand_eye"))


def _at_least(minimum: int):
    def parse(text: str) -> int:
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"at least {minimum}, got {value}")
        return value
    return parse


def _run(name: str):
    def handler(args: argparse.Namespace, console) -> int:
        return getattr(importlib.import_module("cli.calibration_run"), name)(args, console)
    return handler
