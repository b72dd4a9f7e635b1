"""Typed configuration of the navigation simulator: robot, lidar, noise and reward.

The values are our model of a Fetch-like base, documented here because the paper
gives the robot and sensor but not the numbers of its noise or reward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from cprm.errors import CprmInputError


def check_positive(obj: Any, *names: str, zero_ok: bool = False) -> None:
    """One line naming the first of ``obj``'s fields ``names`` that is not a finite
    positive (or, ``zero_ok``, non-negative) number."""
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
            what = "a non-negative" if zero_ok else "a positive"
            raise CprmInputError(f"{name} must be {what} number, got {v!r}", field=name)


@dataclass
class RobotConfig:
    """A differential-drive disc moving as a unicycle."""

    #: Disc radius (m); the Fetch base is about 0.3 m.
    radius: float = 0.3
    #: Control period (s).
    dt: float = 0.2
    #: Forward speed range is ``[0, v_max]`` (m/s) and turn rate ``[-w_max, w_max]`` (rad/s).
    v_max: float = 1.0
    w_max: float = 1.0
    #: A goal is reached within this distance of the robot's centre (m).
    goal_tolerance: float = 0.3

    def __post_init__(self) -> None:
        check_positive(self, "radius", "dt", "v_max", "w_max", "goal_tolerance")


@dataclass
class LidarConfig:
    """A planar laser like the Fetch base's: ``rays`` beams over ``fov_deg``."""

    rays: int = 64
    fov_deg: float = 220.0
    #: Ranges are capped here (m); the policy sees ``range / max_range``.
    max_range: float = 5.0
    #: Exact grid traversal (Amanatides-Woo) or sphere tracing on the distance field.
    exact: bool = True
    #: Scans in the observation: the current one and the ``history - 1`` before it, one
    #: per step, so a reactive policy keeps a wall in mind for a moment after it turns
    #: out of the field of view.
    history: int = 1

    def __post_init__(self) -> None:
        for name in ("rays", "history"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise CprmInputError(f"{name} must be an integer >= 1, got {v!r}", field=name)
        check_positive(self, "fov_deg", "max_range")
        if self.fov_deg > 360:
            raise CprmInputError(f"fov_deg must be at most 360, got {self.fov_deg}", field="fov_deg")

    def angles(self) -> Any:
        """Beam angles in the robot frame, evenly spread over the field of view."""
        import numpy as np

        half = math.radians(self.fov_deg) / 2
        # a full circle would put the first and last beam on the same direction
        return np.linspace(-half, half, self.rays, endpoint=self.fov_deg < 360)


@dataclass
class NoiseConfig:
    """Our noise model: independent Gaussians, drawn fresh every step.

    * ``lidar_std``: on each range (m), before capping to ``[0, max_range]``;
    * ``v_std``, ``w_std``: on the commanded speed and turn rate, before their limits;
    * ``position_std``, ``heading_std``: on the pose estimate the goal is expressed in;
    * ``goal_std``: on the goal position estimate (m), drawn once per goal.
    """

    lidar_std: float = 0.03
    v_std: float = 0.05
    w_std: float = 0.1
    position_std: float = 0.05
    heading_std: float = 0.03
    goal_std: float = 0.05

    def __post_init__(self) -> None:
        check_positive(self, *(f.name for f in fields(self)), zero_ok=True)

    @classmethod
    def none(cls) -> NoiseConfig:
        """No noise at all (for tests and noise-free baselines)."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass
class RewardConfig:
    """Our reward, per step: ``goal`` on arrival, ``collision`` on a hit (both end the
    episode), ``progress`` per metre gained towards the goal (straight-line distance, or
    the shortest way's where training gives the goal a geodesic field),
    ``-clearance`` times how far the gap to the nearest wall falls under
    ``clearance_margin`` (m), ``-step`` every step and ``-turn`` times ``|w| / w_max``."""

    goal: float = 10.0
    collision: float = -10.0
    progress: float = 1.0
    clearance: float = 0.5
    clearance_margin: float = 0.25
    step: float = 0.01
    turn: float = 0.01

    def __post_init__(self) -> None:
        check_positive(self, "clearance", "clearance_margin", "step", "turn", "progress", zero_ok=True)


@dataclass
class NavConfig:
    """Everything the simulator needs besides its floors."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    #: Goal distances are normalised by this in the observation (m).
    goal_scale: float = 10.0
    #: An episode may take ``time_factor`` times the straight-line time to its goal at
    #: full speed, plus ``time_slack`` seconds.
    time_factor: float = 3.0
    time_slack: float = 10.0
    #: Odometry memory: for each of these lags (s), where the robot was that long ago,
    #: in its current (estimated) frame. A policy without it cannot tell that it has
    #: been here before, and dithers at a wall between two ways round it.
    trail_seconds: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        for name, cls in (("robot", RobotConfig), ("lidar", LidarConfig), ("noise", NoiseConfig),
                          ("reward", RewardConfig)):
            if isinstance(getattr(self, name), dict):
                try:
                    setattr(self, name, cls(**getattr(self, name)))
                except TypeError as exc:
                    raise CprmInputError(f"{name}: {exc}", field=name) from None
            if not isinstance(getattr(self, name), cls):
                raise CprmInputError(f"{name} must be a {cls.__name__} or a table of its fields", field=name)
        check_positive(self, "goal_scale", "time_factor", "time_slack")
        self.trail_seconds = self._checked_trail()
        r = self.robot
        if r.v_max * r.dt >= 2 * r.radius:
            raise CprmInputError(f"a step moves up to v_max * dt = {r.v_max * r.dt:g} m, not under the robot's diameter "
                                 f"{2 * r.radius:g} m, so it could pass through a thin wall between collision tests",
                                 field="v_max")

    def _checked_trail(self) -> list[float]:
        t = self.trail_seconds
        if isinstance(t, (str, bytes)) or not isinstance(t, (list, tuple)):
            raise CprmInputError(f"trail_seconds must be a list of lags in seconds, got {t!r}", field="trail_seconds")
        for v in t:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or round(v / self.robot.dt) < 1 or v > 600:
                raise CprmInputError(f"trail_seconds holds {v!r}: each lag must be a number from one step "
                                     f"({self.robot.dt:g} s) to 600 s", field="trail_seconds")
        return [float(v) for v in t]

    @property
    def trail_steps(self) -> list[int]:
        """:attr:`trail_seconds` in whole steps."""
        return [round(t / self.robot.dt) for t in self.trail_seconds]

    def time_limit_seconds(self, distance: Any) -> Any:
        """Seconds an episode towards a goal ``distance`` metres away may take."""
        return self.time_factor * distance / self.robot.v_max + self.time_slack

    def without_noise(self) -> NavConfig:
        """This config with every noise term zero."""
        import dataclasses

        return dataclasses.replace(self, noise=NoiseConfig.none())

    @property
    def observation_size(self) -> int:
        """Ranges (newest scan first), then the trail (x, y per lag), then goal (distance,
        cos, sin of its bearing), then the last (v, w)."""
        return self.lidar.rays * self.lidar.history + 2 * len(self.trail_seconds) + 5
