"""Hybrid PRM's rewards and its Exp3 updates: hand-built batches with worked answers,
and the weight chain of a real build (each test fails when its rule is broken)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cprm.planners.hybrid as hybrid
from cprm.collision import CollisionChecker
from cprm.planners.hybrid import SAMPLERS, HybridConfig, HybridPRM, _rewards
from cprm.worlds import generate_world


def _edges(pairs: list[tuple[int, int, bool]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(i, j, ok)`` arrays from ``(earlier node, batch node, free)`` triples."""
    i, j, ok = zip(*pairs)
    return np.array(i, dtype=np.intp), np.array(j, dtype=np.intp), np.array(ok, dtype=bool)


def test_new_components_and_merges_earn_one() -> None:
    """Components before the batch: {0, 1}, {2}, {3}; the batch is nodes 4..7.

    * 4 joins {0, 1} (2 of its 3 motions free): v = 2/3, r = exp(-4 (2/3)^2) = exp(-16/9);
    * 5 sees nothing (both motions blocked): a new component, r = 1;
    * 6 links {2}, {3} and, through node 4, {0, 1, 4}: a merge of three, r = 1;
    * 7 links 1 and 3, one component since 6 merged them: v = 1, r = exp(-4).
    """
    label = np.array([0, 0, 2, 3, -1, -1, -1, -1], dtype=np.intp)
    i, j, ok = _edges([
        (0, 4, True), (1, 4, True), (2, 4, False),
        (0, 5, False), (3, 5, False),
        (2, 6, True), (3, 6, True), (4, 6, True),
        (1, 7, True), (3, 7, True),
    ])
    rewards = _rewards(label, 4, 8, i, j, ok)
    assert rewards.tolist() == [math.exp(-16 / 9), 1.0, 1.0, math.exp(-4.0)]
    # Every node but 5 now shares component 0; 5 is a component of its own.
    assert label.tolist() == [0, 0, 0, 0, 0, 5, 0, 0]


def test_a_merge_of_two_earns_one_even_when_every_motion_is_free() -> None:
    """A node whose every motion is free (v = 1) would earn exp(-4) if it only joined;
    joining {0} and {1} it merges them and earns 1."""
    label = np.array([0, 1, -1], dtype=np.intp)
    i, j, ok = _edges([(0, 2, True), (1, 2, True)])
    assert _rewards(label, 2, 3, i, j, ok).tolist() == [1.0]
    assert label.tolist() == [0, 0, 0]


def test_seeing_more_earns_less() -> None:
    """All four earlier nodes are one component. Node 4 sees all four (v = 1): exp(-4);
    node 5 sees half (v = 1/2): exp(-1); node 6 sees one (v = 1/4): exp(-1/4)."""
    label = np.zeros(7, dtype=np.intp)
    i, j, ok = _edges(
        [(e, 4, True) for e in range(4)]
        + [(0, 5, True), (1, 5, True), (2, 5, False), (3, 5, False)]
        + [(0, 6, True), (1, 6, False), (2, 6, False), (3, 6, False)]
    )
    rewards = _rewards(label, 4, 7, i, j, ok)
    assert rewards[0] == math.exp(-4.0)
    assert rewards[1] == math.exp(-1.0)
    assert rewards[2] == math.exp(-0.25)
    assert rewards[0] < rewards[1] < rewards[2] < 1.0


def test_exp3_updates_chain_through_a_real_build(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every batch updates the weights once, each update starts from the previous one's
    result with the p0 of those weights, and the reported weights are the last result."""
    calls: list[dict[str, np.ndarray]] = []
    original = hybrid.exp3_update

    def recording(weights, p0, chosen, reward, lambda_h):  # type: ignore[no-untyped-def]
        out = original(weights, p0, chosen, reward, lambda_h)
        calls.append({"weights": np.array(weights, dtype=np.float64), "p0": np.array(p0, dtype=np.float64),
                      "chosen": np.atleast_1d(np.array(chosen)), "reward": np.atleast_1d(np.array(reward)),
                      "lambda_h": np.float64(lambda_h), "out": np.array(out)})
        return out

    monkeypatch.setattr(hybrid, "exp3_update", recording)
    world = generate_world("narrow2d", 0, {"gap": 0.05})
    n, batch, lam = 200, 64, 0.5
    planner = HybridPRM(CollisionChecker.point_robot(world), HybridConfig(n=n, batch=batch, lambda_h=lam, seed=3)).build()

    assert len(calls) == math.ceil(n / batch) == 4
    assert [len(c["chosen"]) for c in calls] == [64, 64, 64, 8]
    np.testing.assert_array_equal(calls[0]["weights"], np.ones(len(SAMPLERS)))
    for prev, call in zip(calls, calls[1:]):
        np.testing.assert_array_equal(call["weights"], prev["out"])
    for call in calls:
        w = call["weights"]
        np.testing.assert_allclose(call["p0"], (1 - lam) * w / w.sum() + lam / len(w), rtol=1e-12)
        assert call["lambda_h"] == lam and np.all((call["reward"] > 0) & (call["reward"] <= 1))
    final = calls[-1]["out"]
    assert not np.allclose(final, 1.0)  # rewards did move the weights
    assert [planner.sampler_stats_[name]["weight"] for name in SAMPLERS] == final.tolist()
    # The stats' node counts are the recorded picks.
    picks = np.bincount(np.concatenate([c["chosen"] for c in calls]), minlength=len(SAMPLERS))
    assert [planner.sampler_stats_[name]["nodes"] for name in SAMPLERS] == picks.tolist()
