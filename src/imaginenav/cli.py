"""The ``imaginenav`` command line.

Examples::

    imaginenav demo                                   # the built-in world, default offline components
    imaginenav world make --split val --houses 10 --out data/builtin
    imaginenav world show --seed 3 --out outputs/house3
    imaginenav world gallery --out docs/gallery
    imaginenav world stats data/builtin --split test  # how hard a split is; the last line is JSON
    imaginenav world card data/builtin --split test --out docs/benchmark.md
    imaginenav run --dataset data/builtin --split val --episode 0 --planner semantic --synthesizer oracle
    imaginenav run --goal fridge --planner vlm --vlm-base-url http://127.0.0.1:8000/v1 --vlm-model llava
    imaginenav eval --dataset data/builtin --split val --episodes 50 --methods imaginenav,fbe,random
    imaginenav eval --config eval.yaml                # any command's flags from a YAML/JSON file
    imaginenav where2imagine train --data-dir data/w2i/pairs_t11 --out-dir outputs/w2i
    imaginenav perception make-views --dataset data/builtin --split train --views 20000 --out data/perception/train
    imaginenav ros sim --dataset data/demo            # the built-in world as a ROS 2 robot (pip install imaginenav[ros])
    imaginenav ros agent -- --ros-args -p use_sim_time:=true

Every command's flags are generated from its config dataclasses by :mod:`imaginenav.core.flags`
(``run``: :class:`~imaginenav.compose.options.RunOptions` and
:class:`~imaginenav.compose.options.EpisodeChoice`; ``eval``: ``RunOptions`` and
:class:`~imaginenav.eval.cli.EvalOptions`; ``demo``: :class:`~imaginenav.compose.options.DemoOptions`;
``world``: the dataclasses below; ``where2imagine``: :mod:`imaginenav.training.config`), and each
accepts ``--config FILE``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

from imaginenav.core.errors import InputError, OptionError
from imaginenav.core.flags import add_config_argument, add_dataclass_arguments, dataclass_from_args, given_flags

logger = logging.getLogger("imaginenav")

__all__ = [
    "main",
    "build_parser",
    "WorldMakeOptions",
    "WorldShowOptions",
    "WorldGalleryOptions",
    "WorldStatsOptions",
    "WorldCardOptions",
]


def _setup_logging(verbose: int) -> None:
    """0: warnings only; 1 (default): imaginenav's INFO; 2+: DEBUG."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    level = {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)
    logging.getLogger("imaginenav").setLevel(level)


class CLIError(OptionError):
    """A command line that lacks what the command needs (``--out``): one line, exit status 2."""


# ---------------------------------------------------------------------------------------- world
@dataclass
class WorldMakeOptions:
    """``imaginenav world make``: houses and ObjectNav episodes in habitat's format."""

    split: str = "val"
    """Dataset split."""
    houses: int = 10
    """Number of houses."""
    episodes_per_house: int = 10
    """Episodes per house."""
    episodes_per_category: int | None = None
    """Instead of --episodes-per-house: this many episodes of each HM3D goal category a house has."""
    seed: int = 0
    """Dataset seed; splits use disjoint houses."""
    out: str | None = None
    """Dataset folder (required)."""
    overwrite: bool = False
    """Replace the split's folder if it already holds files (they are deleted first)."""


@dataclass
class WorldShowOptions:
    """``imaginenav world show``: a top-down map and first-person views of one house."""

    seed: int = 0
    """House seed."""
    scene: str | None = None
    """An exported house (.glb or .json) instead of a seed."""
    out: str | None = None
    """Output folder (required)."""


@dataclass
class WorldGalleryOptions:
    """``imaginenav world gallery``: a gallery of a few houses."""

    out: str = "docs/gallery"
    """Output folder."""
    seeds: str = "1,2,3,4"
    """Comma-separated house seeds."""


@dataclass
class WorldStatsOptions:
    """``imaginenav world stats DIR``: how hard a dataset split is (the last line printed is JSON)."""

    dataset: str | None = None
    """Dataset folder made by ``world make`` (the positional DIR)."""
    split: str = "test"
    """Dataset split."""


@dataclass
class WorldCardOptions:
    """``imaginenav world card DIR``: the difficulty card, our split beside HM3D's val splits."""

    dataset: str | None = None
    """Dataset folder made by ``world make`` (the positional DIR)."""
    split: str = "test"
    """Dataset split."""
    out: str = "docs/benchmark.md"
    """Markdown file to write."""


def _required_out(out: str | None, command: str) -> Path:
    if not out:
        raise CLIError(f"{command} needs --out FOLDER")
    return Path(out)


def _cmd_world_make(args: argparse.Namespace) -> int:
    from imaginenav.world.dataset import make_dataset

    opts = dataclass_from_args(WorldMakeOptions, args)
    out = _required_out(opts.out, "world make")
    summary = make_dataset(
        out,
        split=opts.split,
        num_houses=opts.houses,
        episodes_per_house=opts.episodes_per_house,
        episodes_per_category=opts.episodes_per_category,
        seed=opts.seed,
        overwrite=opts.overwrite,
    )
    print(f"wrote {summary['episodes']} episodes in {summary['houses']} houses to {opts.out}/{opts.split}")
    return 0


def _cmd_world_show(args: argparse.Namespace) -> int:
    from imaginenav.world.gallery import show_house

    opts = dataclass_from_args(WorldShowOptions, args)
    paths = show_house(seed=opts.seed, out_dir=_required_out(opts.out, "world show"), scene_path=opts.scene)
    for p in paths:
        print(p)
    return 0


def _cmd_world_gallery(args: argparse.Namespace) -> int:
    from imaginenav.world.gallery import write_gallery

    opts = dataclass_from_args(WorldGalleryOptions, args)
    path = write_gallery(Path(opts.out), seeds=[int(s) for s in opts.seeds.split(",")])
    print(path)
    return 0


def _required_dataset(dataset: str | None, command: str) -> Path:
    if not dataset:
        raise CLIError(f"{command} needs a dataset folder: imaginenav {command} DIR")
    return Path(dataset)


def _cmd_world_stats(args: argparse.Namespace) -> int:
    from imaginenav.world.stats import stats_lines

    opts = dataclass_from_args(WorldStatsOptions, args)
    for line in stats_lines(_required_dataset(opts.dataset, "world stats"), opts.split):
        print(line)
    return 0


def _cmd_world_card(args: argparse.Namespace) -> int:
    from imaginenav.world.benchmark_card import write_card

    opts = dataclass_from_args(WorldCardOptions, args)
    root = _required_dataset(opts.dataset, "world card")
    command = f"imaginenav world card {root} --split {opts.split} --out {opts.out}"
    path = write_card(root, opts.split, Path(opts.out), command=command)
    print(path)
    return 0


# ---------------------------------------------------------------------------------------- run, demo, eval
def _cmd_run(args: argparse.Namespace) -> int:
    from imaginenav.compose.build import check_options
    from imaginenav.compose.episode import run_episode_to_folder
    from imaginenav.compose.options import EpisodeChoice, check_flags_used, run_options_from_args

    options = run_options_from_args(args)
    check_flags_used(options, given_flags(args))  # a flag the agent would not use is refused, not ignored
    config = options.run_config()
    check_options(config)  # fail now, naming the choices and the known options, before any env is built
    choice = dataclass_from_args(EpisodeChoice, args)
    result = run_episode_to_folder(
        config, episode_id=choice.episode, goal=choice.goal, out_dir=Path(choice.out) if choice.out else None
    )
    m = result.metrics
    print(
        f"episode {m['episode_id']} ({m['object_category']}): success={bool(m['success'])} spl={m['spl']:.3f} "
        f"steps={m['num_steps']} -> {result.folder}/index.html"
    )
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from imaginenav.compose.episode import run_demo
    from imaginenav.compose.options import DemoOptions

    opts = dataclass_from_args(DemoOptions, args)
    result = run_demo(out_dir=Path(opts.out), dataset_root=Path(opts.dataset), shortest_path=opts.shortest_path)
    m = result.metrics
    print(
        f"demo: find {m['object_category']} in {m['scene_id']}: success={bool(m['success'])} spl={m['spl']:.3f} "
        f"steps={m['num_steps']}\n  report: {result.folder}/index.html"
    )
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from imaginenav.eval.cli import eval_options_from_args, run_eval_command

    return run_eval_command(*eval_options_from_args(args), given=given_flags(args))


def _command(sub: argparse._SubParsersAction, name: str, help_text: str, *, epilog: str | None = None) -> argparse.ArgumentParser:
    return sub.add_parser(
        name, help=help_text, description=help_text, epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def build_parser() -> argparse.ArgumentParser:
    from imaginenav.compose.options import DemoOptions, EpisodeChoice, add_run_arguments, components_epilog
    from imaginenav.eval.cli import METHOD_FLAGS_HELP, add_eval_arguments

    parser = argparse.ArgumentParser(prog="imaginenav", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=1, help="more logging (-vv for debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    sub = parser.add_subparsers(dest="command", required=True)

    world = sub.add_parser("world", help="the built-in world: datasets, houses, pictures")
    wsub = world.add_subparsers(dest="world_command", required=True)
    for name, help_text, options, func in (
        ("make", "generate houses and ObjectNav episodes (habitat's format)", WorldMakeOptions, _cmd_world_make),
        ("show", "top-down map and first-person views of one house", WorldShowOptions, _cmd_world_show),
        ("gallery", "a gallery of a few houses (docs/gallery)", WorldGalleryOptions, _cmd_world_gallery),
        ("stats", "how hard a dataset split is, per house and overall (last line: JSON)", WorldStatsOptions, _cmd_world_stats),
        ("card", "the difficulty card (docs/benchmark.md): a split beside HM3D's", WorldCardOptions, _cmd_world_card),
    ):
        p = _command(wsub, name, help_text)
        add_config_argument(p)
        if name in ("stats", "card"):
            # DIR is positional, as in `world stats data/builtin`.
            # SUPPRESS: an absent DIR leaves what --config set.
            p.add_argument("dataset", nargs="?", default=argparse.SUPPRESS, help="dataset folder made by `world make`")
            add_dataclass_arguments(p, options, exclude=("dataset",))
        else:
            add_dataclass_arguments(p, options)
        p.set_defaults(func=func)

    run = _command(sub, "run", "one episode with the ImagineNav agent, leaving a run folder", epilog=components_epilog())
    add_config_argument(run)
    add_dataclass_arguments(run, EpisodeChoice)
    add_run_arguments(run)
    run.set_defaults(func=_cmd_run)

    demo = _command(sub, "demo", "make a small built-in dataset if needed and run one episode")
    add_config_argument(demo)
    add_dataclass_arguments(demo, DemoOptions)
    demo.set_defaults(func=_cmd_demo)

    ev = _command(
        sub,
        "eval",
        "evaluate methods on a split: parallel, resumable, with a report",
        epilog=f"{METHOD_FLAGS_HELP}\n\n{components_epilog()}",
    )
    add_config_argument(ev)
    add_eval_arguments(ev)
    ev.set_defaults(func=_cmd_eval)

    from imaginenav.training.cli import add_where2imagine_parser

    add_where2imagine_parser(sub)

    from imaginenav.eval.perception_cli import add_perception_parser

    add_perception_parser(sub)

    from imaginenav.ros.cli import add_ros_parser

    add_ros_parser(sub)
    return parser


def _add_debug_flag(parser: argparse.ArgumentParser, *, top: bool) -> None:
    """``--debug`` on ``parser`` and every subcommand below it, so that it may stand before or after
    the subcommand (a subcommand's flag only sets it when given: the top level's default stays)."""
    parser.add_argument(
        "--debug",
        action="store_true",
        default=False if top else argparse.SUPPRESS,
        help="on an error, print the full traceback instead of one line",
    )
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for subparser in dict.fromkeys(action.choices.values()):  # aliases map to one parser
                _add_debug_flag(subparser, top=False)


_ONE_LINE_ERRORS = (InputError, OSError, LookupError, ValueError, ImportError, RuntimeError)
"""What a command reports in one line: every bad-input error derives from ``InputError``; the rest
are the built-in kinds a file system, a missing package or a backend raise (a bug elsewhere keeps
Python's traceback)."""


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    _add_debug_flag(parser, top=True)
    args = parser.parse_args(argv)
    _setup_logging(0 if args.quiet else args.verbose)
    try:
        return int(args.func(args) or 0)
    except _ONE_LINE_ERRORS as exc:
        if args.debug:
            traceback.print_exc()
            return 2
        logger.debug("error", exc_info=True)  # -v logs the traceback too (DEBUG), before the one line
        message = exc.args[0] if isinstance(exc, KeyError) and not isinstance(exc, InputError) and exc.args else exc
        hint = "" if isinstance(exc, InputError) else " (run with --debug for the traceback)"
        print(f"imaginenav: error: {message}{hint}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
