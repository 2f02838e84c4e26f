"""Replay recorded panoramas through proposals + imagination + planner, in whatever code is importable.

Usage (``planning_cycle.py`` runs it, once with the pinned baseline's ``src`` on ``PYTHONPATH`` and
once with this checkout's, so that both sides time the same inputs in the same way)::

    PYTHONPATH=/path/to/src .venv/bin/python benchmarks/cycle_replay.py PANORAMAS.npz --checkpoint W.safetensors

``PANORAMAS.npz`` (written by ``planning_cycle.py``): ``rgb`` (P, V, H, W, 3), ``depth``, ``semantic``,
``category`` (P, V, H, W), ``camera_to_world`` (P, V, 4, 4), ``heading_offset`` (P, V), ``intrinsics``
(width, height, fx, fy, cx, cy), ``depth_range``, ``camera_height``, ``category_names`` and
``category_ids``, ``targets`` (P,). Each cycle takes panorama ``cycle % P``. Only API that the pinned
baseline (62f3fac) and this code share is used: ``Where2ImagineProposer(checkpoint=, camera_height=)``,
``WarpSynthesizer()``, ``SemanticPlanner(category_table=)``, ``Option``, ``View``, ``Intrinsics``.

Thread limits are set from ``--threads`` before numpy or torch load. The last line is one JSON
object: per-stage medians (``stage_ms``), ``total_ms`` (their sum) and the cycle total's median.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any

STAGES = ("proposals", "imagination", "planner")
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS", "NUMEXPR_NUM_THREADS")
"""Spelled out (not imported from ``imaginenav.core.threads``): the baseline has no such module."""


def replay(path: str, checkpoint: str, cycles: int, warmup: int, threads: int) -> dict:
    import numpy as np
    import torch

    torch.set_num_threads(threads)
    import imaginenav
    from imaginenav.core.protocols import Option
    from imaginenav.core.types import Intrinsics, View
    from imaginenav.planners.semantic import SemanticPlanner
    from imaginenav.proposers.where2imagine import Where2ImagineProposer
    from imaginenav.synthesizers.warp import WarpSynthesizer

    data = np.load(path)
    width, height, fx, fy, cx, cy = data["intrinsics"].tolist()
    intrinsics = Intrinsics(int(width), int(height), fx, fy, cx, cy)
    depth_range = tuple(float(v) for v in data["depth_range"])
    panoramas = [
        [
            View(
                rgb=data["rgb"][p, k],
                depth=data["depth"][p, k],
                intrinsics=intrinsics,
                camera_to_world=data["camera_to_world"][p, k],
                semantic=data["semantic"][p, k],
                category=data["category"][p, k],
                depth_range=depth_range,  # type: ignore[arg-type]
                heading_offset=float(data["heading_offset"][p, k]),
            )
            for k in range(data["rgb"].shape[1])
        ]
        for p in range(data["rgb"].shape[0])
    ]
    targets = [str(t) for t in data["targets"]]
    table = {str(name): int(i) for name, i in zip(data["category_names"], data["category_ids"])}
    proposer = Where2ImagineProposer(checkpoint=checkpoint, camera_height=float(data["camera_height"]))
    synthesizer = WarpSynthesizer()
    planner = SemanticPlanner(category_table=table)

    timings: dict[str, list[float]] = {stage: [] for stage in STAGES}
    choices = []
    for cycle in range(warmup + cycles):
        views, target = panoramas[cycle % len(panoramas)], targets[cycle % len(panoramas)]
        t0 = time.perf_counter()
        # The baseline returns poses, this code ``Proposal`` s (a pose and whether it was pulled back).
        poses: list[Any] = [getattr(p, "pose", p) for p in proposer.propose(views)]
        t1 = time.perf_counter()
        imagined = synthesizer.imagine_batch(views, poses)
        t2 = time.perf_counter()
        options = [Option(view=image, pose=pose, label=str(i + 1)) for i, (pose, image) in enumerate(zip(poses, imagined))]
        t3 = time.perf_counter()
        decision = planner.choose(target, options)
        t4 = time.perf_counter()
        if cycle < warmup:
            continue
        choices.append(int(decision.choice))
        for stage, seconds in zip(STAGES, (t1 - t0, t2 - t1, t4 - t3)):
            timings[stage].append(seconds)
    stage_ms = {stage: round(statistics.median(samples) * 1000.0, 2) for stage, samples in timings.items()}
    per_cycle = [sum(timings[s][i] for s in STAGES) for i in range(cycles)]
    return {
        "stage_ms": stage_ms,
        "total_ms": round(sum(stage_ms.values()), 2),
        "cycle_total_median_ms": round(statistics.median(per_cycle) * 1000.0, 2),
        "choices": choices,
        "code": os.path.dirname(os.path.dirname(os.path.abspath(imaginenav.__file__))),
        "torch_threads": torch.get_num_threads(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("panoramas", help="the .npz written by planning_cycle.py")
    parser.add_argument("--checkpoint", required=True, help="the Where2Imagine checkpoint both sides load")
    parser.add_argument("--cycles", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    for name in _THREAD_VARIABLES:  # before numpy or torch load
        os.environ[name] = str(args.threads)
    result = replay(args.panoramas, args.checkpoint, args.cycles, args.warmup, args.threads)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
