"""Simulator speed: env steps per second of the built-in world and of Farama's Miniworld, one thread.

Usage::

    .venv/bin/python benchmarks/sim_speed.py                      # 128 and 256 px, 5 houses, 2 rounds
    .venv/bin/python benchmarks/sim_speed.py --sizes 256 --steps 1500 --rounds 3
    .venv/bin/python benchmarks/sim_speed.py --dataset data/builtin --split val

What it measures: ``BuiltinNavEnv`` with one camera, rendering RGB, depth and the semantic (instance
and category id) channels on every step (the env's observation is a ``LazyObservation`` that renders
on first read, so each timed step reads the forward camera's ``rgb``, ``depth``, ``semantic`` and
``category`` entries; ``env.step`` alone would render nothing), against ``MiniWorld-FourRooms-v0`` (``env.step``, which
renders its RGB observation, plus ``env.unwrapped.render_depth()`` on every step), at the same
square resolutions. Our env walks default houses from ``--houses`` seeds (a dataset made in a
temporary folder unless ``--dataset`` is given), ``--steps / --houses`` steps in each; both envs are
driven by the same random walk (mostly forward, turning away after a blocked step, a random turn
now and then), and reset when an episode ends (that reset is timed; loading a house is not).

Each measurement runs in its own child process with one thread for everything (OMP, MKL,
OpenBLAS, numexpr and Mesa's llvmpipe rasteriser: ``LP_NUM_THREADS=1``), set in its environment
before numpy or any GL library loads; ours and Miniworld alternate within each round and the
order flips between rounds, so that a change in the machine's load hits both. The figure per
env is total steps over total timed seconds across rounds; ``ratio`` is ours / Miniworld per size.

Miniworld runs headless through pyglet's EGL (``pyglet.options['headless'] = True`` before
importing it); on this machine that is Mesa llvmpipe, the same CPU rasteriser our renderer gets.
Note that Miniworld's stock observation framebuffer is 4x multisampled (it asks for 8, llvmpipe
gives 4) RGBA32F: we time it as shipped.

The last line of output is one JSON object with every figure.
"""

from __future__ import annotations

import os
import sys

# One thread for every library that reads these, before numpy or a GL library is imported (the
# child processes inherit them; the parent does no timed work).
from imaginenav.core.threads import THREAD_ENV_VARS  # noqa: E402

for _name in THREAD_ENV_VARS:
    os.environ[_name] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

logger = logging.getLogger("sim_speed")

TARGET_RATIO_256 = 6.0
"""The issue's target: at least this many times Miniworld's steps/s at 256x256."""
WARMUP_STEPS = 10
"""Untimed steps after a house is loaded (shader compile, first allocations)."""
MINIWORLD_ENV_ID = "MiniWorld-FourRooms-v0"
FORWARD_CAMERA_KEYS = ("rgb", "depth", "semantic", "category")
"""The forward camera's entries read on every step of ours (what renders them)."""


class RandomWalk:
    """Mostly forward; after a blocked step it turns 1-3 times one way; else a random turn at
    ``turn_prob``. Emits "forward" / "left" / "right"; each env maps these to its action ids."""

    def __init__(self, seed: int, turn_prob: float = 0.15) -> None:
        import numpy as np

        self.rng = np.random.default_rng(seed)
        self.turn_prob = turn_prob
        self._queued: list[str] = []

    def next(self, blocked: bool) -> str:
        if blocked and not self._queued:
            side = "left" if self.rng.random() < 0.5 else "right"
            self._queued = [side] * int(self.rng.integers(1, 4))
        if self._queued:
            return self._queued.pop()
        if self.rng.random() < self.turn_prob:
            return "left" if self.rng.random() < 0.5 else "right"
        return "forward"


class _Timed:
    """Wraps a callable and adds up the seconds spent in it."""

    def __init__(self, fn) -> None:
        self.fn = fn
        self.seconds = 0.0
        self.calls = 0

    def __call__(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1


# ------------------------------------------------------------------------------------ workers
def measure_ours(dataset_root: str, split: str, size: int, steps: int, seed: int) -> dict:
    """Steps/s of BuiltinNavEnv (one camera, rgb + depth + semantic) over every house of the split."""
    import numpy as np

    from imaginenav.core.types import Action
    from imaginenav.envs.builtin import BuiltinEnvConfig, BuiltinNavEnv
    from imaginenav.world.config import SensorConfig, SimConfig

    sim = SimConfig(sensor=SensorConfig(width=size, height=size, rig_headings_deg=(0.0,)))
    env = BuiltinNavEnv(BuiltinEnvConfig(dataset_root=dataset_root, split=split, sim=sim, semantic=True))
    first_episode: dict[str, str] = {}
    for episode in env.episodes:
        first_episode.setdefault(episode.scene_id, str(episode.episode_id))
    houses = list(first_episode.items())
    per_house = max(1, steps // len(houses))
    actions = {"forward": Action.MOVE_FORWARD, "left": Action.TURN_LEFT, "right": Action.TURN_RIGHT}
    walk = RandomWalk(seed)
    timed_steps = resets = 0
    seconds = render_s = try_step_s = env_step_s = reset_s = 0.0
    triangles = []
    for scene_id, episode_id in houses:
        env.reset(episode_id=episode_id)  # loads the house and makes its renderer: not timed
        scene = env.scene
        triangles.append(scene.renderer.num_triangles)
        render = _Timed(scene.renderer.render)
        try_step = _Timed(scene.grid.try_step)
        scene.renderer.render = render  # instance attributes: the renderer's code is untouched
        scene.grid.try_step = try_step
        blocked = False
        try:
            for _ in range(WARMUP_STEPS):
                move = walk.next(False)
                obs = env.step(actions[move])
                for key in FORWARD_CAMERA_KEYS:
                    obs[key]
            render.seconds = try_step.seconds = 0.0
            start = time.perf_counter()
            for _ in range(per_house):
                before = env.agent_state.position.copy()
                move = walk.next(blocked)
                t0 = time.perf_counter()
                obs = env.step(actions[move])
                for key in FORWARD_CAMERA_KEYS:
                    obs[key]
                t1 = time.perf_counter()
                env_step_s += t1 - t0
                blocked = move == "forward" and float(np.linalg.norm(env.agent_state.position - before)) < 1e-6
                if env.episode_over:
                    obs = env.reset(episode_id=episode_id)
                    for key in FORWARD_CAMERA_KEYS:
                        obs[key]
                    reset_s += time.perf_counter() - t1
                    resets += 1
            seconds += time.perf_counter() - start
        finally:
            del scene.renderer.render, scene.grid.try_step
        timed_steps += per_house
        render_s += render.seconds
        try_step_s += try_step.seconds
        logger.debug("%s: %d steps, %d triangles", scene_id, per_house, triangles[-1])
    env.close()
    ms = 1000.0 / timed_steps
    return {
        "steps": timed_steps,
        "seconds": seconds,
        "resets": resets,
        "houses": [s for s, _ in houses],
        "triangles": triangles,
        "breakdown_ms_per_step": {
            "render": render_s * ms,
            "navgrid_try_step": try_step_s * ms,
            "obs_and_step_rest": (env_step_s - render_s - try_step_s) * ms,
            "reset": reset_s * ms,
            "loop_overhead": (seconds - env_step_s - reset_s) * ms,
        },
    }


def measure_miniworld(size: int, steps: int, seed: int) -> dict:
    """Steps/s of Miniworld FourRooms: ``step`` (renders RGB) plus ``render_depth()`` every step."""
    import numpy as np
    import pyglet

    pyglet.options["headless"] = True  # EGL, no X display; must precede importing miniworld
    import gymnasium as gym
    import miniworld  # noqa: F401  (registers the MiniWorld-* ids)

    env = gym.make(MINIWORLD_ENV_ID, obs_width=size, obs_height=size)
    base = env.unwrapped
    actions = {"forward": base.actions.move_forward, "left": base.actions.turn_left, "right": base.actions.turn_right}
    env.reset(seed=seed)
    walk = RandomWalk(seed)
    blocked = False
    step_s = depth_s = reset_s = 0.0
    resets = 0
    depth_shape = None
    for k in range(WARMUP_STEPS + steps):
        if k == WARMUP_STEPS:
            start = time.perf_counter()
            step_s = depth_s = reset_s = 0.0
            resets = 0
        before = np.array(base.agent.pos, dtype=float)
        move = walk.next(blocked)
        t0 = time.perf_counter()
        obs, _, terminated, truncated, _ = env.step(actions[move])
        t1 = time.perf_counter()
        depth = base.render_depth()
        t2 = time.perf_counter()
        step_s += t1 - t0
        depth_s += t2 - t1
        depth_shape = depth.shape
        blocked = move == "forward" and float(np.linalg.norm(np.array(base.agent.pos, dtype=float) - before)) < 1e-6
        if terminated or truncated:
            env.reset()
            reset_s += time.perf_counter() - t2
            resets += 1
    seconds = time.perf_counter() - start
    renderer = ""
    try:
        from pyglet import gl

        renderer = f"{gl.gl_info.get_renderer()} / GL {gl.gl_info.get_version()}"
    except Exception:  # only informative
        pass
    env.close()
    ms = 1000.0 / steps
    return {
        "steps": steps,
        "seconds": seconds,
        "resets": resets,
        "obs_shape": list(obs.shape),
        "depth_shape": list(depth_shape),
        "gl_renderer": renderer,
        "breakdown_ms_per_step": {
            "step_with_rgb_render": step_s * ms,
            "render_depth": depth_s * ms,
            "reset": reset_s * ms,
            "loop_overhead": (seconds - step_s - depth_s - reset_s) * ms,
        },
    }


def _worker_main(args: argparse.Namespace) -> int:
    if args.worker == "ours":
        out = measure_ours(args.dataset, args.split, args.size, args.steps, args.seed)
    else:
        out = measure_miniworld(args.size, args.steps, args.seed)
    out["threads_env"] = {name: os.environ.get(name) for name in THREAD_ENV_VARS}
    print(json.dumps(out))
    return 0


# ------------------------------------------------------------------------------------ parent
class BenchmarkError(RuntimeError):
    """A child measurement failed; its stderr tail is in the message."""


def _run_child(kind: str, size: int, steps: int, seed: int, dataset: str, split: str) -> dict:
    cmd = [
        sys.executable,
        os.path.abspath(__file__),
        "--worker",
        kind,
        "--size",
        str(size),
        "--steps",
        str(steps),
        "--seed",
        str(seed),
        "--dataset",
        dataset,
        "--split",
        split,
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ), timeout=900)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise BenchmarkError(f"{kind} at {size}px failed (exit {proc.returncode}): {proc.stderr.strip()[-1500:]}")
    return json.loads(lines[-1])


def _make_houses(root: Path, split: str, houses: int, seed: int) -> dict:
    from imaginenav.world.dataset import make_dataset

    return make_dataset(root, split=split, num_houses=houses, episodes_per_house=1, seed=seed, progress=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256], help="square resolutions, pixels")
    parser.add_argument("--steps", type=int, default=1000, help="timed steps per env, size and round")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds (ours/Miniworld order flips)")
    parser.add_argument("--houses", type=int, default=5, help="default houses (seeds) made when --dataset is not given")
    parser.add_argument("--dataset", default=None, help="an existing built-in dataset root (default: make one in a temp dir)")
    parser.add_argument("--split", default="val")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed and random-walk seed")
    parser.add_argument("--worker", choices=("ours", "miniworld"), default=None, help=argparse.SUPPRESS)
    parser.add_argument("--size", type=int, default=256, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.worker:
        return _worker_main(args)

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="sim_speed_") as tmp:
        dataset = args.dataset
        if dataset is None:
            dataset = str(Path(tmp) / "houses")
            t0 = time.perf_counter()
            _make_houses(Path(dataset), args.split, args.houses, args.seed)
            logger.info("made %d default houses in %.1f s", args.houses, time.perf_counter() - t0)
        runs: dict[tuple[str, int], list[dict]] = defaultdict(list)
        for round_index in range(args.rounds):
            for size in args.sizes:
                order = ("ours", "miniworld") if round_index % 2 == 0 else ("miniworld", "ours")
                for kind in order:
                    result = _run_child(kind, size, args.steps, args.seed + round_index, dataset, args.split)
                    runs[(kind, size)].append(result)
                    logger.info("round %d %s %dpx: %.1f steps/s", round_index, kind, size, result["steps"] / result["seconds"])
    load_after = os.getloadavg()

    def rate(kind: str, size: int) -> float:
        rs = runs[(kind, size)]
        return sum(r["steps"] for r in rs) / sum(r["seconds"] for r in rs)

    def mean_breakdown(kind: str, size: int) -> dict:
        rs = runs[(kind, size)]
        keys = rs[0]["breakdown_ms_per_step"]
        return {k: round(sum(r["breakdown_ms_per_step"][k] for r in rs) / len(rs), 3) for k in keys}

    first_ours = runs[("ours", args.sizes[0])][0]
    triangles = first_ours["triangles"]
    mean_triangles = sum(triangles) / len(triangles)
    result: dict = {
        "ours_steps_per_s": {},
        "miniworld_steps_per_s": {},
        "ratio": {},
        "ours_per_round": {},
        "miniworld_per_round": {},
        "ours_breakdown_ms_per_step": {},
        "miniworld_breakdown_ms_per_step": {},
    }
    print(
        f"built-in houses: {len(triangles)} ({', '.join(first_ours['houses'])}), "
        f"mean {mean_triangles:.0f} triangles (min {min(triangles)}, max {max(triangles)})"
    )
    print(f"{'size':>6} {'ours steps/s':>13} {'miniworld steps/s':>18} {'ratio':>7}")
    for size in args.sizes:
        ours, mw = rate("ours", size), rate("miniworld", size)
        key = str(size)
        result["ours_steps_per_s"][key] = round(ours, 1)
        result["miniworld_steps_per_s"][key] = round(mw, 1)
        result["ratio"][key] = round(ours / mw, 3)
        result["ours_per_round"][key] = [round(r["steps"] / r["seconds"], 1) for r in runs[("ours", size)]]
        result["miniworld_per_round"][key] = [round(r["steps"] / r["seconds"], 1) for r in runs[("miniworld", size)]]
        result["ours_breakdown_ms_per_step"][key] = mean_breakdown("ours", size)
        result["miniworld_breakdown_ms_per_step"][key] = mean_breakdown("miniworld", size)
        print(f"{size:>6} {ours:>13.1f} {mw:>18.1f} {ours / mw:>7.2f}")
        print(f"       ours ms/step: {result['ours_breakdown_ms_per_step'][key]}")
        print(f"       miniworld ms/step: {result['miniworld_breakdown_ms_per_step'][key]}")
    result.update(
        {
            "mean_triangles": round(mean_triangles, 1),
            "triangles": triangles,
            "houses": first_ours["houses"],
            "steps_per_measurement": args.steps,
            "rounds": args.rounds,
            "threads": 1,
            "miniworld_env": MINIWORLD_ENV_ID,
            "miniworld_gl_renderer": runs[("miniworld", args.sizes[0])][0]["gl_renderer"],
            "target_ratio_256": TARGET_RATIO_256,
            "load_average_before": [round(v, 2) for v in load_before],
            "load_average_after": [round(v, 2) for v in load_after],
            "cpu_count": os.cpu_count(),
        }
    )
    if "256" in result["ratio"]:
        result["meets_target_256"] = result["ratio"]["256"] >= TARGET_RATIO_256
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
