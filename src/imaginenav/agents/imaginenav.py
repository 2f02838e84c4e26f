"""The ImagineNav agent (paper sections 3.1-3.4): look around, imagine, choose, drive, repeat.

Each planning cycle:

1. a panorama of six views at 60° (a six-camera rig, or one camera turned in place: the turns count
   toward the step limit);
2. the waypoint proposer gives one relative pose per view (in that view's camera frame);
3. the view synthesizer imagines the view at each proposal;
4. the planner picks one option (the imagined views, labelled, with their poses);
5. the point-goal controller drives to the chosen waypoint.

Sensing (``core.observations``'s contract): the panorama is read at each planning cycle; while
driving and approaching the agent reads its forward camera only (``sensing = "forward"``), or
every camera on every step (``"rig"``).

When the detector sees the target (checked on every view the agent reads), exploration stops: the agent
approaches the target's observed surface (its points from depth) to about ``approach_distance``
with it in view, and calls STOP. The agent only ever reads observations.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.geometry import RelativePose, compose, relative_pose_to_goal, wrap_angle
from imaginenav.core.observations import CameraSpec, agent_pose, check_sensing, forward_view, views_from_observations
from imaginenav.core.protocols import (
    Detection,
    Option,
    Planner,
    PointGoalController,
    TargetDetector,
    ViewSynthesizer,
    WaypointProposer,
)
from imaginenav.core.types import Action, CycleRecord, Decision, View

logger = logging.getLogger(__name__)

__all__ = [
    "ImagineNavAgentConfig",
    "ImagineNavAgent",
    "body_pose_of",
    "target_surface_points",
    "approach_target",
    "driving_views",
]


@dataclass
class ImagineNavAgentConfig:
    """Behaviour of the agent loop (the components are chosen in ``imaginenav.compose``)."""

    panorama: str = "rig"
    """'rig': six cameras at 60° observed at once; 'turn': one camera, turning in place 30° at a
    time (10 turns to see six views, 2 more to face forward again), each turn a step."""
    num_views: int = 6
    """Views per panorama (60° apart for six)."""
    imagine: bool = True
    """False: the 'w/o Imagination' ablation: the planner sees the current views and drives to the
    chosen view's proposal (with the ``none`` proposer: 2 m along it, as the paper). Composition
    (``imaginenav.compose``) sets it from the proposer's ``uses_imagination``."""
    approach_distance: float = 0.8
    """Stop this far (m, horizontally) from the target's observed surface."""
    stop_tolerance: float = 0.25
    """Call STOP once within ``approach_distance + stop_tolerance`` of the surface, target in view."""
    max_approach_attempts: int = 4
    """Sub-goals tried toward a detected target before stopping where the agent is."""
    max_cycles: int = 250
    """Planning cycles before giving up (the env's step limit ends first: a cycle takes steps)."""
    min_waypoint_distance: float = 0.5
    """Options whose waypoint (after the pull-back) is nearer than this are not offered: there is
    nothing to drive to. If none is left the agent turns around."""
    revisit_radius: float = 0.75
    """Options whose waypoint lies within this distance (m) of where a recent cycle started are not
    offered, unless nothing else is left; 0 disables it. The paper's agent has no memory and says it
    gets "trapped in local optima"; a greedy planner (the semantic stand-in) shuttles between two
    open directions without this. Every method of the ablation shares it."""
    revisit_memory: int = 12
    """How many recent cycle starts ``revisit_radius`` remembers (odometry only, no map)."""
    record_images: bool = True
    """Keep every cycle's views in ``history`` (for run folders); eval may turn it off."""
    turn_angle_deg: float = 30.0
    """The env's turn step, for the turning panorama and facing the target."""
    sensing: str = "forward"
    """What the agent reads between panoramas: 'forward' (the forward camera while driving and
    approaching, as the paper's agent, whose PointNav policy reads the front depth) or 'rig' (every
    camera on every step; it then also sees behind itself while driving)."""

    def __post_init__(self) -> None:
        check_sensing(self.sensing, "ImagineNavAgentConfig")


def driving_views(obs: Mapping[str, Any], camera_spec: CameraSpec, sensing: str) -> list[View]:
    """The views an agent reads on a step between panoramas: the forward camera, or the whole rig."""
    return forward_view(obs, camera_spec) if sensing == "forward" else views_from_observations(obs, camera_spec)


def body_pose_of(view: View, pose: RelativePose) -> RelativePose:
    """A pose given in a rig camera's frame, expressed in the body frame (rotate by its heading)."""
    return compose(RelativePose(0.0, 0.0, view.heading_offset), pose)


class ImagineNavAgent:
    """habitat ``Agent``: ``reset()``, then ``act(observations) -> action id`` each step.

    It is ``core.protocols.RecordsHistory``: ``history`` (a ``CycleRecord`` per planning cycle) and
    ``events`` (target seen, approach, stop), cleared by ``reset()``."""

    def __init__(
        self,
        config: ImagineNavAgentConfig,
        camera_spec: CameraSpec,
        *,
        proposer: WaypointProposer,
        synthesizer: ViewSynthesizer | None,
        planner: Planner,
        detector: TargetDetector,
        controller: PointGoalController,
        target_name: str | None = None,
        category_names: Mapping[int, str] | None = None,
    ) -> None:
        """``synthesizer`` may be None only when ``config.imagine`` is False (nothing is imagined)."""
        if config.imagine and synthesizer is None:
            raise ValueError("ImagineNavAgent imagines views (config.imagine) but was given no synthesizer")
        self.config = config
        self.camera_spec = camera_spec
        self.proposer = proposer
        self.synthesizer = synthesizer
        self.planner = planner
        self.detector = detector
        self.controller = controller
        self.target_name = target_name
        self.category_names = dict(category_names or {})
        self.history: list[CycleRecord] = []
        self.events: list[dict[str, Any]] = []
        self._gen: Generator[int, Mapping[str, Any], None] | None = None
        self._steps = 0
        self._visited: list[tuple[float, float]] = []
        self._unreachable: list[tuple[float, float]] = []
        """Waypoints (episode frame) the controller could not take one step toward."""

    # ------------------------------------------------------------------ habitat Agent API
    def reset(self) -> None:
        self.history = []
        self.events = []
        self._gen = None
        self._steps = 0
        self._visited = []
        self._unreachable = []

    def act(self, observations: Mapping[str, Any]) -> int:
        if self._gen is None:
            self._gen = self._behaviour(observations)
            action = next(self._gen)
        else:
            action = self._gen.send(observations)
        self._steps += 1
        return int(action)

    # ------------------------------------------------------------------ behaviour
    def _target(self, obs: Mapping[str, Any]) -> str:
        if self.target_name is not None:
            return self.target_name
        goal_id = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
        if goal_id not in self.category_names:
            raise KeyError(f"goal id {goal_id} has no name; give the agent the dataset's category table")
        return self.category_names[goal_id]

    def _log(self, kind: str, **data: Any) -> None:
        event = {"step": self._steps, "event": kind, **data}
        self.events.append(event)
        logger.debug("%s", event)

    def _behaviour(self, obs: Mapping[str, Any]) -> Generator[int, Mapping[str, Any], None]:
        cfg = self.config
        target = self._target(obs)
        for cycle in range(cfg.max_cycles):
            # 1. Panorama.
            if cfg.panorama == "turn":
                views, obs = yield from self._turning_panorama(obs)
            else:
                views = views_from_observations(obs, self.camera_spec)
            detections = self.detector.detect(target, views)
            if detections:
                yield from self._approach(obs, target, detections, views)
                return
            here = agent_pose(obs)
            record = CycleRecord(index=cycle, step=self._steps, pose=here.to_dict())
            # 2-4. Proposals, imagination, choice among the options worth driving to.
            options, proposals = self._options(views)
            offered = self._offered(options, here)
            record.proposals = proposals
            if cfg.record_images:
                record.views = views
                record.imagined = [o.view for o in options]
            self.history.append(record)
            self._visited.append((here.dx, here.dy))
            if not offered:
                record.decision = {
                    "choice": None,
                    "reason": "no option leads anywhere: turning around",
                    "fallback": True,
                    "usage": {},
                }
                steps_before = self._steps
                obs = yield from _turn_by(obs, math.pi, cfg.turn_angle_deg)
                record.controller = {"status": "turned_around", "steps": self._steps - steps_before}
                continue
            decision = self.planner.choose(target, [options[i] for i in offered])
            chosen_index = offered[decision.choice]
            chosen = options[chosen_index]
            record.decision = {**_decision_dict(decision), "choice": chosen_index, "offered": offered}
            pulled = [p["view"] + 1 for p in proposals if p["pulled_back"]]
            logger.info(
                # The planner numbers the offered views 1..n; the log names views by their place in the panorama.
                "cycle %d step %d: chose view %d of the offered views %s (the planner's option %d: %s)%s%s",
                cycle,
                self._steps,
                chosen_index + 1,
                [i + 1 for i in offered],
                decision.choice + 1,
                decision.reason[:120],
                " [fallback]" if decision.fallback else "",
                f"; waypoints {pulled} pulled back to free space" if pulled else "",
            )
            # 5. Drive there, watching for the target.
            goal = chosen.pose
            self.controller.reset(goal, obs)
            steps_before = self._steps
            while True:
                action = self.controller.act(obs)
                if action is None:
                    break
                obs = yield action
                views_now = driving_views(obs, self.camera_spec, cfg.sensing)
                detections = self.detector.detect(target, views_now)
                if detections:
                    record.controller = {"status": "target_seen", "steps": self._steps - steps_before}
                    yield from self._approach(obs, target, detections, views_now)
                    return
            record.controller = {"status": self.controller.status, "steps": self._steps - steps_before}
            logger.info("cycle %d: the controller ended the sub-goal %s after %d steps", cycle, *record.controller.values())
            if self._steps == steps_before:
                # The controller could not take a single step toward it (no path on its map): do not
                # offer that waypoint again, or the next cycle, seeing the same views, would choose it again.
                target_pose = compose(here, goal)
                self._unreachable.append((target_pose.dx, target_pose.dy))
        self._log("max_cycles")
        yield Action.STOP

    def _offered(self, options: Sequence[Option], here: RelativePose) -> list[int]:
        """Indices of the options worth offering: far enough to drive to, and not back to where a
        recent cycle started (unless nothing else is left)."""
        cfg = self.config
        far = [i for i, o in enumerate(options) if o.pose.distance >= cfg.min_waypoint_distance]
        goals = {i: compose(here, options[i].pose) for i in far}

        def near(points: list[tuple[float, float]], i: int, radius: float) -> bool:
            if not points or radius <= 0:
                return False
            pts = np.asarray(points)
            return bool(np.min(np.hypot(pts[:, 0] - goals[i].dx, pts[:, 1] - goals[i].dy)) < radius)

        reachable = [i for i in far if not near(self._unreachable, i, cfg.min_waypoint_distance)]
        fresh = [i for i in reachable if not near(self._visited[-cfg.revisit_memory :], i, cfg.revisit_radius)]
        return fresh or reachable

    def _options(self, views: Sequence[View]) -> tuple[list[Option], list[dict[str, Any]]]:
        proposed = self.proposer.propose(views)
        poses = [p.pose for p in proposed]
        if self.config.imagine:
            assert self.synthesizer is not None  # the constructor refuses imagining without one
            imagined = list(self.synthesizer.imagine_batch(list(views), poses))
        else:
            imagined = list(views)
        options, proposals = [], []
        for i, (view, proposal, image) in enumerate(zip(views, proposed, imagined)):
            body = body_pose_of(view, proposal.pose)
            options.append(Option(view=image, pose=body, label=f"{i + 1}", imagined=self.config.imagine))
            proposals.append(
                {
                    "view": i,
                    "camera_frame": proposal.pose.to_dict(),
                    "body_frame": body.to_dict(),
                    "pulled_back": bool(proposal.pulled_back),
                }
            )
        return options, proposals

    def _turning_panorama(self, obs):
        """Six views by turning left in place; returns them posed as a rig would be."""
        cfg = self.config
        turns_per_view = max(1, round((360.0 / cfg.num_views) / cfg.turn_angle_deg))
        views: list[View] = []
        start_heading = agent_pose(obs).theta
        for k in range(cfg.num_views):
            view = forward_view(obs, self.camera_spec)[0]
            view.heading_offset = wrap_angle(agent_pose(obs).theta - start_heading)
            views.append(view)
            if k < cfg.num_views - 1:
                for _ in range(turns_per_view):
                    obs = yield Action.TURN_LEFT
        # Face the start heading again (the remaining turns of the full circle).
        for _ in range(turns_per_view):
            obs = yield Action.TURN_LEFT
        return views, obs

    # ------------------------------------------------------------------ approach and stop
    def _target_points(self, detections: Sequence[Detection], views: Sequence[View]) -> np.ndarray:
        """Episode-frame (x, z) points of the detected target's visible surface."""
        return target_surface_points(detections, views)

    def _approach(self, obs, target: str, detections, views):
        return (
            yield from approach_target(
                obs,
                target,
                detections,
                views,
                config=self.config,
                camera_spec=self.camera_spec,
                detector=self.detector,
                controller=self.controller,
                log=self._log,
            )
        )


def target_surface_points(detections: Sequence[Detection], views: Sequence[View]) -> np.ndarray:
    """(N, 2) episode-frame (x, z) points of the detected target's visible surface, from depth.

    Each detection's mask (or, without one, the 5 x 5 pixels around its pixel) within the view's valid
    depth range is back-projected through the view's camera pose; an empty (0, 2) array when no pixel is valid.
    """
    points = []
    for det in detections:
        view = views[det.view_index]
        mask = det.mask
        if mask is None:
            mask = np.zeros(view.depth.shape, bool)
            u, v = det.pixel
            mask[max(0, v - 2) : v + 3, max(0, u - 2) : u + 3] = True
        lo, hi = view.depth_range
        valid = mask & (view.depth > lo + 1e-3) & (view.depth < hi - 1e-3)
        rows, cols = np.nonzero(valid)
        if len(rows) == 0:
            continue
        z = view.depth[rows, cols].astype(float)
        k = view.intrinsics
        x = (cols + 0.5 - k.cx) / k.fx * z
        y = -(rows + 0.5 - k.cy) / k.fy * z
        cam = np.stack([x, y, -z, np.ones_like(z)], axis=0)
        world = view.camera_to_world @ cam
        points.append(world[[0, 2]].T)
    return np.concatenate(points) if points else np.zeros((0, 2))


def approach_target(
    obs: Mapping[str, Any],
    target: str,
    detections: Sequence[Detection],
    views: Sequence[View],
    *,
    config: ImagineNavAgentConfig,
    camera_spec: CameraSpec,
    detector: TargetDetector,
    controller: PointGoalController,
    log: Callable[..., None],
) -> Generator[int, Mapping[str, Any], None]:
    """Approach a detected target and STOP: a generator of actions, sent each new observation.

    Up to ``config.max_approach_attempts`` times: drive (with ``controller``) to stand
    ``approach_distance`` short of the nearest observed surface point, on the line to it, then look
    again with ``detector`` (turning toward where it was seen when it is lost); once within
    ``approach_distance + stop_tolerance``, face it and STOP. ``log(kind, **data)`` records the
    'target_seen', 'approach' and 'stop' events.
    """
    cfg = config
    log("target_seen", target=target, views=[d.view_index for d in detections])
    seen_in = views  # the views the detections index (later looks may see fewer cameras, or nothing)
    for attempt in range(cfg.max_approach_attempts):
        points = target_surface_points(detections, seen_in)
        if len(points) == 0:
            break
        me = agent_pose(obs)
        here = np.array([me.dx, -me.dy])  # episode-frame (x, z)
        dists = np.linalg.norm(points - here, axis=1)
        nearest = points[int(np.argmin(dists))]
        distance = float(dists.min())
        if distance <= cfg.approach_distance + cfg.stop_tolerance:
            obs = yield from _face(obs, nearest, cfg.turn_angle_deg)
            log("stop", distance=distance)
            yield Action.STOP
            return
        # Stand approach_distance short of the nearest surface point, on the line to it.
        direction = (nearest - here) / max(distance, 1e-6)
        stand = nearest - cfg.approach_distance * direction
        goal_in_episode = RelativePose(dx=float(stand[0]), dy=float(-stand[1]), theta=me.theta)
        goal = relative_pose_to_goal(me, goal_in_episode)
        log("approach", attempt=attempt, distance=distance, goal=goal.to_dict())
        if goal.distance < cfg.min_waypoint_distance:
            # Too close for the controller (it would count it reached at once): step in directly.
            obs = yield from _face(obs, nearest, cfg.turn_angle_deg)
            obs = yield Action.MOVE_FORWARD
        else:
            controller.reset(goal, obs)
            while True:
                action = controller.act(obs)
                if action is None:
                    break
                obs = yield action
        views = driving_views(obs, camera_spec, cfg.sensing)
        new = detector.detect(target, views)
        if new:
            detections, seen_in = new, views
        else:
            # Lost sight of it (occluded or behind): turn toward where it was seen.
            obs = yield from _face(obs, nearest, cfg.turn_angle_deg)
            views = driving_views(obs, camera_spec, cfg.sensing)
            new = detector.detect(target, views)
            if new:
                detections, seen_in = new, views
    log("stop", distance=None)
    yield Action.STOP


def _turn_by(obs, angle: float, turn_angle_deg: float):
    """Turn in place by about ``angle`` (radians, CCW positive) in steps of the env's turn; the last obs."""
    step = math.radians(turn_angle_deg)
    for _ in range(int(round(abs(wrap_angle(angle)) / step))):
        obs = yield Action.TURN_LEFT if wrap_angle(angle) > 0 else Action.TURN_RIGHT
    return obs


def _face(obs, point_xz: np.ndarray, turn_angle_deg: float):
    """Turn in place toward an episode-frame (x, z) point; the last obs."""
    me = agent_pose(obs)
    rel = relative_pose_to_goal(me, RelativePose(dx=float(point_xz[0]), dy=float(-point_xz[1])))
    return (yield from _turn_by(obs, rel.bearing, turn_angle_deg))


def _decision_dict(decision: Decision) -> dict[str, Any]:
    return {
        "choice": int(decision.choice),
        "reason": decision.reason,
        "fallback": bool(decision.fallback),
        "usage": decision.usage,
    }


# -- building from options (compose registry entry) --
IMAGINENAV_PARTS = ("proposer", "synthesizer", "planner", "detector", "controller")
"""The components the ImagineNav agent is built from (the synthesizer is None without imagination)."""


def build_imaginenav_agent(options: Mapping[str, Any], ctx: BuildContext) -> ImagineNavAgent:
    """The ``imaginenav`` agent: ``options`` are :class:`ImagineNavAgentConfig` fields, its
    components ``ctx.parts``."""
    missing = [kind for kind in IMAGINENAV_PARTS if kind not in ctx.parts]
    if missing:
        raise ValueError(f"the imaginenav agent needs a {' and a '.join(missing)}; the run config names none")
    return ImagineNavAgent(
        config_of(ImagineNavAgentConfig, options),
        ctx.camera_spec,
        proposer=ctx.parts["proposer"],
        synthesizer=ctx.parts["synthesizer"],
        planner=ctx.parts["planner"],
        detector=ctx.parts["detector"],
        controller=ctx.parts["controller"],
        target_name=ctx.target_name,
        category_names={v: k for k, v in ctx.category_table.items()},
    )
