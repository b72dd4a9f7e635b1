"""The batched navigation simulator: B unicycle discs on packed floors, one call a step.

Everything is arrays over robots, so a step costs a few numpy operations plus two
compiled loops (clearance and lidar), whatever B is. Episodes are per robot: a robot
that reaches its goal, hits a wall or runs out of time is *done*, and the caller resets
the robots it chooses (:meth:`NavSim.reset`), as a vectorized RL environment does.

Dynamics: the noisy command ``(v, w)`` is held for ``dt``; the pose moves along the arc
(midpoint rule, exact for straight lines). Collision is tested at the end of each step:
a step moves at most ``v_max * dt = 0.2`` m, under the disc's diameter, so the disc
cannot pass through a wall between two tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig
from cprm.nav.floors import FloatArray, FloorSet
from cprm.nav.geodesic import GoalFields

BoolArray = NDArray[np.bool_]


@dataclass
class StepResult:
    """What one step returns, per robot."""

    observation: NDArray[np.float32]
    reward: FloatArray
    reached: BoolArray
    collided: BoolArray
    timed_out: BoolArray

    @property
    def done(self) -> BoolArray:
        return self.reached | self.collided | self.timed_out


def wrap_angle(a: FloatArray) -> FloatArray:
    """Angles in ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class NavSim:
    """``batch`` robots on ``floors``; the state lives in public arrays of length B."""

    def __init__(self, floors: FloorSet, config: NavConfig | None = None, batch: int = 1,
                 rng: np.random.Generator | int | None = None):
        self.floors = floors
        self.config = config or NavConfig()
        if abs(self.config.robot.radius - floors.robot_radius) > 1e-12:
            raise CprmInputError(f"the floors were prepared for radius {floors.robot_radius}, the robot has "
                                 f"{self.config.robot.radius}", field="radius")
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise CprmInputError(f"batch must be an integer >= 1, got {batch!r}", field="batch")
        self.batch = int(batch)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.angles = self.config.lidar.angles()
        b = self.batch
        self.floor = np.zeros(b, dtype=np.int64)
        self.pose = np.zeros((b, 3))
        self.goal = np.zeros((b, 2))
        #: The goal as the robot believes it (noisy, drawn per goal).
        self.goal_estimate = np.zeros((b, 2))
        self.last_action = np.zeros((b, 2))
        self.steps = np.zeros(b, dtype=np.int64)
        self.step_limit = np.ones(b, dtype=np.int64)
        #: Pool goals with geodesic fields (training); a robot whose ``goal_field`` is
        #: one of them is paid for progress along the shortest way, others straight.
        self.goal_fields: GoalFields | None = None
        self.goal_field = np.full(b, -1, dtype=np.int64)
        self._distance = np.zeros(b)
        #: The scans in the observation, newest first; a fresh episode's first
        #: observation fills them all with its one scan.
        self._scans = np.zeros((b, self.config.lidar.history, self.config.lidar.rays), dtype=np.float32)
        self._fresh = np.ones(b, dtype=bool)
        #: The trail: each robot's last positions in a ring indexed by its own step
        #: count since :meth:`reset` (``_tick``), long enough for the longest lag.
        self._lags = np.asarray(self.config.trail_steps, dtype=np.int64)
        self._ring = int(self._lags.max(initial=0)) + 1
        self._trail = np.zeros((b, self._ring, 2))
        self._tick = np.zeros(b, dtype=np.int64)

    # -- episodes ---------------------------------------------------------------------

    def reset(self, which: NDArray[np.intp] | BoolArray, pose: FloatArray, goal: FloatArray,
              floor: NDArray[np.int64] | int | None = None, goal_field: NDArray[np.intp] | None = None) -> None:
        """Start new episodes for robots ``which`` (indices or a mask) at ``pose[k, 3]``
        towards ``goal[k, 2]``, optionally on other floors. ``goal_field[k]`` names the
        goal's entry in :attr:`goal_fields` (its geodesic field), or -1 for none."""
        idx = np.flatnonzero(which) if np.asarray(which).dtype == np.bool_ else np.asarray(which, dtype=np.intp)
        if idx.size == 0:
            return
        if floor is not None:
            self.floor[idx] = floor
        self.pose[idx] = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
        self.goal[idx] = np.asarray(goal, dtype=np.float64).reshape(-1, 2)
        noise = self.config.noise.goal_std
        self.goal_estimate[idx] = self.goal[idx] + (self.rng.normal(0.0, noise, (idx.size, 2)) if noise else 0.0)
        self.last_action[idx] = 0.0
        self.steps[idx] = 0
        self._fresh[idx] = True
        self._restart_trail(idx)
        self.goal_field[idx] = -1 if goal_field is None else goal_field
        if (self.goal_field[idx] >= 0).any() and self.goal_fields is None:
            raise CprmInputError("goal_field names a geodesic field, but the simulator holds none", field="goal_field")
        straight = np.linalg.norm(self.goal[idx] - self.pose[idx, :2], axis=1)
        self.step_limit[idx] = self.time_limit(straight)
        self._distance[idx] = self._progress_distance(idx, self.pose[idx, :2], straight)

    def retarget(self, which: NDArray[np.intp], goal: FloatArray) -> None:
        """Give robots ``which`` a new goal without stopping them (the next waypoint of
        a path): the pose and last command stay, the step count and time limit restart,
        and so does the trail. Where the robot was on its way to the last waypoint says
        nothing about the way to this one, and a leg then starts as the roadmap's edge
        tests start (``test_trail_restarts_at_a_new_waypoint``)."""
        idx = np.asarray(which, dtype=np.intp)
        if idx.size == 0:
            return
        self._restart_trail(idx)
        self.goal[idx] = np.asarray(goal, dtype=np.float64).reshape(-1, 2)
        noise = self.config.noise.goal_std
        self.goal_estimate[idx] = self.goal[idx] + (self.rng.normal(0.0, noise, (idx.size, 2)) if noise else 0.0)
        self.steps[idx] = 0
        self.goal_field[idx] = -1
        self._distance[idx] = np.linalg.norm(self.goal[idx] - self.pose[idx, :2], axis=1)
        self.step_limit[idx] = self.time_limit(self._distance[idx])

    def _restart_trail(self, idx: NDArray[np.intp]) -> None:
        """Robots ``idx`` remember only where they stand now, as if they had stood there."""
        self._trail[idx] = self.pose[idx, None, :2]
        self._tick[idx] = 0

    def _progress_distance(self, idx: NDArray[np.intp], xy: FloatArray, straight: FloatArray) -> FloatArray:
        """How far robots ``idx`` at ``xy`` are from their goals, for the progress reward:
        along the shortest way where the goal has a geodesic field, else ``straight``."""
        d = np.array(straight, dtype=np.float64)
        field = self.goal_field[idx]
        geo = np.flatnonzero(field >= 0)
        if geo.size and self.goal_fields is not None:
            d[geo] = self.goal_fields.distance(field[geo], xy[geo])
        return d

    def time_limit(self, distance: FloatArray) -> NDArray[np.int64]:
        """Steps an episode over ``distance`` metres may take."""
        c = self.config
        return np.ceil(c.time_limit_seconds(distance) / c.robot.dt).astype(np.int64)

    def sample_episodes(self, which: NDArray[np.intp], distance_lo: FloatArray | float, distance_hi: FloatArray | float,
                        floor: NDArray[np.int64] | None = None) -> BoolArray:
        """Reset robots ``which`` to random starts (random headings) and reachable goals
        at straight-line distances in ``[lo, hi]``; returns which found such a goal."""
        idx = np.asarray(which, dtype=np.intp)
        f = self.floor[idx] if floor is None else np.asarray(floor, dtype=np.int64)
        xy, cells = self.floors.sample_starts(self.rng, f, idx.size)
        goal, found = self.floors.sample_goals(self.rng, f, cells, distance_lo, distance_hi)
        heading = self.rng.uniform(-np.pi, np.pi, idx.size)
        self.reset(idx, np.column_stack([xy, heading]), goal, f)
        return found

    def sample_pool_episodes(self, which: NDArray[np.intp], distance_lo: float, distance_hi: float) -> BoolArray:
        """Reset robots ``which`` towards random goals of :attr:`goal_fields`, from
        random starts (random headings) in the goal's region at straight-line distances
        in ``[lo, hi]``; returns which found such a start."""
        if self.goal_fields is None:
            raise CprmInputError("the simulator holds no goal pool to sample from", field="goal_fields")
        idx = np.asarray(which, dtype=np.intp)
        pool = self.goal_fields.sample(self.rng, idx.size)
        f = self.goal_fields.floor[pool]
        cells = self.goal_fields.cell[pool]
        # the start is drawn around the goal the way a goal is drawn around a start
        xy, found = self.floors.sample_goals(self.rng, f, cells, distance_lo, distance_hi)
        heading = self.rng.uniform(-np.pi, np.pi, idx.size)
        self.reset(idx, np.column_stack([xy, heading]), self.floors.free_xy[cells], f, goal_field=pool)
        return found

    # -- sensing ----------------------------------------------------------------------

    def observe(self, which: NDArray[np.intp] | None = None) -> NDArray[np.float32]:
        """Observations ``float32[k, config.observation_size]``: noisy ranges over
        ``max_range`` (this step's scan, then the earlier ones), the goal's distance over
        ``goal_scale`` and the cosine and sine of its bearing in the (noisy) estimated
        robot frame, and the last command over its limits. Between the scans and the
        goal, the trail: for each lag, where the robot was then, in the estimated robot
        frame, over the farthest it can drive in that time (so within ``[-1, 1]``).
        Observing again without a step rescans; the earlier scans stay."""
        c = self.config
        idx = np.arange(self.batch) if which is None else np.asarray(which, dtype=np.intp)
        k = idx.size
        pose = self.pose[idx]
        ranges = self.floors.lidar(pose, self.floor[idx], self.angles, c.lidar.max_range, c.lidar.exact)
        n = c.noise
        if n.lidar_std:
            ranges = ranges + self.rng.normal(0.0, n.lidar_std, ranges.shape)
        estimate = pose
        if n.position_std or n.heading_std:
            estimate = pose + self.rng.normal(0.0, 1.0, (k, 3)) * np.array([n.position_std, n.position_std, n.heading_std])
        rel = self.goal_estimate[idx] - estimate[:, :2]
        dist = np.linalg.norm(rel, axis=1)
        bearing = np.arctan2(rel[:, 1], rel[:, 0]) - estimate[:, 2]
        scan = np.clip(ranges, 0.0, c.lidar.max_range) / c.lidar.max_range
        fresh = self._fresh[idx]
        self._scans[idx[fresh]] = scan[fresh, None, :]
        self._fresh[idx] = False
        self._scans[idx, 0] = scan
        obs = np.empty((k, c.observation_size), dtype=np.float32)
        scans = c.lidar.rays * c.lidar.history
        obs[:, :scans] = self._scans[idx].reshape(k, -1)
        if self._lags.size:
            past = self._trail[idx[:, None], (self._tick[idx, None] - self._lags) % self._ring] - estimate[:, None, :2]
            cos, sin = np.cos(estimate[:, 2:3]), np.sin(estimate[:, 2:3])
            reach = c.robot.v_max * c.robot.dt * self._lags
            local = np.stack([cos * past[..., 0] + sin * past[..., 1], cos * past[..., 1] - sin * past[..., 0]], axis=2)
            obs[:, scans: scans + 2 * self._lags.size] = (local / reach[:, None]).reshape(k, -1)
        obs[:, -5] = np.minimum(dist / c.goal_scale, 2.0)
        obs[:, -4] = np.cos(bearing)
        obs[:, -3] = np.sin(bearing)
        obs[:, -2] = self.last_action[idx, 0] / c.robot.v_max
        obs[:, -1] = self.last_action[idx, 1] / c.robot.w_max
        return obs

    # -- dynamics ---------------------------------------------------------------------

    def step(self, action: FloatArray, which: NDArray[np.intp] | None = None) -> StepResult:
        """Apply commands ``action[k, 2]`` (v, w; clipped to the limits, then noised) to
        robots ``which`` (all by default) for one ``dt``, and observe them again."""
        c, r = self.config, self.config.robot
        idx = np.arange(self.batch) if which is None else np.asarray(which, dtype=np.intp)
        a = np.asarray(action, dtype=np.float64).reshape(idx.size, 2)
        if not np.all(np.isfinite(a)):
            raise CprmInputError("actions must be finite numbers")
        v = np.clip(a[:, 0], 0.0, r.v_max)
        w = np.clip(a[:, 1], -r.w_max, r.w_max)
        self.last_action[idx] = np.column_stack([v, w])
        if c.lidar.history > 1:  # this step's scan becomes the one before
            self._scans[idx, 1:] = self._scans[idx, :-1]
        if c.noise.v_std:
            v = np.clip(v + self.rng.normal(0.0, c.noise.v_std, idx.size), 0.0, r.v_max)
        if c.noise.w_std:
            w = np.clip(w + self.rng.normal(0.0, c.noise.w_std, idx.size), -r.w_max, r.w_max)
        pose = self.pose[idx]
        mid = pose[:, 2] + 0.5 * w * r.dt
        pose[:, 0] += v * r.dt * np.cos(mid)
        pose[:, 1] += v * r.dt * np.sin(mid)
        pose[:, 2] = wrap_angle(pose[:, 2] + w * r.dt)
        self.pose[idx] = pose
        self.steps[idx] += 1
        if self._lags.size:
            self._tick[idx] += 1
            self._trail[idx, self._tick[idx] % self._ring] = pose[:, :2]

        clear = self.floors.clearance(pose[:, :2], self.floor[idx])
        collided = clear < r.radius
        dist = np.linalg.norm(self.goal[idx] - pose[:, :2], axis=1)
        reached = (dist <= r.goal_tolerance) & ~collided
        timed_out = (self.steps[idx] >= self.step_limit[idx]) & ~reached & ~collided

        rw = c.reward
        progress_dist = self._progress_distance(idx, pose[:, :2], dist)
        reward = rw.progress * (self._distance[idx] - progress_dist)
        reward -= rw.clearance * np.clip(rw.clearance_margin - (clear - r.radius), 0.0, rw.clearance_margin)
        reward -= rw.step + rw.turn * np.abs(w) / r.w_max
        reward += np.where(reached, rw.goal, 0.0) + np.where(collided, rw.collision, 0.0)
        self._distance[idx] = progress_dist
        return StepResult(self.observe(idx), reward, reached, collided, timed_out)
