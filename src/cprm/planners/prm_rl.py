"""PRM-RL (Faust et al. 2018): a roadmap whose local planner is the navigation policy.

Nodes are free positions for the disc. A directed pair ``(i, j)`` is a candidate when
its endpoints lie within ``max_edge_length`` (the policy's range) and in the same
connected region of the floor; it becomes an edge only if **all** ``trials`` noisy
rollouts of the policy from ``i`` reach ``j`` without collision in time. Each trial
starts where and how a robot executing a path may arrive at ``i``: anywhere within the
goal tolerance of it (uniform over that disc, where free) and with a uniform heading
(``headings = "spread"``: one per slice of the circle). ``i -> j`` says nothing
about ``j -> i``: the two directions are tested separately, and the graph is directed.
An edge weighs its straight-line length, as in a PRM, so costs compare across local
planners; the mean distance its rollouts drove (which stops within the goal tolerance)
is kept beside it.

:class:`StraightLinePRM` is the same roadmap with straight-line edges (the paper's SL
ablation labels it). All candidate edges times all trials run as one batched simulation
(:func:`cprm.nav.rollout.rollout`). Queries link the start to the nodes it can reach and
the nodes that reach the goal by the same rule, then run Dijkstra; the roadmap itself
never changes, so one build serves many queries.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig
from cprm.nav.floors import FloatArray, FloorSet
from cprm.nav.policy import NavPolicy
from cprm.nav.rollout import rollout
from cprm.planners.base import BuildInfo, PlanResult, PRMConfig
from cprm.worlds.grid import GridWorld

HEADINGS = ("uniform", "spread")


@dataclass
class PRMRLConfig(PRMConfig):
    """PRM-RL's roadmap: ``n`` nodes, edges by ``trials`` rollouts within ``max_edge_length``."""

    n: int = 300
    #: Longest edge tried (m): the policy's range; the shipped policy is evaluated up to 10 m.
    max_edge_length: float = 5.0
    #: Rollouts per candidate edge; an edge is kept only if every one succeeds (paper: 20).
    trials: int = 20
    #: Roll out under the policy's noise model (``False``: noise-free rollouts).
    noise: bool = True
    #: Nodes clear the robot by this much more than its radius (m).
    node_margin: float = 0.1
    #: Link radius between roadmap nodes (m; ``None``: ``max_edge_length``). Critical
    #: PRM-RL links its ordinary nodes within this r_n and its critical ones, the start
    #: and the goal as far as the policy reaches (``max_edge_length``).
    radius: float | None = None
    #: Start headings of an edge's trials: ``"uniform"``, one independent draw per trial;
    #: ``"spread"``, one per equal slice of the circle (a random turn per pair). A path's
    #: robot arrives at a node with the heading its last edge gives it, and a policy
    #: can fail every time from a narrow band of headings that 20 independent draws
    #: miss with fair odds (a band of 1/8 of the circle, 7% of the time); spread
    #: headings never miss a band two slices wide (36 degrees at 20 trials).
    headings: str = "uniform"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.headings not in HEADINGS:
            raise CprmInputError(f"headings must be one of {', '.join(HEADINGS)}, got {self.headings!r}",
                                 field="headings")
        if not (self.max_edge_length > 0 and math.isfinite(self.max_edge_length)):
            raise CprmInputError(f"max_edge_length must be a positive number, got {self.max_edge_length}",
                                 field="max_edge_length")
        if isinstance(self.trials, bool) or not isinstance(self.trials, (int, np.integer)) or self.trials < 1:
            raise CprmInputError(f"trials must be an integer >= 1, got {self.trials!r}", field="trials")
        if self.radius is not None and not (0 < self.radius <= self.max_edge_length):
            raise CprmInputError(f"radius must lie in (0, max_edge_length={self.max_edge_length:g}], got {self.radius}",
                                 field="radius")

    @property
    def link_radius(self) -> float:
        return self.max_edge_length if self.radius is None else self.radius


class PolicyRoadmap:
    """Nodes (positions) and directed edges verified by rollouts."""

    def __init__(self, nodes: FloatArray, src: NDArray[np.intp], dst: NDArray[np.intp], driven: FloatArray,
                 candidates: int):
        self.nodes = nodes
        self.src, self.dst = src, dst
        self.weight = np.linalg.norm(nodes[dst] - nodes[src], axis=1)
        #: Mean distance the successful rollouts of each edge drove.
        self.driven = driven
        #: Directed pairs that were tried.
        self.candidates = candidates

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_edges(self) -> int:
        return len(self.src)

    def edges(self) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
        """Directed edges ``src -> dst`` and their weights."""
        return self.src, self.dst, self.weight

    def graph(self, extra: int = 0) -> sparse.csr_array:
        n = self.n_nodes + extra
        return sparse.csr_array((np.maximum(self.weight, 1e-12), (self.src, self.dst)), shape=(n, n))


@dataclass
class EdgeTest:
    """The outcome of testing directed pairs by rollouts."""

    successes: NDArray[np.int64]
    mean_length: FloatArray
    robot_steps: int
    seconds: float
    #: Rollouts started (fewer than pairs × trials when failing pairs stop early).
    rollouts: int = 0
    #: Per pair, the trials that ended in a collision (the other failures timed out or,
    #: with early stopping, were not run); ``None`` where the rule has no rollouts.
    collisions: NDArray[np.int64] | None = None

    def kept(self, trials: int) -> NDArray[np.bool_]:
        return self.successes == trials


def verify_edges(policy: NavPolicy, floors: FloorSet, floor: int, a: FloatArray, b: FloatArray, trials: int,
                 rng: np.random.Generator, config: NavConfig, heading: FloatArray | None = None,
                 jitter: NDArray[np.bool_] | bool = True, stop_early: bool = True, screen: int = 1,
                 spread: bool = False) -> EdgeTest:
    """Roll out ``trials`` times from each ``a[k]`` to ``b[k]`` and count the successes.

    ``heading[k]`` fixes pair k's start heading (NaN, or no ``heading``: uniform, drawn
    per trial, or with ``spread`` trial t of a pair drawn within the t-th of ``trials``
    equal slices of the circle, turned by a random angle per pair); where ``jitter``
    holds, each trial starts uniformly within the goal tolerance of ``a[k]`` (at
    ``a[k]`` itself where that spot is not free).

    An edge needs every trial to arrive, so with ``stop_early`` (the default) failing
    pairs are not driven to the end: first ``screen`` trials of every pair run in one
    batch, then the other trials of the pairs that passed, each pair's trials stopping
    at its first failure. Most candidates behind a wall fail every trial, and then cost
    ``screen`` rollouts instead of ``trials`` (``benchmarks/bench_prm_rl.py`` prints
    the saving). ``successes`` is then exact only for the pairs that never failed;
    ``stop_early=False`` runs all trials of all pairs to their end.
    """
    t0 = time.perf_counter()
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    m = len(a)
    head = None if heading is None else np.asarray(heading, dtype=np.float64)
    jit = np.broadcast_to(np.asarray(jitter, dtype=bool), (m,))
    started = m * trials
    slices = None
    if spread:  # every trial's slice of the circle, drawn up front so screening leaves them be
        turn = rng.uniform(0.0, 2 * np.pi, (m, 1))
        slices = (turn + (np.arange(trials) + rng.random((m, trials))) * (2 * np.pi / trials)) % (2 * np.pi) - np.pi
    if not stop_early or not 1 <= screen < trials:
        ok, length, hit, steps = _trials(policy, floors, floor, a, b, trials, rng, config, head, jit, stop_early,
                                         slices)
    else:
        ok1, len1, hit1, steps = _trials(policy, floors, floor, a, b, screen, rng, config, head, jit, True,
                                         None if slices is None else slices[:, :screen])
        ok, length, hit = ok1.copy(), len1.copy(), hit1.copy()
        live = np.flatnonzero(ok1 == screen)
        ok2, len2, hit2, steps2 = _trials(policy, floors, floor, a[live], b[live], trials - screen, rng, config,
                                          None if head is None else head[live], jit[live], True,
                                          None if slices is None else slices[live, screen:])
        ok[live] += ok2
        length[live] += len2
        hit[live] += hit2
        steps += steps2
        started = m * screen + len(live) * (trials - screen)
    mean = np.where(ok > 0, length / np.maximum(ok, 1), np.inf)
    return EdgeTest(ok, mean, steps, time.perf_counter() - t0, started, hit)


def _trials(policy: NavPolicy, floors: FloorSet, floor: int, a: FloatArray, b: FloatArray, trials: int,
            rng: np.random.Generator, config: NavConfig, heading: FloatArray | None, jitter: NDArray[np.bool_],
            stop_early: bool, spread: FloatArray | None = None) -> tuple[NDArray[np.int64], FloatArray,
                                                                       NDArray[np.int64], int]:
    """``trials`` rollouts of every pair in one batch: successes, summed driven length of
    the successful ones, collisions, and robot-steps. Headings are uniform draws, or
    ``spread[pair, trial]``, where ``heading`` does not fix them."""
    m = len(a)
    if m == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64), 0
    rep_a = np.repeat(a, trials, axis=0)
    rep_b = np.repeat(b, trials, axis=0)
    h = rng.uniform(-np.pi, np.pi, m * trials) if spread is None else spread.ravel()
    if heading is not None:
        fixed = np.repeat(heading, trials)
        h = np.where(np.isnan(fixed), h, fixed)
    radius = config.robot.goal_tolerance * np.sqrt(rng.random(m * trials))
    angle = rng.uniform(-np.pi, np.pi, m * trials)
    moved = rep_a + radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    use = np.repeat(jitter, trials) & ~floors.collides(moved, floor)
    rep_a = np.where(use[:, None], moved, rep_a)
    group = np.repeat(np.arange(m), trials) if stop_early else None
    res = rollout(policy, floors, floor, np.column_stack([rep_a, h]), rep_b, rng, config, group=group)
    ok = res.reached.reshape(m, trials)
    length = np.where(ok, res.length.reshape(m, trials), 0.0).sum(axis=1)
    hit = res.collided.reshape(m, trials).sum(axis=1).astype(np.int64)
    return ok.sum(axis=1).astype(np.int64), length, hit, int(res.steps.sum())


class FloorPRM:
    """A directed roadmap on one floor (a :class:`GridWorld`) for a disc robot, whose edge
    rule is :meth:`try_pairs`: :class:`PRMRL` rolls out the policy, :class:`StraightLinePRM`
    sweeps the disc along the segment."""

    name = "floor-prm"

    def __init__(self, world: GridWorld, robot_radius: float, config: PRMRLConfig | None = None,
                 floors: FloorSet | None = None):
        if not isinstance(world, GridWorld) or world.dim != 2:
            raise CprmInputError(f"{self.name} plans on 2D occupancy grids (ROS maps), got {world!r}", field="world")
        self.world = world
        self.config = PRMRLConfig.from_config(config)
        self.floors = floors or FloorSet([world], robot_radius, self.config.node_margin)
        self.rng = np.random.default_rng(self.config.seed)
        self.roadmap_: PolicyRoadmap | None = None
        self.build_: BuildInfo | None = None
        #: Edge tests (and robot-steps) of the roadmap build, of the last query, and of any
        #: other phase that used :meth:`try_pairs` (labelling).
        self.stats = {"build_rollouts": 0, "build_robot_steps": 0, "query_rollouts": 0, "query_robot_steps": 0}

    def try_pairs(self, phase: str, a: FloatArray, b: FloatArray, heading: FloatArray | None = None,
                  jitter: NDArray[np.bool_] | bool = True) -> EdgeTest:
        """The edge rule on pairs ``a[k] -> b[k]``, counted in ``stats`` under ``phase``."""
        raise NotImplementedError

    def _candidates(self, a: FloatArray, b: FloatArray, nodes_a: bool = True, nodes_b: bool = True,
                    radius: float | None = None) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Index pairs (into ``a``, ``b``) within ``radius`` (default ``max_edge_length``)
        and in one region. Nodes sit on free cells; a user's start or goal (``nodes_* =
        False``) may sit nearer a wall and is labelled by where the robot fits."""
        pairs = cKDTree(a).query_ball_tree(cKDTree(b), radius or self.config.max_edge_length)
        i = np.repeat(np.arange(len(a)), [len(p) for p in pairs]).astype(np.intp)
        j = np.concatenate([np.asarray(p, dtype=np.intp) for p in pairs]) if pairs else np.zeros(0, dtype=np.intp)
        ra, rb = self.floors.region(a, 0, margin=nodes_a), self.floors.region(b, 0, margin=nodes_b)
        keep = (ra[i] == rb[j]) & (ra[i] >= 0)
        return i[keep], j[keep]

    @property
    def link_radius(self) -> float:
        """How far apart two roadmap nodes may be to form a candidate pair."""
        return self.config.link_radius

    def build(self) -> FloorPRM:
        """Sample the nodes and keep the candidate edges every rollout completes."""
        t0 = time.perf_counter()
        nodes, _ = self.floors.sample_starts(self.rng, 0, self.config.n)
        t1 = time.perf_counter()
        self._connect(nodes, *self._candidates(nodes, nodes, radius=self.link_radius))
        t2 = time.perf_counter()
        # PRM-RL has no PRM* radius: the link radius is the config's, gamma unused (0).
        self.build_ = BuildInfo(self.link_radius, None, self.floors.free_area(0), 0.0,
                                {"prepare": 0.0, "sample": t1 - t0, "connect": t2 - t1, "build": t2 - t0})
        return self

    def _connect(self, nodes: FloatArray, i: NDArray[np.intp], j: NDArray[np.intp]) -> None:
        """The roadmap on ``nodes``: the candidate pairs ``i[k] -> j[k]`` (self-pairs
        dropped) that pass the edge rule."""
        off = i != j
        i, j = i[off], j[off]
        test = self.try_pairs("build", nodes[i], nodes[j])
        keep = test.kept(self.config.trials)
        self.roadmap_ = PolicyRoadmap(nodes, i[keep], j[keep], test.mean_length[keep], len(i))

    def check_endpoint(self, state: ArrayLike, what: str) -> FloatArray:
        s = np.asarray(state, dtype=np.float64).ravel()
        if s.shape not in ((2,), (3,)) or not np.all(np.isfinite(s)):
            raise CprmInputError(f"{what} must be 2 finite numbers x,y (or x,y,heading), got {s.tolist()}", field=what)
        if self.floors.collides(s[:2], 0)[0]:
            raise CprmInputError(f"{what} {s.tolist()} is in collision for the robot of radius "
                                 f"{self.floors.robot_radius} m (or off the map)", field=what)
        if self.floors.region(s[:2], 0, margin=False)[0] < 0:
            raise CprmInputError(f"{what} {s.tolist()} is too tight a spot to link: no cell centre around it clears the "
                                 f"robot of radius {self.floors.robot_radius} m; move it away from the walls", field=what)
        return s

    def plan(self, start: ArrayLike, goal: ArrayLike) -> PlanResult:
        """Link start and goal by rollouts, then search the directed roadmap."""
        t0 = time.perf_counter()
        s = self.check_endpoint(start, "start")
        g = self.check_endpoint(goal, "goal")
        t_check = time.perf_counter() - t0
        if self.roadmap_ is None:
            self.build()
        t0 = time.perf_counter()  # the query's clock starts after the build
        assert self.roadmap_ is not None and self.build_ is not None
        rm, c = self.roadmap_, self.config
        n = rm.n_nodes
        # start -> nodes, and straight to the goal (index n in ``targets``); nodes -> goal
        targets = np.vstack([rm.nodes, g[None, :2]])
        _, js = self._candidates(s[None, :2], rm.nodes, nodes_a=False)
        ig, _ = self._candidates(rm.nodes, g[None, :2], nodes_b=False)
        ends = self.floors.region(np.vstack([s[:2], g[:2]]), 0, margin=False)
        if ends[0] >= 0 and ends[0] == ends[1] and np.linalg.norm(g[:2] - s[:2]) <= c.max_edge_length:
            js = np.append(js, n)
        a = np.vstack([np.repeat(s[None, :2], len(js), axis=0), rm.nodes[ig]])
        b = np.vstack([targets[js], np.repeat(g[None, :2], len(ig), axis=0)])
        heading = None
        if len(s) == 3:  # a start heading is given: its rollouts start with it; the others draw one per trial
            heading = np.concatenate([np.full(len(js), s[2]), np.full(len(ig), np.nan)])
        # the robot stands exactly at the start; it arrives at nodes within the tolerance
        self.stats["query_rollouts"] = self.stats["query_robot_steps"] = 0
        test = self.try_pairs("query", a, b, heading, jitter=np.arange(len(a)) >= len(js))
        keep = test.kept(c.trials)
        src = np.concatenate([np.full(len(js), n), ig])  # n = start, n + 1 = goal
        dst = np.concatenate([np.where(js == n, n + 1, js), np.full(len(ig), n + 1)])
        tl1 = time.perf_counter()
        w = np.concatenate([rm.weight, np.linalg.norm(b[keep] - a[keep], axis=1)])
        graph = sparse.csr_array((np.maximum(w, 1e-12), (np.concatenate([rm.src, src[keep]]),
                                                         np.concatenate([rm.dst, dst[keep]]))), shape=(n + 2, n + 2))
        dist, pred = csgraph.dijkstra(graph, directed=True, indices=n, return_predecessors=True)
        cost = float(dist[n + 1])
        path = np.zeros((0, 2))
        if math.isfinite(cost):
            order = [n + 1]
            while order[-1] != n:
                order.append(int(pred[order[-1]]))
            states = np.vstack([rm.nodes, s[None, :2], g[None, :2]])
            path = states[order[::-1]]
        tq = time.perf_counter()
        b_t = self.build_.timings
        link, search = t_check + tl1 - t0, tq - tl1
        timings = {**b_t, "link": link, "search": search, "query": link + search, "total": b_t["build"] + link + search}
        return PlanResult(self.name, math.isfinite(cost), cost, path, timings, rm, self.build_,  # type: ignore[arg-type]
                          dict(self.stats))


class PRMRL(FloorPRM):
    """PRM-RL on one floor, with a navigation policy as the local planner."""

    name = "prm-rl"

    def __init__(self, world: GridWorld, policy: NavPolicy, config: PRMRLConfig | None = None,
                 floors: FloorSet | None = None):
        super().__init__(world, policy.config.robot.radius, config, floors)
        self.policy = policy
        self.sim_config = policy.config if self.config.noise else policy.config.without_noise()

    def try_pairs(self, phase: str, a: FloatArray, b: FloatArray, heading: FloatArray | None = None,
                  jitter: NDArray[np.bool_] | bool = True) -> EdgeTest:
        """The edge rule on pairs ``a[k] -> b[k]`` (:func:`verify_edges` with this planner's
        policy, trials, noise and generator), counted in ``stats`` under ``phase``."""
        t = verify_edges(self.policy, self.floors, 0, a, b, self.config.trials, self.rng, self.sim_config, heading, jitter,
                         spread=self.config.headings == "spread")
        self.stats[f"{phase}_rollouts"] = self.stats.get(f"{phase}_rollouts", 0) + t.rollouts
        self.stats[f"{phase}_robot_steps"] = self.stats.get(f"{phase}_robot_steps", 0) + t.robot_steps
        return t


class StraightLinePRM(FloorPRM):
    """The same roadmap with straight-line edges: a pair is an edge when the disc swept
    along the segment stays free (:meth:`FloorSet.segment_free`). The paper's SL
    ablation labels these roadmaps and plans with the policy; as a planner it answers
    what a straight-line PRM on the floor would. Tests count as ``*_rollouts``, with no
    robot-steps."""

    name = "prm-sl"

    def try_pairs(self, phase: str, a: FloatArray, b: FloatArray, heading: FloatArray | None = None,
                  jitter: NDArray[np.bool_] | bool = True) -> EdgeTest:
        t0 = time.perf_counter()
        a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
        free = self.floors.segment_free(a, b, 0) if len(a) else np.zeros(0, dtype=bool)
        self.stats[f"{phase}_rollouts"] = self.stats.get(f"{phase}_rollouts", 0) + len(a)
        self.stats.setdefault(f"{phase}_robot_steps", 0)
        length = np.where(free, np.linalg.norm(b - a, axis=1), np.inf)
        return EdgeTest(np.where(free, self.config.trials, 0).astype(np.int64), length, 0, time.perf_counter() - t0,
                        len(a))
