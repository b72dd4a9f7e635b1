"""Reinforcement-learning environments over the batched simulator.

:class:`NavVecEnv` is a stable-baselines3 ``VecEnv`` whose B environments are the B
robots of one :class:`~cprm.nav.sim.NavSim`: a step is one simulator call, not B
Python environments. :class:`NavEnv` is the same task as a single Gymnasium
environment, for tools that want ``gymnasium.Env``.

The action is the normalised command ``a`` in ``[-1, 1]^2`` (SB3's Gaussian policies
work best with symmetric bounds): ``v = v_max (a_0 + 1) / 2``, ``w = w_max a_1``. The
observation is :meth:`NavSim.observe`'s. Each episode draws a floor, a start and a
reachable goal at a straight-line distance in the current ``goal_range`` (the
curriculum widens it during training). Given :class:`~cprm.nav.geodesic.GoalFields`,
the goal comes from that pool instead and progress is paid along the shortest way.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig
from cprm.nav.floors import FloorSet
from cprm.nav.geodesic import GoalFields
from cprm.nav.sim import NavSim


def commands(action: NDArray[Any], config: NavConfig) -> NDArray[np.float64]:
    """``(v, w)`` for normalised actions in ``[-1, 1]^2`` (clipped there first)."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1, 2), -1.0, 1.0)
    return np.column_stack([config.robot.v_max * (a[:, 0] + 1.0) / 2.0, config.robot.w_max * a[:, 1]])


def spaces(config: NavConfig) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """The observation and action spaces."""
    obs = gym.spaces.Box(-2.0, 2.0, (config.observation_size,), np.float32)
    act = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    return obs, act


def check_goal_range(goal_range: tuple[float, float]) -> tuple[float, float]:
    lo, hi = (float(v) for v in goal_range)
    if not (0 < lo <= hi and np.isfinite(hi)):
        raise CprmInputError(f"goal_range must be 0 < low <= high, got {goal_range}", field="goal_range")
    return lo, hi


class NavVecEnv(VecEnv):
    """``n_envs`` robots as an SB3 vectorized environment with automatic resets.

    On a robot's last step its info holds ``terminal_observation``,
    ``TimeLimit.truncated`` (SB3 bootstraps the value of timed-out episodes) and
    ``is_success``; the observation returned is the first of its next episode.
    """

    def __init__(self, floors: FloorSet, config: NavConfig | None = None, n_envs: int = 64,
                 goal_range: tuple[float, float] = (1.0, 10.0), seed: int = 0, goal_fields: GoalFields | None = None):
        self.config = config or NavConfig()
        self.sim = NavSim(floors, self.config, n_envs, np.random.default_rng(seed))
        if goal_fields is not None and goal_fields.floors is not floors:
            raise CprmInputError("goal_fields were computed for another floor set", field="goal_fields")
        self.sim.goal_fields = goal_fields
        self.render_mode = None
        obs_space, act_space = spaces(self.config)
        super().__init__(n_envs, obs_space, act_space)
        self.goal_range = check_goal_range(goal_range)
        self._actions = np.zeros((n_envs, 2))
        self._returns = np.zeros(n_envs)
        self._lengths = np.zeros(n_envs, dtype=np.int64)
        #: Outcomes of finished episodes since the last :meth:`pop_outcomes`.
        self.outcomes: list[tuple[bool, bool, float]] = []

    def _new_episodes(self, idx: NDArray[np.intp]) -> None:
        if self.sim.goal_fields is not None:
            self.sim.sample_pool_episodes(idx, self.goal_range[0], self.goal_range[1])
        else:
            floors = self.sim.rng.integers(0, self.sim.floors.n_floors, idx.size)
            self.sim.sample_episodes(idx, self.goal_range[0], self.goal_range[1], floors)
        self._returns[idx] = 0.0
        self._lengths[idx] = 0

    def reset(self) -> NDArray[np.float32]:
        if self._seeds and self._seeds[0] is not None:
            self.sim.rng = np.random.default_rng(self._seeds[0])
        self._reset_seeds()
        self._new_episodes(np.arange(self.num_envs))
        return self.sim.observe()

    def step_async(self, actions: NDArray[Any]) -> None:
        self._actions = commands(actions, self.config)

    def step_wait(self) -> VecEnvStepReturn:
        result = self.sim.step(self._actions)
        obs = result.observation
        done = result.done
        self._returns += result.reward
        self._lengths += 1
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        finished = np.flatnonzero(done)
        if finished.size:
            for k in finished:
                infos[k] = {
                    "terminal_observation": obs[k].copy(),
                    "TimeLimit.truncated": bool(result.timed_out[k]),
                    "is_success": bool(result.reached[k]),
                    "episode": {"r": float(self._returns[k]), "l": int(self._lengths[k])},
                }
                self.outcomes.append((bool(result.reached[k]), bool(result.collided[k]), float(self._returns[k])))
            self._new_episodes(finished)
            obs[finished] = self.sim.observe(finished)
        return obs, result.reward.astype(np.float32), done, infos

    def pop_outcomes(self) -> list[tuple[bool, bool, float]]:
        """(reached, collided, return) of the episodes finished since the last call."""
        out, self.outcomes = self.outcomes, []
        return out

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class NavEnv(gym.Env):
    """One robot as a Gymnasium environment (the batched core with B = 1)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, floors: FloorSet, config: NavConfig | None = None, goal_range: tuple[float, float] = (1.0, 10.0)):
        self.config = config or NavConfig()
        self.floors = floors
        self.goal_range = check_goal_range(goal_range)
        self.observation_space, self.action_space = spaces(self.config)
        self.sim = NavSim(floors, self.config, 1, np.random.default_rng())

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        self.sim.rng = self.np_random
        floor = self.np_random.integers(0, self.floors.n_floors, 1)
        self.sim.sample_episodes(np.arange(1), self.goal_range[0], self.goal_range[1], floor)
        return self.sim.observe()[0], {}

    def step(self, action: NDArray[Any]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        r = self.sim.step(commands(action, self.config))
        info = {"is_success": bool(r.reached[0]), "collided": bool(r.collided[0])}
        return r.observation[0], float(r.reward[0]), bool(r.reached[0] or r.collided[0]), bool(r.timed_out[0]), info
