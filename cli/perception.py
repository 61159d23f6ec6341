"""`orchard perception dataset|train|eval`: the fruit detector's data, training and scores.

Offline, with no fleet: `dataset` renders labelled views of generated worlds in this process
(evaluation/labelled_views.py), `train` trains the detector on them (evaluation/detector), and
`eval` scores the shipped detector and the 3D localisation against the simulator's truth
(evaluation/perception_eval.py). The seeds the shipped model trained on are in its metadata;
evaluate on others.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from rich.console import Console

from cli import argtypes
from cli.display import emit, visible_table
from cli.errors import InputError
from cli.world import DEFAULT_WORLD_SEED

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

    train = which.add_parser("train", help="train the detector from scratch on a dataset; "
                             "writes best.pt, the ONNX model and its metadata")
    train.add_argument("--data", type=_dataset_dir, required=True,
                       help="a directory `orchard perception dataset` wrote")
    train.add_argument("--out", type=Path, required=True, help="where the model goes")
    train.add_argument("--epochs", type=argtypes.positive_int, default=None)
    train.add_argument("--batch", type=argtypes.positive_int, default=None)
    train.add_argument("--seed", type=argtypes.seed, default=0)
    train.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    train.set_defaults(handler=_train)

    evaluate = which.add_parser("eval", help="score the detector and the 3D localisation "
                                "against the simulator's truth")
    source = evaluate.add_mutually_exclusive_group()
    source.add_argument("--world", type=argtypes.existing_file, default=None,
                        help="a world file (default: generated)")
    source.add_argument("--seed", type=argtypes.seed, default=DEFAULT_WORLD_SEED,
                        help=f"generate the world of this seed (default {DEFAULT_WORLD_SEED})")
    evaluate.add_argument("--views", type=argtypes.positive_int, default=40)
    evaluate.add_argument("--model", type=argtypes.existing_file, default=None,
                          help="an ONNX detector (default: the shipped one)")
    evaluate.add_argument("--camera-info", type=argtypes.existing_file, default=None,
                          help="intrinsics (default: the fleet's calibration)")
    evaluate.add_argument("--hand-eye", type=argtypes.existing_file, default=None,
                          help="camera on the tcp, JSON (default: the fleet's calibration)")
    evaluate.add_argument("--dump", type=Path, default=None,
                          help="write COCO ground_truth.json and detections.json here")
    evaluate.add_argument("--wind", choices=("none", "light", "moderate"), default="none",
                          help="score with the fruits swaying (views a second apart)")
    evaluate.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    evaluate.set_defaults(handler=_eval)


def _dataset_dir(text: str) -> Path:
    path = Path(text)
    if not (path / "train" / "images").is_dir() or not (path / "val" / "images").is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} has no train/images and val/images")
    return path


def _dataset(args: argparse.Namespace, console: Console) -> int:
    from evaluation.labelled_views import write_dataset  # PyBullet: only here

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


def _train(args: argparse.Namespace, console: Console) -> int:
    from evaluation.detector.train import TrainConfig, train  # torch: only here

    overrides = {k: v for k, v in (("epochs", args.epochs), ("batch", args.batch))
                 if v is not None}
    config = TrainConfig(seed=args.seed, **overrides)
    report = train(args.data, args.out, config)
    summary = report.model_dump()
    emit(args, console, summary,
         f"trained {len(report.epochs)} epochs in {report.train_seconds:.0f} s; best epoch "
         f"{report.best_epoch}; wrote {report.onnx_path}")
    return 0


def _eval(args: argparse.Namespace, console: Console) -> int:
    from evaluation.fruit_truth import judge_world
    from evaluation.perception_eval import dump, evaluate
    from services.perception.camera_info import read_camera_info
    from services.perception.config import PerceptionConfig
    from services.perception.detector.inference import Detector
    from services.perception.mount_file import read_mount

    defaults = PerceptionConfig()
    world = judge_world(args.world, args.seed)
    model = args.model or Path(defaults.model)
    try:
        lens = read_camera_info(args.camera_info or Path(str(defaults.camera_info)))
        mount = read_mount(args.hand_eye or str(defaults.hand_eye), defaults.hand_eye_method)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    detector = Detector(model, score_threshold=0.001, iou_threshold=defaults.iou_threshold)
    started = time.monotonic()
    with console.status(f"scoring {args.views} views of {world.name}"):
        summary = evaluate(world, args.views, detector, lens, mount, defaults.score_threshold,
                           wind=args.wind)
    if args.dump is not None:
        dump(args.dump, summary)
    del summary["_coco"]
    summary.update(world=world.name, model=str(model), wind=args.wind,
                   wall_seconds=round(time.monotonic() - started, 1))
    if not args.json:
        console.print(visible_table(summary["recall_by_visible"], summary["score_threshold"]))
    emit(args, console, summary,
         f"{world.name}, {summary['views']} views: mAP50 {summary['map50']:.3f}, mAP50-95 "
         f"{summary['map50_95']:.3f}, precision {summary['precision']:.3f}, recall "
         f"{summary['recall']:.3f} at {summary['score_threshold']}; "
         f"{summary['ms_per_frame']:.1f} ms/frame; 3D error median "
         f"{_mm(summary['loc_error_median_m'])}, p95 {_mm(summary['loc_error_p95_m'])}")
    return 0


def _mm(metres: float | None) -> str:
    return "n/a" if metres is None else f"{metres * 1000:.1f} mm"
