"""``imaginenav where2imagine <sub>``: the Where2Imagine data pipeline in the built-in world.

Subcommands (training itself is ``imaginenav train where2imagine``, ``where2imagine.train``)::

    # 1. houses and ObjectNav episodes (disjoint houses per split)
    imaginenav world make --split train --houses 40 --episodes-per-house 10 --out data/w2i/world
    imaginenav world make --split val --houses 8 --episodes-per-house 10 --out data/w2i/world

    # 2. human-like demonstrations, written as Habitat-Web episodes (resumes per house)
    imaginenav where2imagine demos --world data/w2i/world --split train --out data/w2i/demos --workers 2
    imaginenav where2imagine demos --world data/w2i/world --split val --out data/w2i/demos

    # 3. the (I_t, P_{t+T}) pairs: train houses from one split, held-out houses from another
    imaginenav where2imagine build --demos data/w2i/demos --world data/w2i/world \\
        --train-split train --val-split val --T 11 --image-size 128 --out data/w2i/pairs_t11

    # 4. train (resumes from --out-dir), then evaluate on the held-out houses
    imaginenav train where2imagine --data-dir data/w2i/pairs_t11 --out-dir runs/w2i_t11 --max-steps 1800
    imaginenav where2imagine evaluate --checkpoint runs/w2i_t11/where2imagine_t11.safetensors \\
        --world data/w2i/world --split val --data-dir data/w2i/pairs_t11 --poses 50 --out runs/w2i_t11/eval

    # the paper's table 3 (T = 8, 10, 11, 12, 15) at a reduced size
    imaginenav where2imagine sweep --demos data/w2i/demos --world data/w2i/world --out runs/w2i_sweep

``scripts/train_where2imagine.sh`` runs steps 1-4 end to end, each skipped when done. Every
subcommand prints one summary line (or a table) at the end; errors in the inputs are one line and
exit status 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Sequence

__all__ = ["main", "build_parser"]

log = logging.getLogger(__name__)


def _cmd_demos(args: argparse.Namespace) -> int:
    from imaginenav.where2imagine.demonstrator import record_demonstrations

    summary = record_demonstrations(
        args.world,
        args.split,
        args.out,
        num_episodes=args.episodes,
        seed=args.seed,
        progress=args.progress,
        workers=args.workers,
        sensor_size=args.sensor_size,
        reference=not args.no_reference,
    )
    ref = summary.get("shortest_path")
    print(
        f"demonstrations ({args.split}): {summary['episodes']} episodes in {summary['houses']} houses, "
        f"success {summary['success_rate']:.2f}, SPL {summary['spl']:.3f}, turn fraction {summary['turn_fraction']:.2f}"
        + (f" (shortest path: SPL {ref['spl']:.3f}, turn fraction {ref['turn_fraction']:.2f})" if ref else "")
        + f", {summary['frames']} frames, {summary['seconds_per_house']:.1f} s/house -> {summary['out']}"
    )
    return 0


def _cmd_build(args: argparse.Namespace) -> int:
    from imaginenav.training.dataset import PairFilters, build_dataset
    from imaginenav.where2imagine.demonstrator import builtin_render_fn
    from imaginenav.training.demos import iter_trajectories, read_demonstrations

    trajectories = list(iter_trajectories(read_demonstrations(args.demos, args.train_split).episodes))
    split_by_scene = None
    if args.val_split:
        val = list(iter_trajectories(read_demonstrations(args.demos, args.val_split).episodes))
        split_by_scene = {t.house: "train" for t in trajectories}
        clash = sorted({t.house for t in val} & set(split_by_scene))
        if clash:
            raise ValueError(f"splits {args.train_split!r} and {args.val_split!r} share houses ({', '.join(clash[:3])})")
        split_by_scene.update({t.house: "val" for t in val})
        trajectories += val
    filters = PairFilters(
        depth_threshold=None if args.depth_threshold < 0 else args.depth_threshold,
        max_abs_theta_deg=None if args.max_theta_deg < 0 else args.max_theta_deg,
        min_distance=args.min_distance,
    )
    manifest = build_dataset(
        trajectories,
        builtin_render_fn(args.world, args.render_size),
        args.out,
        T=args.T,
        image_size=args.image_size,
        split_by_scene=split_by_scene,
        val_fraction=args.val_fraction,
        seed=args.seed,
        filters=filters,
        source=f"{args.demos} (splits {args.train_split}" + (f", {args.val_split})" if args.val_split else ")"),
        overwrite=args.overwrite,
        progress=args.progress,
    )
    parts = ", ".join(f"{name} {info['count']} pairs from {len(info.get('houses', []))} houses" for name, info in manifest["splits"].items())
    print(f"pairs dataset T={manifest['T']} at {manifest['image_size']} px: {parts} -> {args.out}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from imaginenav.training.evaluate import compare_proposers, held_out_loss

    out = Path(args.out) if args.out else None
    report: dict = {}
    if args.data_dir:
        report["held_out"] = held_out_loss(args.checkpoint, args.data_dir, args.data_split)
        h = report["held_out"]
        print(f"held-out loss ({h['pairs']} pairs of {args.data_dir} {h['split']}): {h['loss']:.4f} (mean predictor {h['mean_predictor_loss']:.4f}, {h['loss_kind']})")
        print(f"mean proposal distance from those views: {h['mean_predicted_distance']:.2f} m (the people walked {h['mean_target_distance']:.2f} m)")
    if args.poses > 0:
        result = compare_proposers(
            args.world,
            args.split,
            args.checkpoint,
            num_poses=args.poses,
            seed=args.seed,
            out_dir=out,
            num_figures=args.figures,
            sensor_size=args.sensor_size,
            threads=args.threads,
            progress=args.progress,
        )
        report["proposers"] = {k: v for k, v in result.items() if k != "table"}
        print(result["table"])
        for figure in result["figures"]:
            print(figure)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "evaluation.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from imaginenav.training.sweep import config_from_args, run_sweep

    result = run_sweep(config_from_args(args))
    print(result["table"])
    print(f"-> {result['markdown']}, {result['csv']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="imaginenav where2imagine",
        description="Where2Imagine: demonstrations, pairs dataset, evaluation, T sweep (training: imaginenav train where2imagine).",
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("-v", "--verbose", action="count", default=1, help="more logging (-vv: debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    sub = parser.add_subparsers(dest="command", required=True)

    demos = sub.add_parser("demos", help="record human-like demonstrations of a split (Habitat-Web format)")
    demos.add_argument("--world", "--dataset", dest="world", required=True, help="root written by `imaginenav world make`")
    demos.add_argument("--split", default="train")
    demos.add_argument("--out", required=True, help="demonstrations root (the split goes to OUT/SPLIT)")
    demos.add_argument("--episodes", type=int, default=None, help="only the first N episodes of the split")
    demos.add_argument("--seed", type=int, default=0)
    demos.add_argument("--workers", type=int, default=1, help="processes, one house per job")
    demos.add_argument("--sensor-size", type=int, default=128, help="the demonstrator's own camera, pixels")
    demos.add_argument("--no-reference", action="store_true", help="skip the shortest-path follower's reference run")
    demos.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    demos.set_defaults(func=_cmd_demos)

    build = sub.add_parser("build", help="the (I_t, P_{t+T}) pairs dataset from demonstrations")
    build.add_argument("--demos", required=True, help="demonstrations root")
    build.add_argument("--world", required=True, help="the `world make` root the demonstrations were recorded in")
    build.add_argument("--train-split", default="train")
    build.add_argument("--val-split", default="val", help="demonstration split of held-out houses ('' : --val-fraction of train)")
    build.add_argument("--val-fraction", type=float, default=0.1, help="held-out share of houses without --val-split")
    build.add_argument("--T", type=int, default=11, help="sampling step (the paper's best: 11)")
    build.add_argument("--image-size", type=int, default=128, help="stored image side, pixels")
    build.add_argument("--render-size", type=int, default=256, help="rendered frame side before the resize (the env's camera)")
    build.add_argument("--depth-threshold", type=float, default=0.3, help="normalised mean depth below which a view is dropped (<0: off)")
    build.add_argument("--max-theta-deg", type=float, default=30.0, help="keep pairs with |theta| up to this (<0: off)")
    build.add_argument("--min-distance", type=float, default=None, help="drop pairs that moved less (off by default)")
    build.add_argument("--seed", type=int, default=0)
    build.add_argument("--out", required=True, help="dataset folder (resumes an unfinished build)")
    build.add_argument("--overwrite", action="store_true", help="replace a dataset built from other inputs")
    build.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    build.set_defaults(func=_cmd_build)

    ev = sub.add_parser("evaluate", help="held-out loss and the appendix A.2 comparison with uniform 2 m proposals")
    ev.add_argument("--checkpoint", required=True, help="a Where2Imagine .safetensors")
    ev.add_argument("--world", required=True, help="`world make` root of the evaluation houses")
    ev.add_argument("--split", default="val", help="world split of the evaluation houses (held out from training)")
    ev.add_argument("--data-dir", default=None, help="pairs dataset for the held-out loss (optional)")
    ev.add_argument("--data-split", default="val", help="its held-out split")
    ev.add_argument("--poses", type=int, default=50, help="random poses for the proposer comparison (0: skip it)")
    ev.add_argument("--figures", type=int, default=3, help="figure-7 pictures to draw")
    ev.add_argument("--sensor-size", type=int, default=256, help="camera side, pixels (the env's default)")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--threads", type=int, default=None)
    ev.add_argument("--out", default=None, help="folder for the table, figures and evaluation.json")
    ev.add_argument("--progress", action=argparse.BooleanOptionalAction, default=False)
    ev.set_defaults(func=_cmd_evaluate)

    sw = sub.add_parser("sweep", help="the paper's table 3: build, train and evaluate for several T")
    sw.add_argument("--demos", required=True)
    sw.add_argument("--world", required=True)
    sw.add_argument("--out", required=True)
    sw.add_argument("--ts", default="8,10,11,12,15", help="comma-separated sampling steps")
    sw.add_argument("--train-split", default="train")
    sw.add_argument("--val-split", default="val", help="demonstration split of held-out houses ('': a tenth of train)")
    sw.add_argument("--eval-split", default=None, help="world split for the proposer comparison (default: --val-split)")
    sw.add_argument("--image-size", type=int, default=64)
    sw.add_argument("--render-size", type=int, default=128)
    sw.add_argument("--max-steps", type=int, default=800, help="training steps per T")
    sw.add_argument("--batch-size", type=int, default=64)
    sw.add_argument("--lr", type=float, default=1e-3)
    sw.add_argument("--min-distance", type=float, default=1.0, help="drop pairs that moved less at T=11, metres, scaled by T/11 (<0: keep all)")
    sw.add_argument("--hflip", action=argparse.BooleanOptionalAction, default=True, help="also train on mirrored images")
    sw.add_argument("--export-weights", choices=("best", "last"), default="best", help="lowest held-out loss or the last step's")
    sw.add_argument("--poses", type=int, default=30)
    sw.add_argument("--seed", type=int, default=0)
    sw.add_argument("--threads", type=int, default=None)
    sw.add_argument("--progress", action=argparse.BooleanOptionalAction, default=False)
    sw.set_defaults(func=_cmd_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; returns the exit status (2 for bad input, with a one-line message)."""
    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if args.quiet:
        logging.getLogger("imaginenav").setLevel(logging.WARNING)
    elif args.verbose >= 2:
        logging.getLogger("imaginenav").setLevel(logging.DEBUG)
    elif logging.getLogger("imaginenav").level == logging.NOTSET:
        logging.getLogger("imaginenav").setLevel(logging.INFO)
    from imaginenav.where2imagine.checkpoint import CheckpointError
    from imaginenav.training.dataset import DatasetError
    from imaginenav.where2imagine.demonstrator import DemonstratorError
    from imaginenav.training.demos import DemoFormatError
    from imaginenav.training.evaluate import EvaluationError
    from imaginenav.world.episodes import DatasetError as WorldDatasetError

    try:
        return int(args.func(args) or 0)
    except (DemonstratorError, DemoFormatError, DatasetError, CheckpointError, EvaluationError, WorldDatasetError, ValueError, FileNotFoundError) as exc:
        log.debug("error", exc_info=True)
        print(f"imaginenav where2imagine {args.command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
