"""The geometric point-goal controller's ``act``: milliseconds per step, new code against the pinned baseline.

One recorded observation sequence per image size, replayed through both controllers: a built-in
house (made in a temporary folder), the default six-camera rig, and ``--subgoals`` sub-goals 1.5 to
3 m away (geodesic), each driven by an oracle (the house's shortest path, turn-or-forward steering,
so that the recording depends on neither controller). Every step's six depth images, gps and compass
are recorded. The replay resets the controller with each sub-goal on its first observation (as the
agent does after a panorama) and calls ``act`` on every recorded observation of that sub-goal; the
actions it returns are not executed (open loop), so both sides see the same inputs.

Arms, each a child process (single-threaded numpy; ``--rounds`` rounds, the order flipping):
``new`` (this checkout, ``sensing="forward"``: camera 0 per act, the rig at reset), ``new_rig``
(this checkout, ``sensing="rig"``: every camera every act, the incremental plan only) and
``baseline`` (the pinned commit's controller, ``PYTHONPATH=--baseline-src``: every camera every
act, full rebuild). Figures: ``act_ms`` (mean over the acts that returned an action),
``step_ms`` (reset and every act of the sub-goals, per returned action: what a driving step costs
the agent, the panorama's integration included), and ``speedup`` (baseline/new, of ``step_ms``).
``--profile`` prints the new arm's cProfile breakdown.

    .venv/bin/python benchmarks/controller_speed.py                 # ~2 min
    .venv/bin/python benchmarks/controller_speed.py --sizes 128 --rounds 1 --profile
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

logger = logging.getLogger("controller_speed")

REPO = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE_SRC = "/work/wt-baseline/src"
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "LP_NUM_THREADS")
ARMS = {"new": (None, "forward"), "new_rig": (None, "rig"), "baseline": ("baseline", None)}
"""Arm name -> (which source tree, the sensing option; None: the baseline has none)."""


# -- recording (this checkout's env and world) ---------------------------------------------------


def record(dataset: Path, size: int, subgoals: int, seed: int, out: Path) -> dict[str, Any]:
    """Drive ``subgoals`` oracle sub-goals in the dataset's first episode; save the observations to ``out``."""
    import numpy as np

    from imaginenav.core.geometry import relative_pose
    from imaginenav.core.observations import camera_key
    from imaginenav.core.types import Action
    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv
    from imaginenav.world.config import SensorConfig, SimConfig

    sensor = SensorConfig(width=size, height=size, rig_headings_deg=SensorConfig.panorama_headings(6))
    env = BuiltinNavEnv(BuiltinEnvConfig(dataset_root=str(dataset), split="val", sim=SimConfig(sensor=sensor), semantic=False))
    spec = env.camera_spec
    rng = np.random.default_rng(seed)
    depths, gps, compass, starts, goals = [], [], [], [], []

    def keep(obs) -> None:
        depths.append(np.stack([np.asarray(obs[camera_key("depth", k)], np.float32)[..., 0] for k in range(6)]))
        gps.append(np.asarray(obs["gps"], np.float32))
        compass.append(np.asarray(obs["compass"], np.float32))

    try:
        obs = env.reset()
        grid = env.scene.grid
        nav = np.argwhere(grid.largest_component_mask)
        for _ in range(subgoals):
            state = env.agent_state
            for _try in range(500):
                goal_world = grid.cell_to_world(nav[rng.integers(len(nav))])
                if 1.5 <= grid.geodesic_distance(state.position, goal_world) <= 3.0:
                    break
            else:
                raise RuntimeError("no sub-goal 1.5-3 m away found")
            rel = relative_pose(state.position, state.yaw, goal_world, state.yaw)
            starts.append(len(depths))
            goals.append((rel.dx, rel.dy))
            keep(obs)
            for _step in range(40):
                state = env.agent_state
                if math.hypot(*(state.position - goal_world)[[0, 2]]) <= 0.25 or env.episode_over:
                    break
                path = grid.shortest_path(state.position, goal_world)
                target = path[1] if len(path) > 1 else goal_world
                to = relative_pose(state.position, state.yaw, target, state.yaw)
                bearing = math.atan2(-to.dx, to.dy)
                if abs(bearing) > math.radians(15):
                    action = Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT
                else:
                    action = Action.MOVE_FORWARD
                obs = env.step(action)
                keep(obs)
    finally:
        env.close()
    intr = spec.intrinsics
    np.savez(
        out,
        depth=np.stack(depths),
        gps=np.stack(gps),
        compass=np.stack(compass),
        starts=np.array(starts + [len(depths)]),
        goals=np.array(goals),
        intrinsics=np.array([intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy]),
        camera=np.array([spec.camera_height, spec.min_depth, spec.max_depth]),
        headings=np.array(spec.rig_headings),
    )
    return {"steps": len(depths), "subgoals": len(goals)}


# -- replay (runs in a child process, on whichever source tree PYTHONPATH names) -----------------


def replay(path: Path, sensing: str | None, profile: bool) -> dict[str, Any]:
    """Reset and act through the recording with a fresh controller; timings in ms."""
    import numpy as np

    from imaginenav.controllers.geometric import GeometricController, GeometricControllerConfig
    from imaginenav.core.geometry import RelativePose
    from imaginenav.core.observations import CameraSpec
    from imaginenav.core.types import Intrinsics

    data = np.load(path)
    w, h, fx, fy, cx, cy = data["intrinsics"]
    camera_height, min_depth, max_depth = (float(v) for v in data["camera"])
    spec = CameraSpec(
        intrinsics=Intrinsics(width=int(w), height=int(h), fx=float(fx), fy=float(fy), cx=float(cx), cy=float(cy)),
        camera_height=camera_height,
        min_depth=min_depth,
        max_depth=max_depth,
        rig_headings=tuple(float(v) for v in data["headings"]),
    )
    depth, gps, compass = data["depth"], data["gps"], data["compass"]
    observations = []
    for t in range(len(depth)):
        obs: dict[str, Any] = {"gps": gps[t], "compass": compass[t]}
        for k in range(depth.shape[1]):
            obs["depth" if k == 0 else f"depth_{k}"] = depth[t, k][..., None]
        observations.append(obs)
    config = GeometricControllerConfig() if sensing is None else GeometricControllerConfig(sensing=sensing)
    controller = GeometricController(config, camera_spec=spec)
    starts, goals = data["starts"], data["goals"]

    def run() -> dict[str, Any]:
        act_s, reset_s, acts, statuses, searches = 0.0, 0.0, 0, [], 0
        for i, (dx, dy) in enumerate(goals):
            sequence = observations[starts[i] : starts[i + 1]]
            acts_before = acts
            t0 = time.perf_counter()
            controller.reset(RelativePose(float(dx), float(dy)), sequence[0])
            reset_s += time.perf_counter() - t0
            for obs in sequence:
                t0 = time.perf_counter()
                action = controller.act(obs)
                elapsed = time.perf_counter() - t0
                if action is None:
                    break
                act_s += elapsed
                acts += 1
            statuses.append(controller.status)
            planner = getattr(controller, "planner", None)  # the baseline searches on every act
            searches += acts - acts_before if planner is None else planner.searches
        return {
            "act_ms": 1000.0 * act_s / max(acts, 1),
            "step_ms": 1000.0 * (act_s + reset_s) / max(acts, 1),
            "reset_ms": 1000.0 * reset_s / len(goals),
            "acts": acts,
            "statuses": statuses,
            "searches": searches,
        }

    if not profile:
        return run()
    import cProfile
    import io
    import pstats

    profiler = cProfile.Profile()
    result = profiler.runcall(run)
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("cumulative").print_stats(25)
    result["profile"] = stream.getvalue()
    return result


def replay_in_child(recording: Path, arm: str, baseline_src: str, profile: bool) -> dict[str, Any]:
    tree, sensing = ARMS[arm]
    env = dict(os.environ, PYTHONPATH=baseline_src if tree == "baseline" else str(REPO / "src"))
    env.update({var: "1" for var in THREAD_VARS})
    command = [sys.executable, str(Path(__file__).resolve()), "--replay", str(recording)]
    if sensing is not None:
        command += ["--sensing", sensing]
    if profile:
        command.append("--profile")
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{arm} replay failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256], help="image sizes (square)")
    parser.add_argument("--subgoals", type=int, default=6, help="sub-goals per recording")
    parser.add_argument("--rounds", type=int, default=2, help="replays per arm and size (the order flips each round)")
    parser.add_argument("--seed", type=int, default=0, help="house and sub-goal seed")
    parser.add_argument("--baseline-src", default=DEFAULT_BASELINE_SRC, help="the pinned baseline's src folder")
    parser.add_argument(
        "--dataset", type=Path, default=None, help="an existing built-in dataset (val split) instead of a new one"
    )
    parser.add_argument("--profile", action="store_true", help="print the new arm's cProfile breakdown (first round)")
    parser.add_argument("--replay", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--sensing", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.replay is not None:  # child process
        result = replay(args.replay, args.sensing, args.profile)
        print(json.dumps(result))
        return 0

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    load_before = os.getloadavg()
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        dataset = args.dataset
        if dataset is None:
            from imaginenav.world.dataset import make_dataset

            dataset = Path(tmp) / "data"
            make_dataset(dataset, split="val", num_houses=1, episodes_per_house=1, seed=args.seed, progress=False)
        for size in args.sizes:
            recording = Path(tmp) / f"record_{size}.npz"
            info = record(dataset, size, args.subgoals, args.seed, recording)
            logger.info("%d px: recorded %d steps over %d sub-goals", size, info["steps"], info["subgoals"])
            per_arm: dict[str, list[dict[str, Any]]] = {arm: [] for arm in ARMS}
            for r in range(args.rounds):
                order = list(ARMS) if r % 2 == 0 else list(reversed(ARMS))
                for arm in order:
                    out = replay_in_child(recording, arm, args.baseline_src, args.profile and r == 0 and arm == "new")
                    if "profile" in out:
                        logger.info("cProfile, new arm, %d px:\n%s", size, out.pop("profile"))
                    per_arm[arm].append(out)
            summary: dict[str, Any] = {"steps_recorded": info["steps"]}
            for arm, runs in per_arm.items():
                summary[arm] = {
                    "act_ms": round(min(run["act_ms"] for run in runs), 2),
                    "step_ms": round(min(run["step_ms"] for run in runs), 2),
                    "reset_ms": round(min(run["reset_ms"] for run in runs), 2),
                    "acts": runs[0]["acts"],
                    "searches": runs[0]["searches"],
                    "reached": runs[0]["statuses"].count("reached"),
                }
                logger.info(
                    "%d px %-8s act %6.2f ms  step (reset included) %6.2f ms  reset %6.2f ms  acts %d  reached %d/%d",
                    size,
                    arm,
                    summary[arm]["act_ms"],
                    summary[arm]["step_ms"],
                    summary[arm]["reset_ms"],
                    summary[arm]["acts"],
                    summary[arm]["reached"],
                    len(runs[0]["statuses"]),
                )
            summary["speedup"] = round(summary["baseline"]["step_ms"] / summary["new"]["step_ms"], 2)
            summary["speedup_act"] = round(summary["baseline"]["act_ms"] / summary["new"]["act_ms"], 2)
            summary["speedup_rig"] = round(summary["baseline"]["step_ms"] / summary["new_rig"]["step_ms"], 2)
            results[str(size)] = summary
    print(
        json.dumps(
            {
                "sizes": results,
                "ms_per_act": {size: r["new"]["act_ms"] for size, r in results.items()},
                "baseline_ms_per_act": {size: r["baseline"]["act_ms"] for size, r in results.items()},
                "speedup": {size: r["speedup"] for size, r in results.items()},
                "rounds": args.rounds,
                "threads": 1,
                "load_avg_before": [round(v, 2) for v in load_before],
                "load_avg_after": [round(v, 2) for v in os.getloadavg()],
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
