"""Batched policy rollouts: many robots, each driven to its own goal, one network call
a step. Evaluation, PRM-RL edge tests and path execution are all this loop.

Robots that finish (goal, collision, time) leave the batch, so the cost follows the
robots still moving, not the slowest one times all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig
from cprm.nav.env import commands
from cprm.nav.floors import FloatArray, FloorSet
from cprm.nav.policy import NavPolicy
from cprm.nav.sim import NavSim


@dataclass
class RolloutResult:
    """Per robot: how its run ended, how long it took and how far it drove."""

    reached: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    steps: NDArray[np.int64]
    length: FloatArray
    #: ``traces[k]`` is robot k's ``(x, y, heading)`` after each step, start included
    #: (only when asked for).
    traces: list[FloatArray] | None = None
    #: Robots stopped because another of their group failed (``group`` rollouts only).
    aborted: NDArray[np.bool_] | None = None

    @property
    def timed_out(self) -> NDArray[np.bool_]:
        out = ~self.reached & ~self.collided
        return out if self.aborted is None else out & ~self.aborted


def rollout(policy: NavPolicy, floors: FloorSet, floor: NDArray[np.int64] | int, start: FloatArray,
            goal: FloatArray, rng: np.random.Generator, config: NavConfig | None = None,
            max_steps: NDArray[np.int64] | int | None = None, record: bool = False,
            batch: int = 16384, group: NDArray[np.int64] | None = None) -> RolloutResult:
    """Drive robots from ``start[n, 3]`` poses to ``goal[n, 2]`` with ``policy``.

    ``config`` sets the noise and limits (default: the policy's own). ``max_steps``
    defaults to the simulator's time limit for each straight-line distance. Robots are
    simulated ``batch`` at a time to bound memory.

    ``group[k]`` (non-negative ids) ties robots together for an all-or-nothing test: as
    soon as one robot of a group collides or runs out of time, the others of its group
    stop where they are (``aborted``), since the group has failed whatever they do.
    """
    cfg = config or policy.config
    start = np.asarray(start, dtype=np.float64).reshape(-1, 3)
    goal = np.asarray(goal, dtype=np.float64).reshape(-1, 2)
    n = len(start)
    floor_ids = np.broadcast_to(np.asarray(floor, dtype=np.int64), (n,))
    reached = np.zeros(n, dtype=bool)
    collided = np.zeros(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int64)
    length = np.zeros(n)
    traces: list[FloatArray] | None = [] if record else None
    grouped = group is not None
    groups = np.broadcast_to(np.asarray(group if grouped else 0, dtype=np.int64), (n,))
    failed = np.zeros(int(groups.max(initial=-1)) + 1, dtype=bool)  # per group id
    aborted = np.zeros(n, dtype=bool)
    for lo in range(0, n, batch):
        sl = slice(lo, min(n, lo + batch))
        m = sl.stop - sl.start
        sim = NavSim(floors, cfg, m, rng)
        sim.reset(np.arange(m), start[sl], goal[sl], floor_ids[sl])
        if max_steps is not None:
            sim.step_limit[:] = np.broadcast_to(np.asarray(max_steps, dtype=np.int64), (n,))[sl]
        active = np.arange(m)
        obs = sim.observe()
        if grouped:  # groups that failed in an earlier batch
            skip = failed[groups[lo + active]]
            aborted[lo + active[skip]] = True
            active, obs = active[~skip], obs[~skip]
        frames = [sim.pose.copy()] if record else []  # finished robots stand still in later frames
        while active.size:
            before = sim.pose[active, :2].copy()
            r = sim.step(commands(policy.act(obs), cfg), active)
            length[lo + active] += np.linalg.norm(sim.pose[active, :2] - before, axis=1)
            if record:
                frames.append(sim.pose.copy())
            done = r.done
            fin = active[done]
            reached[lo + fin] = r.reached[done]
            collided[lo + fin] = r.collided[done]
            steps[lo + fin] = sim.steps[fin]
            if grouped:
                failed[groups[lo + fin[~r.reached[done]]]] = True
                stop = failed[groups[lo + active]] & ~done
                aborted[lo + active[stop]] = True
                steps[lo + active[stop]] = sim.steps[active[stop]]
                done = done | stop
            active = active[~done]
            obs = r.observation[~done]
        if traces is not None:
            stack = np.stack(frames, axis=1)  # [robot, frame, 3]
            traces.extend(stack[k, : steps[lo + k] + 1] for k in range(m))
    return RolloutResult(reached, collided, steps, length, traces, aborted if grouped else None)


@dataclass
class ExecutionResult:
    """``trials`` runs of one path: per run, whether it arrived, and where it ended."""

    reached: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    #: Index of the waypoint each run was heading for when it ended (``len(path)`` if it arrived).
    waypoint: NDArray[np.int64]
    seconds: FloatArray
    traces: list[FloatArray]

    @property
    def success_rate(self) -> float:
        return float(self.reached.mean())


def execute_path(policy: NavPolicy, floors: FloorSet, floor: int, path: FloatArray, trials: int,
                 rng: np.random.Generator, config: NavConfig | None = None,
                 start_heading: float | None = None) -> ExecutionResult:
    """Run the policy waypoint to waypoint along ``path[m, 2]``, ``trials`` times at once.

    Each run starts at ``path[0]`` (heading ``start_heading``, or towards ``path[1]``)
    and switches to the next waypoint as soon as it is within the goal tolerance of the
    current one, without stopping; each leg has the simulator's time limit.
    """
    cfg = config or policy.config
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        raise CprmInputError("a path to execute needs at least 2 waypoints", field="path")
    heading = math.atan2(p[1, 1] - p[0, 1], p[1, 0] - p[0, 0]) if start_heading is None else start_heading
    sim = NavSim(floors, cfg, trials, rng)
    sim.reset(np.arange(trials), np.tile([p[0, 0], p[0, 1], heading], (trials, 1)), np.tile(p[1], (trials, 1)),
              np.full(trials, floor))
    target = np.ones(trials, dtype=np.int64)
    reached = np.zeros(trials, dtype=bool)
    collided = np.zeros(trials, dtype=bool)
    steps = np.zeros(trials, dtype=np.int64)
    frames = [sim.pose.copy()]  # finished runs stand still in later frames
    active = np.arange(trials)
    obs = sim.observe()
    while active.size:
        r = sim.step(commands(policy.act(obs), cfg), active)
        steps[active] += 1
        frames.append(sim.pose.copy())
        arrived = r.reached & (target[active] == len(p) - 1)
        onward = r.reached & ~arrived
        nxt = active[onward]
        target[nxt] += 1
        sim.retarget(nxt, p[target[nxt]])
        end = arrived | r.collided | r.timed_out
        reached[active[arrived]] = True
        collided[active[r.collided]] = True
        target[active[arrived]] = len(p)
        keep = ~end
        obs = r.observation[keep]
        if onward.any():  # the goal part of their observation must show the new waypoint
            moved = np.flatnonzero(onward[keep])
            obs[moved] = sim.observe(active[keep][moved])
        active = active[keep]
    stack = np.stack(frames, axis=1)
    return ExecutionResult(reached, collided, target, steps.astype(np.float64) * cfg.robot.dt,
                           [stack[k, : steps[k] + 1] for k in range(trials)])
