"""Writes one episode's run folder.

Layout::

    <run>/metrics.json          habitat's metrics and the episode's identity
    <run>/run.json              resolved config, seeds, git revision, checkpoint hashes
    <run>/events.jsonl          every cycle's record (proposals, decision, controller outcome)
    <run>/topdown.png           trajectory over the house, waypoints and choices marked (only for an
                                env that is an ``envs.base.SceneIntrospection``)
    <run>/cycles/cycle_NNN.png  the six imagined views, the chosen one highlighted, its reason
    <run>/cycles/views_NNN.png  the six current views the cycle started from
    <run>/index.html            all of it in order
"""

from __future__ import annotations

import html
import json
import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from PIL import Image

from imaginenav.core.files import to_jsonable
from imaginenav.core.geometry import RelativePose, apply_relative_pose
from imaginenav.core.types import CycleRecord
from imaginenav.envs.base import NavEnv, SceneIntrospection

logger = logging.getLogger(__name__)

__all__ = ["write_episode_folder", "cycle_picture"]


def _pose_label(pose: dict[str, float]) -> str:
    return f"dx {pose['dx']:+.1f} dy {pose['dy']:+.1f} m, {np.degrees(pose['theta']):+.0f}°"


def write_episode_folder(
    out_dir: Path,
    *,
    metrics: dict[str, Any],
    history: Sequence[CycleRecord],
    events: Sequence[dict[str, Any]],
    env: NavEnv | None = None,
    run_record: dict[str, Any] | None = None,
    target: str = "",
) -> Path:
    """Write the run folder of a finished episode (``env`` still on it); returns the folder.

    The top-down picture needs an ``env`` that is a ``SceneIntrospection``; without one the folder
    has everything else."""
    from imaginenav.vlm.stitch import stitch_options

    out_dir = Path(out_dir)
    (out_dir / "cycles").mkdir(parents=True, exist_ok=True)
    for stale in (out_dir / "cycles").glob("*.png"):  # a reused folder: no pictures of an earlier run
        stale.unlink()
    (out_dir / "metrics.json").write_text(json.dumps(to_jsonable(metrics), indent=2, sort_keys=True))
    if run_record is not None:
        (out_dir / "run.json").write_text(json.dumps(to_jsonable(run_record), indent=2, sort_keys=True))
    with open(out_dir / "events.jsonl", "w") as f:
        for rec in history:
            f.write(json.dumps(to_jsonable({"type": "cycle", **rec.to_dict()})) + "\n")
        for ev in events:
            f.write(json.dumps(to_jsonable({"type": "event", **ev})) + "\n")

    cycle_rows = []
    for rec in history:
        if not rec.imagined:
            continue
        grid = cycle_picture(rec)
        name = f"cycle_{rec.index:03d}.png"
        Image.fromarray(grid).save(out_dir / "cycles" / name)
        views_name = None
        if rec.views:
            views_grid = stitch_options([v.rgb for v in rec.views], [f"view {i + 1}" for i in range(len(rec.views))])
            views_name = f"views_{rec.index:03d}.png"
            Image.fromarray(views_grid).save(out_dir / "cycles" / views_name)
        cycle_rows.append((rec, name, views_name))

    topdown = None
    if isinstance(env, SceneIntrospection):
        title = f"{env.current_episode.episode_id}: find {target}"
        topdown = _write_topdown(out_dir / "topdown.png", env, title, history, target, metrics)

    _write_html(out_dir / "index.html", metrics, cycle_rows, topdown, target)
    return out_dir


def cycle_picture(rec: CycleRecord) -> np.ndarray:
    """A cycle's imagined views stitched, each labelled with its pose, the chosen one framed (its ``imagined`` views kept)."""
    from imaginenav.vlm.stitch import stitch_options

    labels = [f"{i + 1}  ({_pose_label(p['body_frame'])})" for i, p in enumerate(rec.proposals)]
    return stitch_options([v.rgb for v in rec.imagined], labels, highlight=rec.decision.get("choice"))


def _write_topdown(
    path: Path, env: SceneIntrospection, title: str, history: Sequence[CycleRecord], target: str, metrics: dict[str, Any]
) -> Path:
    from imaginenav.world.topdown import draw_topdown

    top = env.top_down_map()
    traj = np.array([env.episode_to_world_pose(p, 0.0)[0] for p in env.trajectory]).reshape(-1, 3)
    waypoints = []
    for rec in history:
        choice = rec.decision.get("choice")
        if choice is None or not rec.proposals:
            continue
        # The chosen waypoint of every cycle (all six proposals of every cycle would hide the map).
        start = RelativePose(**rec.pose)
        body = RelativePose(**rec.proposals[choice]["body_frame"])
        pos_e, _ = apply_relative_pose([start.dx, 0.0, -start.dy], start.theta, body)
        world, _ = env.episode_to_world_pose(pos_e, 0.0)
        waypoints.append((float(world[0]), float(world[2]), True))
    view_points = None
    try:
        view_points = {target: env.goal_view_points(target)}
    except Exception:  # a picture should never fail a run
        logger.debug("no view points for the picture", exc_info=True)
    outcome = "success" if metrics.get("success") else "failure"
    return draw_topdown(
        top.plan,
        path,
        navigable=top.navigable,
        grid_origin=top.origin,
        grid_cell=top.cell,
        view_points=view_points,
        trajectory=traj[:, [0, 2]] if len(traj) else None,
        waypoints=waypoints,
        start=traj[0, [0, 2]] if len(traj) else None,
        goal_category=target,
        title=f"{title} ({outcome}, SPL {metrics.get('spl', 0):.2f})",
    )


def _write_html(path: Path, metrics, cycle_rows, topdown, target: str) -> None:
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>ImagineNav run</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:100%}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px}</style></head><body>",
        f"<h1>Find: {html.escape(target)}</h1>",
        "<table>" + "".join(
            f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>" for k, v in sorted(metrics.items())
        ) + "</table>",
    ]
    if topdown is not None:
        parts.append(f"<h2>Trajectory</h2><img src='{Path(topdown).name}'>")
    for rec, name, views_name in cycle_rows:
        d = rec.decision
        tag = " (fallback)" if d.get("fallback") else ""
        choice = d.get("choice")
        offered = list(d.get("offered") or [])
        if choice is None:
            chose = "chose no option"
        elif int(choice) in offered:
            # The planner's reason numbers the offered views 1..n, not their place in the panorama.
            chose = (
                f"chose view {int(choice) + 1} of the offered views {[i + 1 for i in offered]} "
                f"(the planner's option {offered.index(int(choice)) + 1})"
            )
        else:
            chose = f"chose view {int(choice) + 1}"
        parts.append(
            f"<h3>Cycle {rec.index} (step {rec.step}): {chose}{tag}</h3>"
            f"<p>{html.escape(str(d.get('reason', '')))}</p>"
        )
        if views_name:
            parts.append(f"<details><summary>current views</summary><img src='cycles/{views_name}'></details>")
        parts.append(f"<img src='cycles/{name}'>")
    parts.append("</body></html>")
    path.write_text("\n".join(parts))


def _fmt(v: Any) -> str:
    return f"{v:.3f}" if isinstance(v, float) else str(v)
