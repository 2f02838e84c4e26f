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

import dataclasses
import logging
import math
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imaginenav.agents.memory import MEMORY_KINDS, Candidate, OptionMemory, PlaceMemory
from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.geometry import RelativePose, compose, relative_pose_to_goal, wrap_angle
from imaginenav.core.observations import CameraSpec, agent_pose, check_sensing, forward_view, views_from_observations
from imaginenav.core.protocols import (
    ConfirmsTarget,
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
    "confirm_target",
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
    memory: str = "revisit"
    """What the agent remembers (``agents.memory.MEMORY_KINDS``): 'none' (the paper's agent: nothing);
    'revisit' (the recent cycle starts, see ``revisit_radius``); 'keyframes' (the place memory:
    keyframes, the options left behind and the trail; each option tells the planner whether it leads
    to explored space, and when every option does, the agent backtracks to the most promising option
    left behind, keyframe to keyframe; the revisit filter too)."""
    revisit_radius: float = 0.75
    """Options whose waypoint lies within this distance (m) of where a recent cycle started are not
    offered, unless nothing else is left; 0 disables it (as ``memory='none'`` does). The paper's
    agent has no memory and says it gets "trapped in local optima"; a greedy planner (the semantic
    stand-in) shuttles between two open directions without this."""
    revisit_memory: int = 12
    """How many recent cycle starts ``revisit_radius`` remembers (odometry only, no map)."""
    keyframe_spacing: float = 1.5
    """memory='keyframes': a new keyframe where no kept one within this distance (m) looks alike."""
    max_keyframes: int = 20
    """memory='keyframes': keyframes kept at most (ImagineNav++ keeps about 20)."""
    explored_radius: float = 1.0
    """memory='keyframes': a waypoint within this distance (m) of the agent's trail is explored."""
    max_candidates: int = 24
    """memory='keyframes': options left behind kept at most (the oldest go first)."""
    confirm_stop: bool = False
    """Before STOP, confirm the target from a second view (at the stopping place, turned toward it):
    the detector's narrow yes/no question where it has one (``core.protocols.ConfirmsTarget``), else
    a detection near where it was. Unconfirmed: no STOP; the place is set aside and the agent
    explores on ('stop_vetoed' events; eval counts the false stops it avoided)."""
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
        if self.memory not in MEMORY_KINDS:
            raise ValueError(f"ImagineNavAgentConfig.memory must be one of {', '.join(MEMORY_KINDS)}, got {self.memory!r}")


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
        self._set_aside: list[tuple[float, float]] = []
        """Episode-frame (x, z) points of targets a stop check did not confirm (not approached again)."""
        self.memory: PlaceMemory | None = None
        """memory='keyframes': this episode's place memory (made by ``reset``)."""
        self.reset()

    # ------------------------------------------------------------------ habitat Agent API
    def reset(self) -> None:
        cfg = self.config
        self.history = []
        self.events = []
        self._gen = None
        self._steps = 0
        self._visited = []
        self._unreachable = []
        self._set_aside = []
        self.memory = (
            PlaceMemory(
                keyframe_spacing=cfg.keyframe_spacing,
                max_keyframes=cfg.max_keyframes,
                explored_radius=cfg.explored_radius,
                max_candidates=cfg.max_candidates,
            )
            if cfg.memory == "keyframes"
            else None
        )

    def act(self, observations: Mapping[str, Any]) -> int:
        if self.memory is not None:
            self.memory.note_position(agent_pose(observations), self._steps)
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

    def _detect(self, target: str, views: Sequence[View]) -> list[Detection]:
        """The detector's detections, less those of a target a stop check set aside."""
        detections = self.detector.detect(target, views)
        if not detections or not self._set_aside:
            return detections
        aside = np.asarray(self._set_aside)
        kept = []
        for det in detections:
            points = target_surface_points([det], views)
            if len(points) == 0:
                kept.append(det)
                continue
            centre = points.mean(axis=0)
            if np.min(np.hypot(aside[:, 0] - centre[0], aside[:, 1] - centre[1])) >= self.config.explored_radius:
                kept.append(det)
        return kept

    def _behaviour(self, obs: Mapping[str, Any]) -> Generator[int, Mapping[str, Any], None]:
        cfg = self.config
        target = self._target(obs)
        for cycle in range(cfg.max_cycles):
            # 1. Panorama.
            if cfg.panorama == "turn":
                views, obs = yield from self._turning_panorama(obs)
            else:
                views = views_from_observations(obs, self.camera_spec)
            detections = self._detect(target, views)
            if detections:
                stopped, obs = yield from self._approach(obs, target, detections, views)
                if stopped:
                    return
                continue
            here = agent_pose(obs)
            record = CycleRecord(index=cycle, step=self._steps, pose=here.to_dict())
            # 2-4. Proposals, imagination, choice among the options worth driving to.
            options, proposals = self._options(views)
            offered = self._offered(options, here)
            if self.memory is not None:
                options = self._with_memory(options, here)
                record.memory = {
                    "keyframes": len(self.memory.keyframes),
                    "candidates": len(self.memory.candidates),
                    "explored": [bool(o.memory.explored) for o in options],
                }
            record.proposals = proposals
            if cfg.record_images:
                record.views = views
                record.imagined = [o.view for o in options]
            self.history.append(record)
            self._visited.append((here.dx, here.dy))
            if self.memory is not None and self.memory.candidates and all(options[i].memory.explored for i in offered):
                # The area is exhausted: every option leads back to explored space (or none is left).
                done, obs = yield from self._backtrack(obs, target, record, here, views)
                if done:
                    return
                continue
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
            if self.memory is not None:
                self.memory.observe_cycle(
                    step=self._steps,
                    pose=here,
                    views=views,
                    offered=[(options[i].label, _episode_point(here, options[i].pose), options[i].view) for i in offered],
                    taken=chosen.label,
                )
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
            steps_before = self._steps
            done, obs = yield from self._drive(obs, goal, target, record, steps_before)
            if done:
                return
            if record.controller.get("status") == "target_set_aside":
                continue
            record.controller = {"status": self.controller.status, "steps": self._steps - steps_before}
            logger.info("cycle %d: the controller ended the sub-goal %s after %d steps", cycle, *record.controller.values())
            if self._steps == steps_before:
                # The controller could not take a single step toward it (no path on its map): do not
                # offer that waypoint again, or the next cycle, seeing the same views, would choose it again.
                target_pose = compose(here, goal)
                self._unreachable.append((target_pose.dx, target_pose.dy))
        self._log("max_cycles")
        yield Action.STOP

    def _drive(self, obs, goal: RelativePose, target: str, record: CycleRecord, steps_before: int):
        """Drive to ``goal`` (body frame now) watching for the target; approach it when seen.
        Returns ``(done, obs)``: done once the agent called STOP."""
        self.controller.reset(goal, obs)
        while True:
            action = self.controller.act(obs)
            if action is None:
                return False, obs
            obs = yield action
            views_now = driving_views(obs, self.camera_spec, self.config.sensing)
            detections = self._detect(target, views_now)
            if detections:
                record.controller = {"status": "target_seen", "steps": self._steps - steps_before}
                stopped, obs = yield from self._approach(obs, target, detections, views_now)
                if not stopped:
                    record.controller = {"status": "target_set_aside", "steps": self._steps - steps_before}
                return stopped, obs

    def _with_memory(self, options: Sequence[Option], here: RelativePose) -> list[Option]:
        """The options, each with what the memory says of its waypoint."""
        assert self.memory is not None
        return [dataclasses.replace(o, memory=self.memory.recall(_episode_point(here, o.pose), self._steps)) for o in options]

    def _backtrack(self, obs, target: str, record: CycleRecord, here: RelativePose, views: Sequence[View]):
        """Go back to the most promising option left behind (the planner chooses among them, shown
        their views), keyframe to keyframe. Returns ``(done, obs)``."""
        assert self.memory is not None
        # The most recent ones, at most a panorama's worth: what a VLM can compare in one image.
        candidates: list[Candidate] = list(self.memory.candidates)[-self.config.num_views :]
        shown = [
            Option(
                view=c.view,
                pose=relative_pose_to_goal(here, RelativePose(c.goal[0], c.goal[1], here.theta)),
                label=f"left behind at step {c.step}",
                memory=OptionMemory(False, None),
            )
            for c in candidates
        ]
        decision = self.planner.choose(target, shown)
        candidate = candidates[decision.choice]
        self.memory.observe_cycle(step=self._steps, pose=here, views=views, offered=[], taken=None)
        self.memory.take(candidate)
        route = self.memory.route_to(candidate, here)
        record.decision = {
            **_decision_dict(decision),
            "choice": None,
            "backtrack": {"left_behind_at_step": candidate.step, "label": candidate.label, "route": [list(p) for p in route]},
        }
        self._log("backtrack", to=list(candidate.goal), legs=len(route), left_behind_at_step=candidate.step)
        logger.info(
            "cycle %d: every option leads to explored space; backtracking %d legs to %s", record.index, len(route), candidate.goal
        )
        steps_before = self._steps
        for leg in route:
            goal = relative_pose_to_goal(agent_pose(obs), RelativePose(leg[0], leg[1], 0.0))
            if goal.distance < self.config.min_waypoint_distance:
                continue
            done, obs = yield from self._drive(obs, goal, target, record, steps_before)
            if done or record.controller.get("status") == "target_set_aside":
                return done, obs
        record.controller = {"status": "backtracked", "steps": self._steps - steps_before}
        return False, obs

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
        if cfg.memory == "none":
            return reachable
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
        """Approach and STOP (``approach_target``); returns ``(stopped, obs)``. A target the stop
        check does not confirm is set aside (its place is not approached again)."""
        stopped, obs, place = yield from approach_target(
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
        if not stopped and place is not None:
            self._set_aside.append((float(place[0]), float(place[1])))
        return stopped, obs


def _episode_point(here: RelativePose, pose: RelativePose) -> tuple[float, float]:
    """Episode-frame (right, forward) of a body-frame waypoint ``pose`` of an agent at ``here``."""
    goal = compose(here, pose)
    return (float(goal.dx), float(goal.dy))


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
) -> Generator[int, Mapping[str, Any], tuple[bool, Mapping[str, Any], np.ndarray | None]]:
    """Approach a detected target and STOP: a generator of actions, sent each new observation.

    Up to ``config.max_approach_attempts`` times: drive (with ``controller``) to stand
    ``approach_distance`` short of the nearest observed surface point, on the line to it, then look
    again with ``detector`` (turning toward where it was seen when it is lost); once within
    ``approach_distance + stop_tolerance``, face it and STOP. With ``config.confirm_stop`` the STOP
    waits for a second look from there (:func:`confirm_target`); unconfirmed, no STOP.
    ``log(kind, **data)`` records the 'target_seen', 'approach', 'stop' and 'stop_vetoed' events.
    Returns ``(stopped, obs, place)``: whether it called STOP, the last observation, and the
    episode-frame (x, z) of the target's nearest surface point where the check refused it (else None).
    """
    cfg = config
    log("target_seen", target=target, views=[d.view_index for d in detections])
    seen_in = views  # the views the detections index (later looks may see fewer cameras, or nothing)
    points = np.zeros((0, 2))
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
            if cfg.confirm_stop:
                # The second look: facing it, then (not confirmed yet) one turn to either side, since
                # facing turns in whole turn steps and a small target can sit at the image's edge.
                confirmed = False
                for turn in (0, 1, -2):
                    if turn:
                        obs = yield from _turn_by(obs, math.radians(turn * cfg.turn_angle_deg), cfg.turn_angle_deg)
                    second = driving_views(obs, camera_spec, cfg.sensing)
                    confirmed = confirm_target(
                        detector, target, second, nearest, radius=cfg.approach_distance + cfg.stop_tolerance
                    )
                    if confirmed:
                        break
                if not confirmed:
                    log("stop_vetoed", distance=distance, place=[float(nearest[0]), float(nearest[1])])
                    return False, obs, nearest
            log("stop", distance=distance)
            obs = yield Action.STOP
            return True, obs, None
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
    if cfg.confirm_stop and len(points):
        # The attempts ran out short of it: a STOP here would not be next to the target.
        place = points[int(np.argmin(np.linalg.norm(points - np.array([agent_pose(obs).dx, -agent_pose(obs).dy]), axis=1)))]
        log("stop_vetoed", distance=None, place=[float(place[0]), float(place[1])])
        return False, obs, place
    log("stop", distance=None)
    obs = yield Action.STOP
    return True, obs, None


def confirm_target(detector: TargetDetector, target: str, views: Sequence[View], place: np.ndarray, *, radius: float) -> bool:
    """The second look before STOP: the detector's own yes/no question where it has one
    (:class:`~imaginenav.core.protocols.ConfirmsTarget`), else a detection in ``views`` whose surface
    lies within ``radius`` m of ``place`` (episode-frame (x, z): where the target was seen)."""
    if isinstance(detector, ConfirmsTarget):
        return bool(detector.confirm(target, views))
    detections = detector.detect(target, views)
    if not detections:
        return False
    points = target_surface_points(detections, views)
    if len(points) == 0:
        return True  # seen again, without depth to place it: the detector's word stands
    return bool(np.min(np.linalg.norm(points - np.asarray(place)[None, :], axis=1)) <= radius)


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
