"""Planning-cycle latency by stage on the CPU, with the default offline components.

Usage::

    .venv/bin/python benchmarks/planning_cycle.py                   # 2 threads, 30 cycles, sizes 64 96 128
    .venv/bin/python benchmarks/planning_cycle.py --threads 1 --cycles 50
    .venv/bin/python benchmarks/planning_cycle.py --checkpoint path/to/where2imagine_t11.safetensors

One planning cycle of the ImagineNav agent, on the built-in world's default six-camera rig (six
256x256 views at 60 degrees), with the default components: the ``where2imagine`` proposer,
the ``warp`` synthesizer, the ``semantic`` planner and the ``geometric`` controller. Stages, each
the median over ``--cycles`` cycles (after ``--warmup`` untimed ones):

- ``panorama``: one env step (rendering the six views with RGB, depth and ids, assembling the
  observation dict) plus ``views_from_observations``;
- ``detector``: the semantic detector on the six views (informative; not in the total);
- ``proposals``: ``proposer.propose(views)`` (resize, one batched network forward, depth pull-back);
- ``imagination``: ``synthesizer.imagine_batch(views, poses)`` (six warps);
- ``planner``: ``planner.choose(target, options)``;
- ``control``: ``controller.reset(goal, obs)`` and one ``controller.act(obs)``.

``total_ms`` = proposals + imagination + planner (sums of the stage medians); the target is 200 ms
on 2 cores. The action the controller returns is the next cycle's env step, so the agent moves
through the house from cycle to cycle (a new episode when one ends).

Where2Imagine: the package's shipped checkpoint if it exists (or ``--checkpoint``); otherwise a
freshly initialised ResNet-18 at the default input size, saved to a temporary checkpoint with
``imaginenav.where2imagine.checkpoint.save_checkpoint`` (its timing is that of a trained one; its
waypoints are not), and the output says so. The proposer is also timed at input sizes
``--sizes`` (fresh models, the same panoramas), so that the input-size choice is measured.

Against the pinned baseline (``--baseline``, default ``/work/wt-baseline``, the code before the
"episodes five times cheaper" issue, commit 62f3fac): the first ``--size-panoramas`` panoramas of
the timed cycles are saved, and ``benchmarks/cycle_replay.py`` replays them (``--compare-cycles``
cycles, the same checkpoint, targets and category table) in child processes, alternately with the
baseline's ``src`` and with this checkout's on ``PYTHONPATH``, ``--compare-rounds`` times each.
``baseline_total_ms`` and ``replay_total_ms`` are the medians of the rounds' totals (proposals +
imagination + planner, the same replay on both sides), ``speedup_vs_baseline`` their ratio
(target >= 2); ``choices_agree`` says whether both sides' planners chose the same views.
``--baseline none`` skips it.

Thread limits (torch, OpenMP, BLAS, llvmpipe) are set from ``--threads`` before numpy, torch or a
GL context load. The last line of output is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

logger = logging.getLogger("planning_cycle")

from imaginenav.core.threads import THREAD_ENV_VARS  # noqa: E402

TARGET_TOTAL_MS = 200.0
"""The issue's target for proposals + imagination + planner on 2 cores."""
STAGES = ("panorama", "detector", "proposals", "imagination", "planner", "control")
TOTAL_STAGES = ("proposals", "imagination", "planner")
TARGET_SPEEDUP = 2.0
"""The issue's target for ``speedup_vs_baseline`` (pinned baseline over this code, same run)."""
DEFAULT_BASELINE = "/work/wt-baseline"
REPLAY_SCRIPT = Path(__file__).with_name("cycle_replay.py")


def _fresh_checkpoint(folder: Path, input_size: int, backbone: str = "resnet18") -> Path:
    """A freshly initialised Where2Imagine model saved as a checkpoint (seeded, untrained)."""
    import torch

    from imaginenav.where2imagine.checkpoint import save_checkpoint
    from imaginenav.where2imagine.model import Where2ImagineNet

    torch.manual_seed(0)
    model = Where2ImagineNet(backbone, input_size)
    return save_checkpoint(
        model,
        folder / f"where2imagine_fresh_{backbone}_{input_size}",
        extra={"note": "untrained, for benchmarks/planning_cycle.py"},
    )


def _median_ms(samples: list[float]) -> float:
    return round(statistics.median(samples) * 1000.0, 2)


def run(args: argparse.Namespace, tmp: Path) -> dict:
    import numpy as np
    import torch

    torch.set_num_threads(args.threads)
    from imaginenav.agents.imaginenav import body_pose_of
    from imaginenav.compose.build import build_agent, build_env, seed_everything
    from imaginenav.compose.config import ComponentSpec, RunConfig
    from imaginenav.core.observations import views_from_observations
    from imaginenav.core.protocols import Option
    from imaginenav.core.types import Action
    from imaginenav.proposers.where2imagine import Where2ImagineProposer, default_checkpoint_path
    from imaginenav.where2imagine.model import DEFAULT_INPUT_SIZE

    dataset = args.dataset
    if dataset is None:
        from imaginenav.world.dataset import make_dataset

        dataset = str(tmp / "houses")
        make_dataset(
            Path(dataset), split=args.split, num_houses=args.houses, episodes_per_house=3, seed=args.seed, progress=False
        )

    checkpoint = Path(args.checkpoint) if args.checkpoint else default_checkpoint_path()
    if checkpoint.is_file():
        proposer_note = f"trained checkpoint {checkpoint}"
    else:
        proposer_note = (
            f"no Where2Imagine checkpoint at {checkpoint}: a freshly initialised resnet18 at "
            f"{DEFAULT_INPUT_SIZE} px (untrained; same compute, meaningless waypoints)"
        )
        checkpoint = _fresh_checkpoint(tmp, DEFAULT_INPUT_SIZE)
    logger.info("proposer: %s", proposer_note)

    config = RunConfig(
        dataset_root=dataset,
        split=args.split,
        seed=args.seed,
        proposer=ComponentSpec("where2imagine", {"checkpoint": str(checkpoint)}),
        synthesizer=ComponentSpec("warp"),
        planner=ComponentSpec("semantic"),
        detector=ComponentSpec("semantic"),
        controller=ComponentSpec("geometric"),
    )
    seed_everything(args.seed)
    env = build_env(config)
    spec = env.camera_spec
    episodes = [str(e.episode_id) for e in env.episodes]
    episode_index = 0
    obs = env.reset(episode_id=episodes[episode_index])
    agent = build_agent(config, env, target_name=env.current_episode.object_category)
    proposer, synthesizer, planner = agent.proposer, agent.synthesizer, agent.planner
    detector, controller = agent.detector, agent.controller

    timings: dict[str, list[float]] = {stage: [] for stage in STAGES}
    panoramas: list[list] = []
    panorama_targets: list[str] = []
    next_action = Action.TURN_LEFT
    for cycle in range(args.warmup + args.cycles):
        if env.episode_over:
            episode_index = (episode_index + 1) % len(episodes)
            obs = env.reset(episode_id=episodes[episode_index])
            next_action = Action.TURN_LEFT
        target = env.current_episode.object_category
        t0 = time.perf_counter()
        obs = env.step(next_action)
        views = views_from_observations(obs, spec)
        t1 = time.perf_counter()
        detector.detect(target, views)
        t2 = time.perf_counter()
        poses = [proposal.pose for proposal in proposer.propose(views)]
        t3 = time.perf_counter()
        imagined = synthesizer.imagine_batch(views, poses)
        t4 = time.perf_counter()
        options = [
            Option(view=image, pose=body_pose_of(view, pose), label=str(i + 1))
            for i, (view, pose, image) in enumerate(zip(views, poses, imagined))
        ]
        t5 = time.perf_counter()
        decision = planner.choose(target, options)
        t6 = time.perf_counter()
        controller.reset(options[decision.choice].pose, obs)
        action = controller.act(obs)
        t7 = time.perf_counter()
        next_action = Action.TURN_LEFT if action is None else action
        if cycle < args.warmup:
            continue
        for stage, seconds in zip(STAGES, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t6 - t5, t7 - t6)):
            timings[stage].append(seconds)
        if len(panoramas) < args.size_panoramas:
            panoramas.append(views)
            panorama_targets.append(target)
    num_views = len(views)
    view_shape = list(views[0].rgb.shape)
    category_table = dict(env.category_table)
    env.close()
    comparison = {}
    if args.baseline != "none":
        inputs = _save_panoramas(tmp / "panoramas.npz", panoramas, panorama_targets, category_table, spec.camera_height)
        comparison = _compare_with_baseline(args, inputs, checkpoint)

    stage_ms = {stage: _median_ms(samples) for stage, samples in timings.items()}
    # The spread, since a shared machine makes some cycles much slower than the median.
    stage_p90_ms = {stage: round(float(np.percentile(samples, 90)) * 1000.0, 2) for stage, samples in timings.items()}
    total_ms = round(sum(stage_ms[s] for s in TOTAL_STAGES), 2)
    per_cycle_total = [sum(timings[s][i] for s in TOTAL_STAGES) for i in range(args.cycles)]

    # The proposer alone at several input sizes, on the same panoramas; the sizes take turns in
    # each repeat, so that a change in the machine's load hits them alike.
    sized = {
        size: Where2ImagineProposer(checkpoint=_fresh_checkpoint(tmp, size), camera_height=spec.camera_height)
        for size in args.sizes
    }
    for one in sized.values():
        for views in panoramas[:2]:  # warm-up
            one.propose(views)
    forward: dict[int, list[float]] = {size: [] for size in args.sizes}
    propose: dict[int, list[float]] = {size: [] for size in args.sizes}
    for k in range(args.size_repeats):
        views = panoramas[k % len(panoramas)]
        for size, one in sized.items():
            t0 = time.perf_counter()
            one.predict(views)
            t1 = time.perf_counter()
            one.propose(views)
            t2 = time.perf_counter()
            forward[size].append(t1 - t0)
            propose[size].append(t2 - t1)
    by_size = {
        str(size): {"predict_ms": _median_ms(forward[size]), "propose_ms": _median_ms(propose[size])} for size in args.sizes
    }

    return {
        **comparison,
        "stage_ms": stage_ms,
        "stage_p90_ms": stage_p90_ms,
        "total_ms": total_ms,
        "total_stages": list(TOTAL_STAGES),
        "cycle_total_median_ms": _median_ms(per_cycle_total),
        "target_total_ms": TARGET_TOTAL_MS,
        "meets_target": total_ms <= TARGET_TOTAL_MS,
        "proposer_by_input_size_ms": by_size,
        "proposer_input_size": int(proposer.input_size),
        "proposer": proposer_note,
        "proposer_fresh": not proposer_note.startswith("trained"),
        "components": {
            "proposer": "where2imagine",
            "synthesizer": "warp",
            "planner": "semantic",
            "detector": "semantic",
            "controller": "geometric",
        },
        "views_per_panorama": num_views,
        "view_shape": view_shape,
        "cycles": args.cycles,
        "warmup": args.warmup,
        "threads": args.threads,
        "torch_threads": torch.get_num_threads(),
        "numpy": np.__version__,
        "torch": torch.__version__,
    }


def _save_panoramas(path: Path, panoramas: list, targets: list[str], table: dict[str, int], camera_height: float) -> Path:
    """The recorded panoramas as plain arrays, for ``cycle_replay.py`` (see its docstring)."""
    import numpy as np

    intr = panoramas[0][0].intrinsics
    np.savez(
        path,
        rgb=np.array([[v.rgb for v in views] for views in panoramas]),
        depth=np.array([[v.depth for v in views] for views in panoramas]),
        semantic=np.array([[v.semantic for v in views] for views in panoramas]),
        category=np.array([[v.category for v in views] for views in panoramas]),
        camera_to_world=np.array([[v.camera_to_world for v in views] for views in panoramas]),
        heading_offset=np.array([[v.heading_offset for v in views] for views in panoramas]),
        intrinsics=np.array([intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy], dtype=float),
        depth_range=np.array(panoramas[0][0].depth_range, dtype=float),
        camera_height=np.array(camera_height),
        category_names=np.array(list(table)),
        category_ids=np.array(list(table.values())),
        targets=np.array(targets),
    )
    return path


def _replay(args: argparse.Namespace, inputs: Path, checkpoint: Path, src: Path) -> dict:
    """``cycle_replay.py`` in a child process with ``src`` (a checkout's ``src``) on ``PYTHONPATH``."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    command = [sys.executable, str(REPLAY_SCRIPT), str(inputs), "--checkpoint", str(checkpoint)]
    command += ["--cycles", str(args.compare_cycles), "--warmup", str(args.warmup), "--threads", str(args.threads)]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"cycle_replay.py with {src} failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _compare_with_baseline(args: argparse.Namespace, inputs: Path, checkpoint: Path) -> dict:
    """Baseline and this code replaying the same panoramas, alternately, ``--compare-rounds`` each."""
    baseline_src = Path(args.baseline) / "src"
    if not (baseline_src / "imaginenav").is_dir():
        raise SystemExit(
            f"no pinned baseline checkout at {args.baseline} (expected {baseline_src}/imaginenav); --baseline none skips it"
        )
    ours_src = Path(__file__).resolve().parents[1] / "src"
    rounds: dict[str, list[dict]] = {"baseline": [], "ours": []}
    for _ in range(args.compare_rounds):
        rounds["baseline"].append(_replay(args, inputs, checkpoint, baseline_src))
        rounds["ours"].append(_replay(args, inputs, checkpoint, ours_src))

    def summary(side: list[dict]) -> dict:
        return {
            "total_ms": round(statistics.median(r["total_ms"] for r in side), 2),
            "stage_ms": {s: round(statistics.median(r["stage_ms"][s] for r in side), 2) for s in TOTAL_STAGES},
            "round_totals_ms": [r["total_ms"] for r in side],
        }

    baseline, ours = summary(rounds["baseline"]), summary(rounds["ours"])
    return {
        "baseline_total_ms": baseline["total_ms"],
        "replay_total_ms": ours["total_ms"],
        "speedup_vs_baseline": round(baseline["total_ms"] / ours["total_ms"], 2),
        "target_speedup": TARGET_SPEEDUP,
        "meets_speedup_target": baseline["total_ms"] / ours["total_ms"] >= TARGET_SPEEDUP,
        "baseline_stage_ms": baseline["stage_ms"],
        "replay_stage_ms": ours["stage_ms"],
        "baseline_round_totals_ms": baseline["round_totals_ms"],
        "replay_round_totals_ms": ours["round_totals_ms"],
        "choices_agree": rounds["baseline"][0]["choices"] == rounds["ours"][0]["choices"],
        "baseline_code": rounds["baseline"][0]["code"],
        "compare_cycles": args.compare_cycles,
        "compare_rounds": args.compare_rounds,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2, help="threads for torch, OpenMP, BLAS and llvmpipe")
    parser.add_argument("--cycles", type=int, default=30, help="timed planning cycles (median taken)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed cycles first")
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 96, 128], help="proposer input sizes to time")
    parser.add_argument("--size-repeats", type=int, default=15, help="timings per proposer input size (median taken)")
    parser.add_argument("--size-panoramas", type=int, default=5, help="recorded panoramas the size sweep cycles over")
    parser.add_argument("--checkpoint", default=None, help="a Where2Imagine checkpoint (default: the shipped one)")
    parser.add_argument("--dataset", default=None, help="an existing built-in dataset root (default: a small one in a temp dir)")
    parser.add_argument("--split", default="val")
    parser.add_argument("--houses", type=int, default=2, help="houses of the temporary dataset")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="the pinned baseline checkout ('none': skip the comparison)")
    parser.add_argument("--compare-cycles", type=int, default=20, help="replayed cycles per side and round (median taken)")
    parser.add_argument("--compare-rounds", type=int, default=2, help="alternating rounds of baseline and this code")
    args = parser.parse_args(argv)
    if args.threads < 1 or args.cycles < 1:
        parser.error("--threads and --cycles must be positive")
    # Before numpy, torch or an EGL context exist in this process: they read these once.
    for name in THREAD_ENV_VARS:
        os.environ[name] = str(args.threads)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("imaginenav").setLevel(logging.WARNING)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="planning_cycle_") as tmp:
        result = run(args, Path(tmp))
    result["load_average_before"] = [round(v, 2) for v in load_before]
    result["load_average_after"] = [round(v, 2) for v in os.getloadavg()]
    result["cpu_count"] = os.cpu_count()

    print(f"proposer: {result['proposer']}")
    print(
        f"one planning cycle, {result['views_per_panorama']} views of {result['view_shape'][1]}x"
        f"{result['view_shape'][0]}, {args.threads} thread(s), median of {args.cycles}:"
    )
    for stage in STAGES:
        mark = " *" if stage in TOTAL_STAGES else ""
        print(f"  {stage:<12} {result['stage_ms'][stage]:8.1f} ms  (p90 {result['stage_p90_ms'][stage]:7.1f}){mark}")
    print(
        f"  total (*)    {result['total_ms']:8.1f} ms   target {TARGET_TOTAL_MS:.0f} ms: "
        f"{'met' if result['meets_target'] else 'NOT met'}"
    )
    if "speedup_vs_baseline" in result:
        print(
            f"same panoramas replayed, proposals + imagination + planner: baseline {result['baseline_total_ms']:.1f} ms "
            f"{result['baseline_stage_ms']}, this code {result['replay_total_ms']:.1f} ms {result['replay_stage_ms']}: "
            f"speedup {result['speedup_vs_baseline']:.2f} (target {TARGET_SPEEDUP:.0f}; choices agree: {result['choices_agree']})"
        )
    print("proposer by input size (predict = network only, propose = with resize and pull-back):")
    for size, row in result["proposer_by_input_size_ms"].items():
        print(f"  {size:>4} px   predict {row['predict_ms']:7.1f} ms   propose {row['propose_ms']:7.1f} ms")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
