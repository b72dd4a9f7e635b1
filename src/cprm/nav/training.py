"""Training the navigation policy with stable-baselines3 PPO, resumably.

A :class:`PolicyPreset` (TOML, ``presets/policy/``) names the floors (procedural office
seeds plus shipped maps), the simulator config, PPO's settings and a curriculum on goal
distance: training starts with goals at most ``start_max`` metres away and widens the
range by ``step`` whenever the last ``window`` episodes succeed at ``promote_at`` or
better, or after ``stage_steps`` steps at one range whatever the rate (goals that need
a long detour stay out of a reactive policy's reach, so the rate alone can stall), up
to ``final_max``. Every ``eval_every`` steps the actor is evaluated on the
validation floors at ``eval_distance``; the best one is kept as ``policy.pt``.
With ``[shaping] geodesic = true`` the progress reward follows the shortest way to the
goal (:mod:`cprm.nav.geodesic`) instead of the straight line.

Everything needed to resume (SB3's checkpoint with its optimizer, the curriculum stage
and the best score) is written to the output folder after each evaluation.
"""

from __future__ import annotations

import dataclasses
import json
import time
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig, check_positive
from cprm.nav.floors import FloorSet
from cprm.worlds.grid import GridWorld


@dataclass
class FloorSpec:
    """Which floors: procedural ``office`` seeds and shipped map names."""

    office_seeds: list[int] = field(default_factory=list)
    #: Overrides of the office family's parameters.
    office_params: dict[str, Any] = field(default_factory=dict)
    maps: list[str] = field(default_factory=list)
    #: Posts (:mod:`cprm.nav.posts`): each floor draws a density between 0 and ``posts``
    #: per m² of its part ``post_clearance`` (m) from any obstacle, and gets square posts
    #: of side ``post_size`` (m) there. The draws are seeded by ``posts_seed`` and the
    #: floor's place in the list; 0 posts (the default) leaves the floors as they are.
    posts: float = 0.0
    post_size: float = 0.1
    post_clearance: float = 0.9
    posts_seed: int = 0

    def __post_init__(self) -> None:
        check_positive(self, "posts", "post_size", "post_clearance", zero_ok=True)
        if isinstance(self.posts_seed, bool) or not isinstance(self.posts_seed, int) or self.posts_seed < 0:
            raise CprmInputError(f"posts_seed must be an integer >= 0, got {self.posts_seed!r}", field="posts_seed")

    def worlds(self) -> list[GridWorld]:
        from cprm.maps import load_map
        from cprm.nav.posts import scatter_posts
        from cprm.worlds.families import generate_world

        out: list[GridWorld] = [generate_world("office", s, self.office_params) for s in self.office_seeds]  # type: ignore[misc]
        out += [load_map(m) for m in self.maps]
        if not out:
            raise CprmInputError("a floor list names no office seeds and no maps", field="floors")
        if self.posts:
            rngs = [np.random.default_rng([self.posts_seed, k]) for k in range(len(out))]
            out = [scatter_posts(w, r.uniform(0.0, self.posts), self.post_size, self.post_clearance, r)
                   for w, r in zip(out, rngs, strict=True)]
        return out

    def floors(self, robot_radius: float) -> FloorSet:
        return FloorSet(self.worlds(), robot_radius)


@dataclass
class PPOSettings:
    """stable-baselines3 PPO's settings (see its docs), plus the actor's shape."""

    n_envs: int = 128
    n_steps: int = 128
    batch_size: int = 4096
    n_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -0.5
    hidden: list[int] = field(default_factory=lambda: [128, 128])
    activation: str = "tanh"
    total_timesteps: int = 20_000_000
    torch_threads: int = 1

    def __post_init__(self) -> None:
        from cprm.nav.policy import ACTIVATIONS

        if self.activation not in ACTIVATIONS:
            raise CprmInputError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {self.activation!r}",
                                 field="activation")
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs", "total_timesteps", "torch_threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise CprmInputError(f"{name} must be an integer >= 1, got {v!r}", field=name)
        if not self.hidden or not all(isinstance(h, int) and h >= 1 for h in self.hidden):
            raise CprmInputError(f"hidden must be a list of layer widths >= 1, got {self.hidden!r}", field="hidden")


@dataclass
class Curriculum:
    goal_min: float = 1.0
    start_max: float = 2.0
    final_max: float = 10.0
    step: float = 1.0
    promote_at: float = 0.8
    window: int = 1000
    stage_steps: int = 2_000_000

    def __post_init__(self) -> None:
        if not (0 < self.goal_min <= self.start_max <= self.final_max) or self.step <= 0:
            raise CprmInputError("curriculum needs 0 < goal_min <= start_max <= final_max and step > 0, got "
                                 f"{self.goal_min}, {self.start_max}, {self.final_max}, {self.step}", field="curriculum")
        if not 0 <= self.promote_at <= 1 or self.window < 1 or self.stage_steps < 1:
            raise CprmInputError("curriculum needs promote_at in [0, 1], window >= 1 and stage_steps >= 1",
                                 field="curriculum")


@dataclass
class Shaping:
    """How the progress reward measures distance to the goal in training."""

    #: Along the shortest way (a pool of goals with precomputed fields), else straight.
    geodesic: bool = False
    goals_per_floor: int = 128
    #: Fields end this far from their goal (m); beyond it progress is not paid.
    limit: float = 25.0

    def __post_init__(self) -> None:
        from cprm.nav.geodesic import check_pool

        if not isinstance(self.geodesic, bool):
            raise CprmInputError(f"geodesic must be true or false, got {self.geodesic!r}", field="geodesic")
        check_pool(self.goals_per_floor, self.limit)


@dataclass
class PolicyPreset:
    name: str
    train: FloorSpec
    validation: FloorSpec
    test: FloorSpec
    sim: NavConfig = field(default_factory=NavConfig)
    ppo: PPOSettings = field(default_factory=PPOSettings)
    curriculum: Curriculum = field(default_factory=Curriculum)
    shaping: Shaping = field(default_factory=Shaping)
    eval_every: int = 500_000
    eval_episodes: int = 200
    eval_distance: float = 5.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.eval_every < 1 or self.eval_episodes < 1 or not self.eval_distance > 0 or self.seed < 0:
            raise CprmInputError("eval_every and eval_episodes must be >= 1, eval_distance > 0 and seed >= 0",
                                 field="eval_every")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str) -> PolicyPreset:
        try:
            d = dict(data)
            for key in ("train", "validation", "test"):
                d[key] = FloorSpec(**d.get(key, {}))
            d["sim"] = NavConfig(**d.get("sim", {}))
            d["ppo"] = PPOSettings(**d.get("ppo", {}))
            d["curriculum"] = Curriculum(**d.get("curriculum", {}))
            d["shaping"] = Shaping(**d.get("shaping", {}))
            return cls(**d)
        except TypeError as exc:
            raise CprmInputError(f"{source}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def policy_presets() -> list[str]:
    return sorted(p.name[:-5] for p in (resources.files("cprm.presets") / "policy").iterdir() if p.name.endswith(".toml"))


def load_policy_preset(name_or_path: str) -> PolicyPreset:
    """A shipped policy preset by name, or a TOML file."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        if not path.is_file():
            raise CprmInputError(f"{path}: preset file not found")
        text, source = path.read_text(), str(path)
    else:
        entry = resources.files("cprm.presets") / "policy" / f"{name_or_path}.toml"
        if not entry.is_file():
            raise CprmInputError(f"unknown policy preset {name_or_path!r}; presets: {', '.join(policy_presets())}")
        text, source = entry.read_text(), f"preset {name_or_path}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CprmInputError(f"{source}: not valid TOML ({exc})") from None
    return PolicyPreset.from_dict(data, source)


class _State:
    """What a resumed run needs besides SB3's checkpoint."""

    def __init__(self, path: Path, curriculum: Curriculum):
        self.path = path
        self.goal_max = curriculum.start_max
        self.best = -1.0
        self.next_eval = 0
        self.stage_start = 0
        if path.is_file():
            try:
                data = json.loads(path.read_text())
                self.goal_max, self.best = float(data["goal_max"]), float(data["best"])
                self.next_eval, self.stage_start = int(data["next_eval"]), int(data["stage_start"])
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                raise CprmInputError(f"{path}: not a training state written by cprm train-policy") from None

    def save(self) -> None:
        from cprm.io import atomic_write_text

        atomic_write_text(self.path, json.dumps({"goal_max": self.goal_max, "best": self.best,
                                                 "next_eval": self.next_eval, "stage_start": self.stage_start}))


def train_policy(preset: PolicyPreset, out_dir: str | Path, resume: bool = False, progress: bool = True,
                 total_timesteps: int | None = None, echo: Any = print) -> Path:
    """Train (or resume training) and return the path of the best policy."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    from cprm.nav.env import NavVecEnv
    from cprm.nav.evaluation import evaluate_policy
    from cprm.nav.policy import NavPolicy

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = out / "checkpoint.zip"
    if checkpoint.exists() and not resume:
        raise CprmInputError(f"{out} already holds a training run; pass --resume to continue it or pick a new --out")
    p, cur = preset.ppo, preset.curriculum
    total = int(p.total_timesteps if total_timesteps is None else total_timesteps)
    if total < 1:
        raise CprmInputError(f"total_timesteps must be >= 1, got {total}", field="timesteps")
    torch.set_num_threads(p.torch_threads)
    radius = preset.sim.robot.radius
    train_floors = preset.train.floors(radius)
    val_floors = preset.validation.floors(radius)
    state = _State(out / "state.json", cur)
    # a resumed run draws new episodes, not the first run's again
    env_seed = preset.seed + (state.next_eval if resume else 0)
    goal_fields = None
    if preset.shaping.geodesic:
        from cprm.nav.geodesic import GoalFields

        started = time.perf_counter()
        goal_fields = GoalFields.random(train_floors, preset.shaping.goals_per_floor, np.random.default_rng(preset.seed),
                                        preset.shaping.limit)
        echo(f"shortest ways to {len(goal_fields)} goals on {train_floors.n_floors} floors: "
             f"{time.perf_counter() - started:.0f} s, {goal_fields.fields.nbytes / 2**30:.2f} GiB")
    env = NavVecEnv(train_floors, preset.sim, p.n_envs, (cur.goal_min, state.goal_max), seed=env_seed,
                    goal_fields=goal_fields)
    from cprm.nav.policy import ACTIVATIONS

    act = ACTIVATIONS[p.activation]
    if resume and checkpoint.exists():
        model = PPO.load(checkpoint, env=env, device="cpu")
    else:
        model = PPO("MlpPolicy", env, n_steps=p.n_steps, batch_size=p.batch_size, n_epochs=p.n_epochs,
                    learning_rate=p.learning_rate, gamma=p.gamma, gae_lambda=p.gae_lambda, clip_range=p.clip_range,
                    ent_coef=p.ent_coef, vf_coef=p.vf_coef, max_grad_norm=p.max_grad_norm, seed=preset.seed,
                    device="cpu", verbose=0,
                    policy_kwargs={"net_arch": {"pi": p.hidden, "vf": p.hidden}, "activation_fn": act,
                                   "log_std_init": p.log_std_init})
        state.next_eval = preset.eval_every
    log = (out / "log.jsonl").open("a")
    recent: list[bool] = []
    bar = tqdm(total=total, initial=model.num_timesteps, unit="step", unit_scale=True, disable=not progress)
    t_start = time.perf_counter()

    def evaluate() -> None:
        policy = NavPolicy.from_sb3(model, preset.sim, {"preset": preset.to_dict(), "timesteps": model.num_timesteps})
        res = evaluate_policy(policy, val_floors, [preset.eval_distance], preset.eval_episodes, seed=12345)
        score = res[0].success
        policy.info["validation"] = dataclasses.asdict(res[0])
        policy.save(out / "last.pt")
        if score >= state.best:
            state.best = score
            policy.save(out / "policy.pt")
        model.save(checkpoint)
        state.next_eval = model.num_timesteps + preset.eval_every
        state.save()
        row = {"timesteps": model.num_timesteps, "goal_max": state.goal_max,
               "train_success": float(np.mean(recent)) if recent else None, "validation_success": score,
               "validation_collision": res[0].collision, "seconds": time.perf_counter() - t_start}
        log.write(json.dumps(row) + "\n")
        log.flush()
        train = f"{np.mean(recent):.0%}" if recent else "-"
        echo(f"{model.num_timesteps:>10,} steps  goals <= {state.goal_max:g} m (training success {train})  validation success at "
             f"{preset.eval_distance:g} m: {score:.1%} (collisions {res[0].collision:.1%}, best {state.best:.1%})")

    class Hooks(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            outcomes = env.pop_outcomes()
            recent.extend(o[0] for o in outcomes)
            del recent[: max(0, len(recent) - cur.window)]
            bar.update(model.num_timesteps - bar.n)
            rate = float(np.mean(recent)) if recent else 0.0
            bar.set_postfix(goals=f"<={state.goal_max:g}m", success=f"{rate:.0%}")
            good = len(recent) >= cur.window and rate >= cur.promote_at
            stale = model.num_timesteps - state.stage_start >= cur.stage_steps
            if (good or stale) and state.goal_max < cur.final_max:
                state.goal_max = min(cur.final_max, state.goal_max + cur.step)
                state.stage_start = model.num_timesteps
                env.goal_range = (cur.goal_min, state.goal_max)
                recent.clear()
            if model.num_timesteps >= state.next_eval:
                evaluate()

    remaining = total - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=Hooks(), reset_num_timesteps=False)
    evaluate()
    bar.close()
    log.close()
    return out / "policy.pt"

