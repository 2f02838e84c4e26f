"""``imaginenav where2imagine <command>``: make, train and measure Where2Imagine in the built-in world.

Commands, in the order of the pipeline::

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
    imaginenav where2imagine train --data-dir data/w2i/pairs_t11 --out-dir runs/w2i_t11 --max-steps 1800
    imaginenav where2imagine evaluate --checkpoint runs/w2i_t11/where2imagine_t11.safetensors \\
        --world data/w2i/world --split val --data-dir data/w2i/pairs_t11 --poses 50 --out runs/w2i_t11/eval

    # the paper's table 3 (T = 8, 10, 11, 12, 15) at a reduced size
    imaginenav where2imagine sweep --demos data/w2i/demos --world data/w2i/world --out runs/w2i_sweep

``scripts/train_where2imagine.sh`` runs steps 1-4 end to end, each skipped when done. Each command's
flags are generated from its config dataclass (:mod:`imaginenav.training.config`,
:class:`~imaginenav.training.sweep.SweepConfig`), the field's docstring as its help, and
``--config FILE`` (YAML or JSON) sets them from a file. Every command prints one summary line (or a
table) at the end; errors in the inputs are one line and exit status 2.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from imaginenav.core.flags import add_config_argument, add_dataclass_arguments, dataclass_from_args
from imaginenav.training.config import BuildConfig, DemosConfig, EvaluateConfig, TrainConfig
from imaginenav.training.sweep import SweepConfig

__all__ = ["add_where2imagine_parser", "build_parser", "main"]

log = logging.getLogger(__name__)

PROG = "imaginenav where2imagine"


# -- the commands ---------------------------------------------------------------------------------


def _demos(config: DemosConfig) -> int:
    from imaginenav.training.recording import record_demonstrations

    summary = record_demonstrations(
        config.world,
        config.split,
        config.out,
        num_episodes=config.episodes,
        seed=config.seed,
        progress=config.progress,
        workers=config.workers,
        sensor_size=config.sensor_size,
        reference=config.reference,
    )
    ref = summary.get("shortest_path")
    print(
        f"demonstrations ({config.split}): {summary['episodes']} episodes in {summary['houses']} houses, "
        f"success {summary['success_rate']:.2f}, SPL {summary['spl']:.3f}, turn fraction {summary['turn_fraction']:.2f}"
        + (f" (shortest path: SPL {ref['spl']:.3f}, turn fraction {ref['turn_fraction']:.2f})" if ref else "")
        + f", {summary['frames']} frames, {summary['seconds_per_house']:.1f} s/house -> {summary['out']}"
    )
    return 0


def _build(config: BuildConfig) -> int:
    from imaginenav.training.dataset import PairFilters
    from imaginenav.training.demos import iter_trajectories, read_demonstrations

    trajectories = list(iter_trajectories(read_demonstrations(config.demos, config.train_split).episodes))
    split_by_scene = None
    if config.val_split:
        val = list(iter_trajectories(read_demonstrations(config.demos, config.val_split).episodes))
        split_by_scene = {t.house: "train" for t in trajectories}
        clash = sorted({t.house for t in val} & set(split_by_scene))
        if clash:
            raise ValueError(f"splits {config.train_split!r} and {config.val_split!r} share houses ({', '.join(clash[:3])})")
        split_by_scene.update({t.house: "val" for t in val})
        trajectories += val
    filters = PairFilters(
        depth_threshold=None if config.depth_threshold < 0 else config.depth_threshold,
        max_abs_theta_deg=None if config.max_theta_deg < 0 else config.max_theta_deg,
        min_distance=config.min_distance,
    )
    render_fn, close = _render_fn(config)
    try:
        manifest = _build_pairs(config, trajectories, render_fn, split_by_scene, filters)
    finally:
        close()
    parts = ", ".join(
        f"{name} {info['count']} pairs from {len(info.get('houses', []))} houses" for name, info in manifest["splits"].items()
    )
    print(f"pairs dataset T={manifest['T']} at {manifest['image_size']} px: {parts} -> {config.out}")
    return 0


def _render_fn(config: BuildConfig) -> tuple[Callable[..., Any], Callable[[], None]]:
    """The frames' renderer the config names, and what closes it: the built-in world's houses, or
    one habitat env per demonstration split (its dataset the demonstrations' episode files)."""
    from imaginenav.training.dataset import builtin_render_fn, habitat_render_fn

    if config.env == "builtin":
        if not config.world:
            raise ValueError("--world is needed with --env builtin (the world make root the demonstrations were recorded in)")
        return builtin_render_fn(config.world, config.render_size), lambda: None
    from imaginenav.compose.options import parse_options
    from imaginenav.core.build import config_of
    from imaginenav.envs.habitat import HabitatEnvConfig, HabitatNavEnv

    options = parse_options(list(config.env_options))
    splits = [config.train_split] + ([config.val_split] if config.val_split else [])
    envs = [HabitatNavEnv(config_of(HabitatEnvConfig, {**options, "split": split})) for split in splits]

    def close() -> None:
        for env in envs:
            env.close()

    return habitat_render_fn(envs), close


def _build_pairs(config: BuildConfig, trajectories: list[Any], render_fn: Any, split_by_scene: Any, filters: Any) -> Any:
    from imaginenav.training.dataset import build_dataset

    return build_dataset(
        trajectories,
        render_fn,
        config.out,
        T=config.T,
        image_size=config.image_size,
        split_by_scene=split_by_scene,
        val_fraction=config.val_fraction,
        seed=config.seed,
        filters=filters,
        source=f"{config.demos} (splits {config.train_split}" + (f", {config.val_split})" if config.val_split else ")"),
        overwrite=config.overwrite,
        progress=config.progress,
    )


def _train(config: TrainConfig) -> int:
    from imaginenav.training.trainer import train

    print(json.dumps(train(config)))
    return 0


def _evaluate(config: EvaluateConfig) -> int:
    from imaginenav.core.files import atomic_write_text
    from imaginenav.training.evaluate import compare_proposers, held_out_loss

    out = Path(config.out) if config.out else None
    report: dict[str, Any] = {}
    if config.data_dir:
        report["held_out"] = h = held_out_loss(config.checkpoint, config.data_dir, config.data_split)
        print(
            f"held-out loss ({h['pairs']} pairs of {config.data_dir} {h['split']}): {h['loss']:.4f} "
            f"(mean predictor {h['mean_predictor_loss']:.4f}, {h['loss_kind']})"
        )
        print(
            f"mean proposal distance from those views: {h['mean_predicted_distance']:.2f} m "
            f"(the people walked {h['mean_target_distance']:.2f} m)"
        )
    if config.poses > 0:
        result = compare_proposers(
            config.world,
            config.split,
            config.checkpoint,
            num_poses=config.poses,
            seed=config.seed,
            out_dir=out,
            num_figures=config.figures,
            sensor_size=config.sensor_size,
            threads=config.threads,
            progress=config.progress,
        )
        report["proposers"] = {k: v for k, v in result.items() if k != "table"}
        print(result["table"])
        for figure in result["figures"]:
            print(figure)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "evaluation.json", json.dumps(report, indent=2) + "\n")
    return 0


def _sweep(config: SweepConfig) -> int:
    from imaginenav.training.sweep import run_sweep

    result = run_sweep(config)
    print(result["table"])
    print(f"-> {result['markdown']}, {result['csv']}")
    return 0


@dataclass(frozen=True)
class _Command:
    config: type
    run: Callable[[Any], int]
    help: str
    required: tuple[str, ...] = ()
    """Fields without a usable default (checked after parsing, so that ``--config`` may set them)."""
    aliases: dict[str, list[str]] = field(default_factory=dict)
    """Older or shorter spellings of some flags."""


COMMANDS: dict[str, _Command] = {
    "demos": _Command(
        DemosConfig,
        _demos,
        "record human-like demonstrations of a split (Habitat-Web format)",
        ("world", "out"),
        {"world": ["--dataset"]},
    ),
    "build": _Command(BuildConfig, _build, "the (I_t, P_{t+T}) pairs dataset from demonstrations", ("demos", "out")),
    "train": _Command(
        TrainConfig,
        _train,
        "train the model on a pairs dataset (resumes from out_dir)",
        (),
        {"data_dir": ["--data"], "out_dir": ["--out"]},
    ),
    "evaluate": _Command(
        EvaluateConfig,
        _evaluate,
        "held-out loss and the appendix A.2 comparison with uniform 2 m proposals",
        ("checkpoint", "world"),
    ),
    "sweep": _Command(
        SweepConfig,
        _sweep,
        "the paper's table 3: build, train and evaluate for several T",
        (),
        {"demos_root": ["--demos"], "world_root": ["--world"], "out_dir": ["--out"], "num_poses": ["--poses"]},
    ),
}


def _input_errors() -> tuple[type[BaseException], ...]:
    """The errors that mean bad inputs (one line, exit status 2), not a bug."""
    from imaginenav.core.errors import DatasetError, InputError
    from imaginenav.training.demonstrator import DemonstratorError
    from imaginenav.training.evaluate import EvaluationError
    from imaginenav.where2imagine.checkpoint import CheckpointError

    # core's InputError covers the episode files', the demonstrations', the pairs dataset's, the
    # checkpoints' and the flags' errors; DatasetError and the rest are named for older subclasses.
    return (InputError, DatasetError, DemonstratorError, CheckpointError, EvaluationError, ValueError, FileNotFoundError)


def _run(name: str, args: argparse.Namespace) -> int:
    command = COMMANDS[name]
    config = dataclass_from_args(command.config, args)
    missing = [f"--{f.replace('_', '-')}" for f in command.required if getattr(config, f) in (None, "")]
    if missing:
        args.w2i_parser.error(f"the following arguments are required: {', '.join(missing)}")
    errors = _input_errors()
    try:
        return int(command.run(config) or 0)
    except errors as exc:
        if getattr(args, "debug", False):  # imaginenav --debug: the top-level command prints the traceback
            raise
        log.debug("error", exc_info=True)
        print(f"{PROG} {name}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


# -- the parser -----------------------------------------------------------------------------------


def _add_commands(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="w2i_command", required=True, metavar="COMMAND")
    for name, command in COMMANDS.items():
        doc = (command.config.__doc__ or "").strip()
        p = sub.add_parser(name, help=command.help, description=" ".join(doc.split()))
        add_config_argument(p)
        add_dataclass_arguments(p, command.config, aliases=command.aliases)
        p.set_defaults(func=functools.partial(_run, name), w2i_parser=p)


def add_where2imagine_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``where2imagine`` command group to a parser's subparsers (the top-level ``imaginenav``'s)."""
    parser = subparsers.add_parser(
        "where2imagine",
        help="Where2Imagine: demonstrations, pairs dataset, training, evaluation, T sweep",
        description="Where2Imagine: demonstrations, pairs dataset, training, evaluation, T sweep.",
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_commands(parser)
    return parser


def build_parser() -> argparse.ArgumentParser:
    """The group on its own (``python -m imaginenav.training.cli``), with its own -v/-q."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Where2Imagine: demonstrations, pairs dataset, training, evaluation, T sweep.",
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("-v", "--verbose", action="count", default=1, help="more logging (-vv: debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    _add_commands(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit status (2 for bad input, with a one-line message)."""
    args = build_parser().parse_args(list(argv) if argv is not None else None)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if args.quiet:
        logging.getLogger("imaginenav").setLevel(logging.WARNING)
    elif args.verbose >= 2:
        logging.getLogger("imaginenav").setLevel(logging.DEBUG)
    elif logging.getLogger("imaginenav").level == logging.NOTSET:
        logging.getLogger("imaginenav").setLevel(logging.INFO)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
