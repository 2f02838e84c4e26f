"""The ImagineNav agent's place memory: keyframes, the options it left behind, where it has been.

Mapless in spirit: nothing here is a metric map handed to the planner. The memory keeps

- **the trail**: the agent's odometry positions (episode frame), a point each time it has moved
  :data:`TRAIL_SPACING_M`, with the step it was there; it says whether a place is explored
  (within ``explored_radius`` of the trail) and how many steps ago the agent was last there;
- **keyframes**, kept selectively at planning cycles: a new one where no kept keyframe within
  ``keyframe_spacing`` looks alike (a small grey-level descriptor of the panorama); each holds its
  pose, step, a thumbnail of its forward view, the options offered there and the one taken. At most
  ``max_keyframes`` are kept; the one whose removal shortens the chain least (and leaves no option
  behind) goes first;
- **candidates**: options offered and not taken, each with its episode-frame waypoint, its
  (imagined) view and the keyframe it was offered at. One is dropped once the trail reaches its
  waypoint (the place is explored) or when more than ``max_candidates`` are kept (the oldest).

When the current area is exhausted, :meth:`PlaceMemory.route_to` routes a backtrack keyframe to
keyframe (the agent walked between consecutive keyframes; the point-goal controller's local grid
treats unknown space as free, so a long leg in one go would cut through walls it has not seen).
Imports numpy and ``core`` only.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from imaginenav.core.geometry import RelativePose
from imaginenav.core.types import View

__all__ = [
    "MEMORY_KINDS",
    "MEMORY_AGENT_OPTIONS",
    "TRAIL_SPACING_M",
    "OptionMemory",
    "Keyframe",
    "Candidate",
    "PlaceMemory",
    "view_descriptor",
]

MEMORY_KINDS = ("none", "revisit", "keyframes")
"""What the agent remembers: nothing; the recent cycle starts (the revisit filter, the default);
the place memory of this module (keyframes, candidates, backtracking; the revisit filter too)."""
MEMORY_AGENT_OPTIONS: dict[str, dict[str, object]] = {
    "none": {"memory": "none"},
    "revisit": {"memory": "revisit"},
    "keyframes": {"memory": "keyframes", "confirm_stop": True},
}
"""The ImagineNav agent's options each memory choice sets (``--memory``, the ``-memory-<kind>``
method suffixes): ``keyframes`` comes with the check before stopping."""
TRAIL_SPACING_M = 0.25
"""The trail gets a point each time the agent has moved this far (one forward step)."""
_DESCRIPTOR_SIZE = 8
"""Descriptor: each view reduced to this many grey-level cells a side."""


@dataclass(frozen=True)
class OptionMemory:
    """What the memory says about one option's waypoint, for the planner."""

    explored: bool
    """The waypoint lies within the memory's ``explored_radius`` of where the agent has been."""
    steps_since_seen: int | None
    """Steps since the agent was last within that radius of it; None: never."""
    thumbnail: np.ndarray | None = field(default=None, repr=False, compare=False)
    """Explored: the forward view of the kept keyframe nearest the waypoint (what the agent saw
    there), for a VLM's strip of keyframes; None otherwise."""

    def describe(self) -> str:
        """One line a VLM can read."""
        if not self.explored or self.steps_since_seen is None:
            return "leads to space not visited yet"
        return f"leads back to explored space (visited {self.steps_since_seen} steps ago)"


@dataclass
class Keyframe:
    """A place the memory keeps."""

    index: int
    """Order of creation (never reused)."""
    step: int
    position: tuple[float, float]
    """Episode frame (right, forward) of the agent when it was kept."""
    heading: float
    descriptor: np.ndarray
    thumbnail: np.ndarray | None = None
    """The forward view's RGB, reduced (for a VLM's strip of keyframes)."""
    offered: list[str] = field(default_factory=list)
    """Labels of the options offered there."""
    taken: str | None = None
    """The label of the option taken there (None: none, e.g. a backtrack started there)."""


@dataclass
class Candidate:
    """An option offered and not taken."""

    goal: tuple[float, float]
    """Episode frame (right, forward) of its waypoint."""
    view: View
    """The (imagined) view the planner was shown."""
    keyframe: int
    """Index of the keyframe it was offered at (or nearest to)."""
    step: int
    label: str


def view_descriptor(views: Sequence[View]) -> np.ndarray:
    """A unit vector of the panorama's grey levels, :data:`_DESCRIPTOR_SIZE` cells a side per view
    (zero mean, so that lighting moves it little)."""
    cells = []
    for view in views:
        grey = np.asarray(view.rgb, dtype=np.float32).mean(axis=-1)
        h, w = grey.shape
        rows = np.array_split(np.arange(h), _DESCRIPTOR_SIZE)
        cols = np.array_split(np.arange(w), _DESCRIPTOR_SIZE)
        cells.append(np.array([[grey[np.ix_(r, c)].mean() for c in cols] for r in rows]).ravel())
    d = np.concatenate(cells) if cells else np.zeros(1, np.float32)
    d = d - d.mean()
    norm = float(np.linalg.norm(d))
    return d / norm if norm > 0 else d


def _thumbnail(view: View, size: int) -> np.ndarray:
    """The view's RGB reduced to about ``size`` pixels a side by striding (a picture, not a measurement)."""
    rgb = np.asarray(view.rgb)
    stride = max(1, int(math.ceil(max(rgb.shape[:2]) / size)))
    return rgb[::stride, ::stride].copy()


class PlaceMemory:
    """Keyframes, candidates and the trail of one episode (see the module docstring)."""

    def __init__(
        self,
        *,
        keyframe_spacing: float = 1.5,
        max_keyframes: int = 20,
        similar_view: float = 0.9,
        explored_radius: float = 1.0,
        max_candidates: int = 24,
        thumbnail_px: int = 64,
    ) -> None:
        if keyframe_spacing <= 0 or explored_radius <= 0:
            raise ValueError("PlaceMemory: keyframe_spacing and explored_radius must be positive")
        if max_keyframes < 2 or max_candidates < 1:
            raise ValueError("PlaceMemory: max_keyframes must be at least 2 and max_candidates at least 1")
        self.keyframe_spacing = float(keyframe_spacing)
        self.max_keyframes = int(max_keyframes)
        self.similar_view = float(similar_view)
        self.explored_radius = float(explored_radius)
        self.max_candidates = int(max_candidates)
        self.thumbnail_px = int(thumbnail_px)
        self.keyframes: list[Keyframe] = []
        self.candidates: list[Candidate] = []
        self._trail: list[tuple[float, float]] = []
        self._trail_steps: list[int] = []
        self._created = 0

    # ------------------------------------------------------------------ the trail
    def note_position(self, pose: RelativePose, step: int) -> None:
        """The agent is at ``pose`` (episode frame) at ``step``; drops the candidates it reaches."""
        here = (float(pose.dx), float(pose.dy))
        if self._trail and math.dist(self._trail[-1], here) < TRAIL_SPACING_M:
            self._trail_steps[-1] = step  # still here: last seen now
            return
        self._trail.append(here)
        self._trail_steps.append(step)
        r2 = self.explored_radius**2
        self.candidates = [c for c in self.candidates if (c.goal[0] - here[0]) ** 2 + (c.goal[1] - here[1]) ** 2 >= r2]

    def recall(self, point: tuple[float, float], step: int) -> OptionMemory:
        """Whether ``point`` (episode frame) is explored, and since how many steps."""
        if not self._trail:
            return OptionMemory(False, None)
        trail = np.asarray(self._trail)
        near = np.hypot(trail[:, 0] - point[0], trail[:, 1] - point[1]) < self.explored_radius
        if not near.any():
            return OptionMemory(False, None)
        last = max(s for s, n in zip(self._trail_steps, near) if n)
        thumbnail = None
        if self.keyframes:
            nearest = min(self.keyframes, key=lambda k: math.dist(k.position, point))
            if math.dist(nearest.position, point) < self.keyframe_spacing:
                thumbnail = nearest.thumbnail
        return OptionMemory(True, max(0, step - last), thumbnail)

    # ------------------------------------------------------------------ keyframes and candidates
    def observe_cycle(
        self,
        *,
        step: int,
        pose: RelativePose,
        views: Sequence[View],
        offered: Sequence[tuple[str, tuple[float, float], View]],
        taken: str | None,
    ) -> Keyframe:
        """A planning cycle at ``pose``: keep a keyframe if the place is new (or looks new), and the
        options ``offered`` (label, episode-frame waypoint, view) other than ``taken`` as candidates
        (unless their waypoint is explored already). Returns the keyframe the cycle belongs to."""
        here = (float(pose.dx), float(pose.dy))
        descriptor = view_descriptor(views)
        keyframe = self._alike_nearby(here, descriptor)
        if keyframe is None:
            keyframe = Keyframe(
                index=self._created,
                step=step,
                position=here,
                heading=float(pose.theta),
                descriptor=descriptor,
                thumbnail=_thumbnail(views[0], self.thumbnail_px) if views else None,
            )
            self._created += 1
            self.keyframes.append(keyframe)
        keyframe.offered = [label for label, _, _ in offered]
        keyframe.taken = taken
        for label, goal, view in offered:
            if label == taken or self.recall(goal, step).explored:
                continue
            self.candidates.append(Candidate(goal=goal, view=view, keyframe=keyframe.index, step=step, label=label))
        if len(self.candidates) > self.max_candidates:
            self.candidates = self.candidates[-self.max_candidates :]
        while len(self.keyframes) > self.max_keyframes:
            self._evict()
        return keyframe

    def _alike_nearby(self, here: tuple[float, float], descriptor: np.ndarray) -> Keyframe | None:
        """The nearest kept keyframe within ``keyframe_spacing`` whose view looks alike, or None."""
        best, best_distance = None, math.inf
        for k in self.keyframes:
            d = math.dist(k.position, here)
            alike = k.descriptor.shape == descriptor.shape and float(k.descriptor @ descriptor) >= self.similar_view
            if d < self.keyframe_spacing and alike and d < best_distance:
                best, best_distance = k, d
        return best

    def _evict(self) -> None:
        """Drop the keyframe whose removal adds least to the chain (the first and the last stay),
        preferring one no candidate was offered at; its candidates move to a neighbour."""
        kf = self.keyframes
        with_candidates = {c.keyframe for c in self.candidates}

        def cost(i: int) -> tuple[bool, float]:
            detour = math.dist(kf[i - 1].position, kf[i].position) + math.dist(kf[i].position, kf[i + 1].position)
            return (kf[i].index in with_candidates, detour - math.dist(kf[i - 1].position, kf[i + 1].position))

        drop = min(range(1, len(kf) - 1), key=cost)
        gone, neighbour = kf[drop], kf[drop - 1]
        for c in self.candidates:
            if c.keyframe == gone.index:
                c.keyframe = neighbour.index
        del kf[drop]

    # ------------------------------------------------------------------ backtracking
    def route_to(self, candidate: Candidate, here: RelativePose) -> list[tuple[float, float]]:
        """Episode-frame waypoints from ``here`` to ``candidate``'s waypoint: the shortest chain of
        keyframes from the one nearest ``here`` to the one it was offered at (consecutive keyframes,
        and any two within ``keyframe_spacing``, are linked), then the waypoint itself. Keyframes
        within ``explored_radius`` of ``here`` are skipped."""
        position = (float(here.dx), float(here.dy))
        by_index = {k.index: i for i, k in enumerate(self.keyframes)}
        if not self.keyframes or candidate.keyframe not in by_index:
            return [candidate.goal]
        points = [k.position for k in self.keyframes]
        start = min(range(len(points)), key=lambda i: math.dist(points[i], position))
        goal = by_index[candidate.keyframe]
        path = _shortest_chain(points, start, goal, self.keyframe_spacing)
        legs = [points[i] for i in path if math.dist(points[i], position) >= self.explored_radius]
        return [*legs, candidate.goal]

    def take(self, candidate: Candidate) -> None:
        """The agent sets out for ``candidate``: it is no longer left behind."""
        self.candidates = [c for c in self.candidates if c is not candidate]


def _shortest_chain(points: Sequence[tuple[float, float]], start: int, goal: int, link: float) -> list[int]:
    """Dijkstra over keyframes: edges between consecutive ones and between any two within ``link`` m."""
    n = len(points)
    dist = [math.inf] * n
    previous = [-1] * n
    dist[start] = 0.0
    queue = [(0.0, start)]
    while queue:
        d, i = heapq.heappop(queue)
        if d > dist[i]:
            continue
        if i == goal:
            break
        neighbours = {j for j in (i - 1, i + 1) if 0 <= j < n}
        neighbours |= {j for j in range(n) if j != i and math.dist(points[i], points[j]) < link}
        for j in neighbours:
            nd = d + math.dist(points[i], points[j])
            if nd < dist[j]:
                dist[j], previous[j] = nd, i
                heapq.heappush(queue, (nd, j))
    path = [goal]
    while path[-1] != start and previous[path[-1]] >= 0:
        path.append(previous[path[-1]])
    return path[::-1]
