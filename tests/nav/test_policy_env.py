"""Policy files (weights plus config, no pickle), the SB3 vectorized environment and the
Gymnasium environment over the batched core."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig
from cprm.nav.env import NavEnv, NavVecEnv, commands
from cprm.nav.floors import FloorSet
from cprm.nav.policy import NavPolicy, build_actor, load_policy
from nav.helpers import grid, room


def small_policy(seed=0, **config):
    torch.manual_seed(seed)
    cfg = NavConfig(**config)
    return NavPolicy(build_actor(cfg.observation_size, [16, 16], "tanh"), cfg, [16, 16], "tanh")


def test_policy_round_trip(tmp_path):
    pol = small_policy()
    pol.info["note"] = "x"
    pol.save(tmp_path / "p.pt", half=False)
    back = load_policy(tmp_path / "p.pt")
    obs = np.random.default_rng(0).random((50, pol.config.observation_size)).astype(np.float32)
    np.testing.assert_array_equal(back.act(obs), pol.act(obs))
    assert back.config == pol.config and back.info == {"note": "x"}
    # float16 weights change the actions by no more than their rounding
    pol.save(tmp_path / "h.pt")
    np.testing.assert_allclose(load_policy(tmp_path / "h.pt").act(obs), pol.act(obs), atol=5e-3)
    # one call for any batch, chunked or not
    np.testing.assert_allclose(pol.act(obs, chunk=7), pol.act(obs), atol=1e-6)


def test_a_policy_with_a_trail_keeps_it(tmp_path):
    pol = small_policy(trail_seconds=[2.0, 8.0])
    back = load_policy(pol.save(tmp_path / "t.pt"))
    assert back.config.trail_seconds == [2.0, 8.0] and back.config.observation_size == 64 + 4 + 5
    # a policy saved before trails existed has none
    data = torch.load(tmp_path / "t.pt", weights_only=True)
    old = small_policy().checkpoint()
    assert "trail_seconds" in old["config"]
    old["config"] = old["config"].replace(', "trail_seconds": []', "")
    assert "trail_seconds" not in old["config"] and data["config"] != old["config"]
    torch.save(old, tmp_path / "old.pt")
    assert load_policy(tmp_path / "old.pt").config.trail_seconds == []


def test_policy_loads_without_pickle(tmp_path):
    bad = tmp_path / "evil.pt"
    torch.save({"format": "cprm-nav-policy", "version": 1, "payload": object()}, bad)
    with pytest.raises(CprmInputError, match="cannot read the policy"):
        load_policy(bad)


@pytest.mark.parametrize("content, message", [
    (b"not a zip", "not a PyTorch checkpoint"),
    ({"format": "other"}, "no format"),
    ({"format": "cprm-nav-policy", "version": 99}, "version 99"),
    ({"format": "cprm-nav-policy", "version": 1}, "lacks 'config'"),
])
def test_bad_policy_files(tmp_path, content, message):
    f = tmp_path / "p.pt"
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        torch.save(content, f)
    with pytest.raises(CprmInputError, match=message):
        load_policy(f)
    with pytest.raises(CprmInputError, match="unknown policy 'nope'"):
        load_policy("nope")
    with pytest.raises(CprmInputError, match="not found"):
        load_policy(tmp_path / "missing.pt")


def test_policy_checks_observation_size():
    with pytest.raises(CprmInputError, match="observations of 69"):
        small_policy().act(np.zeros((2, 5), dtype=np.float32))


def test_actions_map_to_commands():
    np.testing.assert_allclose(commands(np.array([[-1, -1], [1, 1], [0, 0.5], [3, -3]]), NavConfig()),
                               [[0, -1], [1, 1], [0.5, 0.5], [1, -1]])


def floors():
    return FloorSet([grid(room(60, 40)), grid(room(40, 40))], 0.3)


def test_vec_env_resets_finished_robots():
    env = NavVecEnv(floors(), NavConfig(), n_envs=16, goal_range=(1.0, 2.0), seed=0)
    obs = env.reset()
    assert obs.shape == (16, 69) and obs.dtype == np.float32
    seen_done = 0
    for _ in range(200):
        obs, reward, done, infos = env.step(np.tile([1.0, 0.0], (16, 1)))  # full speed ahead
        for k in np.flatnonzero(done):
            info = infos[k]
            assert "terminal_observation" in info and info["terminal_observation"].shape == (69,)
            assert isinstance(info["TimeLimit.truncated"], bool)
            seen_done += 1
        assert np.all(env.sim.steps[done] == 0)  # a fresh episode, already observed
    assert seen_done > 16
    outcomes = env.pop_outcomes()
    assert len(outcomes) == seen_done and env.pop_outcomes() == []
    # the vec env is seeded
    a = NavVecEnv(floors(), NavConfig(), 4, seed=3).reset()
    b = NavVecEnv(floors(), NavConfig(), 4, seed=3).reset()
    np.testing.assert_array_equal(a, b)


def test_gymnasium_env_passes_the_checker():
    from gymnasium.utils.env_checker import check_env

    env = NavEnv(floors(), NavConfig(), (1.0, 3.0))
    check_env(env, skip_render_check=True)
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)


def test_sb3_runs_on_the_vec_env():
    from stable_baselines3 import PPO

    env = NavVecEnv(floors(), NavConfig(), n_envs=8, goal_range=(1.0, 2.0))
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=64, n_epochs=1, policy_kwargs={"net_arch": [8]}, device="cpu")
    model.learn(256)
    pol = NavPolicy.from_sb3(model, NavConfig())
    obs = env.reset()
    want, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(pol.act(obs), np.clip(want, -1, 1), atol=1e-5)
