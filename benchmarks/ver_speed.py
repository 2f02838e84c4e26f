"""The VER PointNav controller's ``act`` on the CPU: milliseconds per step at habitat's 640x480 depth.

A randomly initialised ``PointNavResNetPolicy`` (VLFM's checkpoint layout: ResNet-18 encoder,
2-layer LSTM of 512) is saved and loaded as a checkpoint would be, then ``act`` is timed over
``--steps`` steps after one warm-up step, with ``--threads`` torch threads. The last line of output
is one JSON object.

    .venv/bin/python benchmarks/ver_speed.py --steps 20 --threads 2
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import tempfile
import time
from pathlib import Path

logger = logging.getLogger("ver_speed")

TARGET_MS = 300.0
"""Budget for one ``act`` on 2 CPU threads (what the old timed test allowed)."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20, help="timed act() calls")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    import numpy as np
    import torch

    from imaginenav.controllers.ver import PointNavResNetPolicy, VERPointNavController
    from imaginenav.core.geometry import RelativePose

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pointnav_weights.pth"
        policy = PointNavResNetPolicy(num_actions=4, hidden_size=512, num_recurrent_layers=2, rnn_type="LSTM")
        torch.save({"state_dict": policy.state_dict()}, path)
        controller = VERPointNavController(path)

        def obs() -> dict:
            depth = np.clip(2.0 + 0.3 * rng.standard_normal((480, 640)), 0.5, 5.0).astype(np.float32)[..., None]
            return {"depth": depth, "gps": np.zeros(2, np.float32), "compass": np.zeros(1, np.float32)}

        controller.reset(RelativePose(0.0, 5.0), obs())
        controller.act(obs())
        times = []
        for _ in range(args.steps):
            o = obs()
            t0 = time.perf_counter()
            controller.act(o)
            times.append(1000.0 * (time.perf_counter() - t0))
    median = statistics.median(times)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    logger.info(
        "VER act at 640x480 depth, %d threads: median %.1f ms over %d steps (budget %.0f ms; load %s)",
        args.threads,
        median,
        args.steps,
        TARGET_MS,
        load,
    )
    print(
        json.dumps(
            {
                "act_ms_median": round(median, 2),
                "steps": args.steps,
                "threads": args.threads,
                "within_budget": median <= TARGET_MS,
                "load_avg_1m": load,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
