"""``imaginenav perception``: make view sets, train the segmentation model, calibrate its detector, evaluate it.

It sits in ``eval``, above ``perception``: calibration runs episodes and the evaluation reads an
evaluation's results, which the ``perception`` package below may not import.

Examples::

    imaginenav perception make-views --dataset data/builtin --split train --views 20000 --out data/perception/train
    imaginenav perception make-views --dataset data/builtin --split val --views 2000 --out data/perception/val
    imaginenav perception train --train-views data/perception/train --val-views data/perception/val --out-dir outputs/perception
    imaginenav perception make-views --dataset data/builtin --split test --views 2000 --poses path=1 --out data/perception/test
    imaginenav perception calibrate --dataset data/builtin --split val --episodes 60 --work outputs/perception/calibration
    imaginenav perception evaluate --test-views data/perception/test --checkpoint outputs/perception/perception_seg

Each prints one JSON line last (train, calibrate and evaluate: their summaries).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from typing import Any

from imaginenav.core.flags import add_config_argument, add_dataclass_arguments, dataclass_from_args
from imaginenav.eval.perception import PerceptionCalibrateOptions
from imaginenav.perception.evaluate import PerceptionEvalOptions
from imaginenav.perception.trainer import PerceptionTrainConfig
from imaginenav.perception.views import ViewSetConfig

__all__ = ["add_perception_parser"]


def _print_json(data: dict[str, Any]) -> None:
    print(json.dumps(data, sort_keys=True, default=str))


def _cmd_make_views(args: argparse.Namespace) -> int:
    from imaginenav.perception.views import build_view_set

    config = dataclass_from_args(ViewSetConfig, args)
    manifest = build_view_set(config)
    _print_json(
        {"out": config.out, "views": config.views, "shards": len(manifest["shards"]), "houses": len(manifest["scene_ids"])}
    )
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from imaginenav.perception.trainer import train_segmentation

    _print_json(train_segmentation(dataclass_from_args(PerceptionTrainConfig, args)))
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from imaginenav.perception.evaluate import evaluate_perception

    command = "imaginenav " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "imaginenav perception evaluate"
    options = dataclass_from_args(PerceptionEvalOptions, args)
    scores = None
    if options.trajectories:
        from imaginenav.eval.perception import trajectory_detection

        scores = trajectory_detection(options.trajectories)
    _print_json(evaluate_perception(options, command=command, trajectory_scores=scores))
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from imaginenav.eval.perception import calibrate_detector

    command = (
        "imaginenav " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "imaginenav perception calibrate"
    )
    _print_json(calibrate_detector(dataclass_from_args(PerceptionCalibrateOptions, args), command=command))
    return 0


def add_perception_parser(sub: argparse._SubParsersAction) -> None:
    """The ``perception`` command and its subcommands."""
    perception = sub.add_parser("perception", help="the learned segmentation model: view sets, training, evaluation")
    psub = perception.add_subparsers(dest="perception_command", required=True)
    for name, help_text, options, func in (
        ("make-views", "render views in a split's houses, in resumable shards", ViewSetConfig, _cmd_make_views),
        ("train", "train (resumably) and export the segmentation model", PerceptionTrainConfig, _cmd_train),
        (
            "calibrate",
            "choose the learned detector's thresholds on val episodes and record them in the checkpoint",
            PerceptionCalibrateOptions,
            _cmd_calibrate,
        ),
        ("evaluate", "measure the model and write docs/perception.md (last line: JSON)", PerceptionEvalOptions, _cmd_evaluate),
    ):
        p = psub.add_parser(name, help=help_text, description=help_text)
        add_config_argument(p)
        add_dataclass_arguments(p, options)
        p.set_defaults(func=func)
