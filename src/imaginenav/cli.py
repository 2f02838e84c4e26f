"""The ``imaginenav`` command line.

Examples::

    imaginenav demo                                   # the built-in world, default offline components
    imaginenav world make --split val --houses 10 --out data/builtin
    imaginenav world show --seed 3 --out outputs/house3
    imaginenav world gallery --out docs/gallery
    imaginenav run --dataset data/builtin --split val --episode 0 --planner semantic --synthesizer oracle
    imaginenav run --goal fridge --planner vlm --vlm-base-url http://127.0.0.1:8000/v1 --vlm-model llava
    imaginenav eval --dataset data/builtin --split val --episodes 50 --methods imaginenav,fbe,random
    imaginenav where2imagine train --data-dir data/w2i/pairs_t11 --out-dir outputs/w2i
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

logger = logging.getLogger("imaginenav")

__all__ = ["main"]


def _setup_logging(verbose: int) -> None:
    """0: warnings only; 1 (default): imaginenav's INFO; 2+: DEBUG."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    level = {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)
    logging.getLogger("imaginenav").setLevel(level)


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


# ---------------------------------------------------------------------------------------- world
def _cmd_world_make(args) -> int:
    from imaginenav.world.dataset import make_dataset

    summary = make_dataset(
        Path(args.out), split=args.split, num_houses=args.houses, episodes_per_house=args.episodes_per_house, seed=args.seed
    )
    print(f"wrote {summary['episodes']} episodes in {summary['houses']} houses to {args.out}/{args.split}")
    return 0


def _cmd_world_show(args) -> int:
    from imaginenav.world.gallery import show_house

    paths = show_house(seed=args.seed, out_dir=Path(args.out), scene_path=args.scene)
    for p in paths:
        print(p)
    return 0


def _cmd_world_gallery(args) -> int:
    from imaginenav.world.gallery import write_gallery

    path = write_gallery(Path(args.out), seeds=[int(s) for s in args.seeds.split(",")])
    print(path)
    return 0


# ---------------------------------------------------------------------------------------- run
def _add_component_args(p: argparse.ArgumentParser) -> None:
    from imaginenav.factory import add_component_arguments

    add_component_arguments(p)


def _cmd_run(args) -> int:
    from imaginenav.factory import config_from_args, run_episode_to_folder

    config = config_from_args(args)
    result = run_episode_to_folder(config, episode_id=args.episode, goal=args.goal, out_dir=Path(args.out) if args.out else None)
    m = result["metrics"]
    print(
        f"episode {m['episode_id']} ({m['object_category']}): success={bool(m['success'])} spl={m['spl']:.3f} "
        f"steps={m['num_steps']} -> {result['folder']}/index.html"
    )
    return 0


def _cmd_demo(args) -> int:
    from imaginenav.factory import run_demo

    result = run_demo(out_dir=Path(args.out), dataset_root=Path(args.dataset), shortest_path=args.shortest_path)
    m = result["metrics"]
    print(
        f"demo: find {m['object_category']} in {m['scene_id']}: success={bool(m['success'])} spl={m['spl']:.3f} "
        f"steps={m['num_steps']}\n  report: {result['folder']}/index.html"
    )
    return 0


def _cmd_eval(args) -> int:
    from imaginenav.eval.cli import run_eval_command

    return run_eval_command(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="imaginenav", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=1, help="more logging (-vv for debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    sub = parser.add_subparsers(dest="command", required=True)

    world = sub.add_parser("world", help="the built-in world: datasets, houses, pictures")
    wsub = world.add_subparsers(dest="world_command", required=True)
    make = wsub.add_parser("make", help="generate houses and ObjectNav episodes (habitat's format)")
    make.add_argument("--split", default="val")
    make.add_argument("--houses", type=int, default=10)
    make.add_argument("--episodes-per-house", type=int, default=10)
    make.add_argument("--seed", type=int, default=0, help="dataset seed; splits use disjoint houses")
    make.add_argument("--out", required=True)
    make.set_defaults(func=_cmd_world_make)
    show = wsub.add_parser("show", help="top-down map and first-person views of one house")
    show.add_argument("--seed", type=int, default=0)
    show.add_argument("--scene", default=None, help="an exported house (.glb or .json) instead of a seed")
    show.add_argument("--out", required=True)
    show.set_defaults(func=_cmd_world_show)
    gal = wsub.add_parser("gallery", help="a gallery of a few houses (docs/gallery)")
    gal.add_argument("--out", default="docs/gallery")
    gal.add_argument("--seeds", default="1,2,3,4")
    gal.set_defaults(func=_cmd_world_gallery)

    run = sub.add_parser("run", help="one episode with the ImagineNav agent, leaving a run folder")
    run.add_argument("--episode", default=None, help="episode id (default: one at random from the split)")
    run.add_argument("--goal", default=None, help="any object category the house has (open vocabulary)")
    run.add_argument("--out", default=None, help="run folder (default runs/<name>)")
    run.add_argument("--max-steps", type=int, default=None, help="episode step limit (default 500, habitat's)")
    _add_component_args(run)
    run.set_defaults(func=_cmd_run)

    demo = sub.add_parser("demo", help="make a small built-in dataset if needed and run one episode")
    demo.add_argument("--out", default="runs/demo")
    demo.add_argument("--dataset", default="data/demo")
    demo.add_argument("--shortest-path", action="store_true", help="drive the shortest-path oracle instead")
    demo.set_defaults(func=_cmd_demo)

    ev = sub.add_parser("eval", help="evaluate methods on a split: parallel, resumable, with a report")
    from imaginenav.eval.cli import add_eval_arguments

    add_eval_arguments(ev)
    ev.set_defaults(func=_cmd_eval)

    from imaginenav.training.cli import add_where2imagine_parser

    add_where2imagine_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(0 if args.quiet else args.verbose)
    try:
        return int(args.func(args) or 0)
    except CLIError as exc:
        print(f"imaginenav: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, LookupError, ValueError, ImportError, RuntimeError) as exc:
        # Errors from bad input carry a one-line message; the traceback is for -vv.
        logger.debug("error", exc_info=True)
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"imaginenav: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
