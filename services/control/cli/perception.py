"""`orchard perception dataset|train|eval`: the fruit detector's data, training and scores.

Offline, with no fleet: `dataset` renders labelled views of generated worlds in this process
(perception_data.py), `train` trains the detector on them (services/perception/detector), and
`eval` scores the shipped detector and the 3D localisation against the simulator's truth
(perception_eval.py). The seeds the shipped model trained on are in its metadata; evaluate on
others.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from rich.console import Console

from services.control.cli import argtypes
from services.control.cli.display import emit
from services.control.cli.errors import InputError

TRAIN_SEEDS = "1000-1039"
VAL_SEEDS = "2000-2007"


def add_parsers(subparsers) -> None:
    perception = subparsers.add_parser("perception", help="the fruit detector: dataset, "
                                       "training, evaluation (offline: no fleet)")
    which = perception.add_subparsers(dest="what", required=True)
    dataset = which.add_parser("dataset", help="render labelled views of generated worlds "
                               "(YOLO layout)")
    dataset.add_argument("--out", type=Path, required=True, help="a new or empty directory")
    dataset.add_argument("--train-seeds", type=argtypes.seeds, default=TRAIN_SEEDS,
                         help=f"world seeds for training (default {TRAIN_SEEDS})")
    dataset.add_argument("--val-seeds", type=argtypes.seeds, default=VAL_SEEDS,
                         help=f"world seeds for validation (default {VAL_SEEDS})")
    dataset.add_argument("--views", type=argtypes.positive_int, default=40,
                         help="views per world (default 40)")
    dataset.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    dataset.set_defaults(handler=_dataset)


def _dataset(args: argparse.Namespace, console: Console) -> int:
    from services.control.cli.perception_data import write_dataset  # PyBullet: only here

    if args.out.exists() and (not args.out.is_dir() or any(args.out.iterdir())):
        raise InputError(f"--out {args.out}: exists and is not an empty directory")
    if set(args.train_seeds) & set(args.val_seeds):
        raise InputError("--train-seeds and --val-seeds share seeds: validation would score "
                         "worlds the detector trained on")
    started = time.monotonic()
    staging = args.out.with_name(args.out.name + ".partial")
    shutil.rmtree(staging, ignore_errors=True)
    with console.status("rendering views"):
        summary = write_dataset(staging, args.train_seeds, args.val_seeds, args.views)
    if args.out.exists():
        _move_into(staging, args.out)
    else:
        staging.replace(args.out)
    summary.update(out=str(args.out), wall_seconds=round(time.monotonic() - started, 1))
    emit(args, console, summary,
         f"{summary['train']['images']} training and {summary['val']['images']} validation "
         f"images ({summary['train']['boxes'] + summary['val']['boxes']} fruit boxes) in "
         f"{args.out}, {summary['wall_seconds']:.0f} s")
    return 0


def _move_into(staging: Path, out: Path) -> None:
    for item in staging.iterdir():
        item.replace(out / item.name)
    staging.rmdir()
