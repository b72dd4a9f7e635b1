"""The shipped models rank held-out states well: a small held-out set is labelled here,
and each model's precision@k must clearly beat the nearest-obstacle baseline and a
random ranking, above a floor that an untrained network does not reach."""

from __future__ import annotations

from pathlib import Path

import pytest

from cprm.labels.job import LabelJob
from cprm.labels.run import run_label_job
from cprm.learning.evaluation import evaluate, held_out_worlds
from cprm.learning.model import CriticalityModel, load_model
from cprm.learning.preset import load_preset
from cprm.learning.retrain import SHIPPED

#: Worlds of each training distribution, from a seed stream training never used (seed 7).
FAMILIES = {
    "narrow2d": {"gap": 0.008, "gap_max": 0.03, "thickness": 0.03, "thickness_max": 0.07},
    "narrow3d": {"gap": 0.025, "gap_max": 0.06, "thickness": 0.03, "thickness_max": 0.07},
}
#: precision@k a model must exceed on these worlds. The shipped models score about 0.5
#: (2D) and 0.2-0.4 (3D) on the 100-world held-out sets of `cprm train-default`; the
#: baselines score below 0.05 and an untrained network (checked below) near 0.
FLOOR = {"narrow2d-local": 0.3, "narrow2d-local-paper": 0.3, "narrow2d-exact": 0.2,
         "narrow3d-local": 0.15, "narrow3d-local-paper": 0.15, "narrow3d-exact": 0.08}


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_carries_its_preset_file(name: str) -> None:
    """A shipped checkpoint plans with the preset it stores, so an edit of the preset
    file (a planner constant, say) must be saved into the checkpoint too."""
    stored, current = load_model(name).preset, load_preset(name)
    assert stored.planner == current.planner
    assert (stored.features, stored.network, stored.dataset) == (current.features, current.network, current.dataset)


@pytest.fixture(scope="module")
def held_out(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = {}
    for family, params in FAMILIES.items():
        folder = tmp_path_factory.mktemp(family) / "data"
        job = LabelJob(family=family, params=params, worlds=12 if family == "narrow2d" else 10, n=1000, seed=7,
                       shard_size=12)
        run_label_job(job, folder, workers=2, progress=False)
        out[family] = folder
    return out


@pytest.mark.parametrize("name", sorted(FLOOR))
def test_shipped_model_beats_the_baselines(name: str, held_out: dict[str, Path]) -> None:
    model = load_model(name)
    worlds = held_out_worlds(held_out[model.preset.family])
    ours, nearest, rand = evaluate(model, worlds)
    assert ours.precision_at_k > FLOOR[name]
    assert ours.precision_at_k > 3 * max(nearest.precision_at_k, rand.precision_at_k, 0.02)
    assert ours.auc > rand.auc + 0.2
    # The floor separates: the same architecture untrained fails it.
    untrained = evaluate(CriticalityModel.untrained(model.preset, seed=3), worlds)[0]
    assert untrained.precision_at_k < FLOOR[name]


@pytest.fixture(scope="module")
def l_robot_worlds(tmp_path_factory: pytest.TempPathFactory) -> list:
    """Three freshly labelled worlds of the SE(2) models' training distribution (seed 7,
    smaller roadmaps than training's)."""
    params = load_model("voronoi2d-se2").preset.dataset.params
    assert params == load_model("voronoi2d-se2-compact").preset.dataset.params
    job = LabelJob(family="voronoi2d", params=params, worlds=3, n=2000, roots=500, seed=7, robot="l-shape",
                   shard_size=3)
    folder = tmp_path_factory.mktemp("l-robot") / "data"
    run_label_job(job, folder, workers=1, progress=False)
    return held_out_worlds(folder)


@pytest.mark.parametrize("name", ["voronoi2d-se2", "voronoi2d-se2-compact"])
def test_shipped_se2_models_rank_held_out_l_robot_states(name: str, l_robot_worlds: list) -> None:
    """On these worlds half the states are critical, so random precision@k is near 0.5;
    both the paper's network and the compact MLP score about 0.65 and AUC 0.71
    (untrained: 0.53)."""
    model = load_model(name)
    assert model.robot == "l-shape" and model.spec.orientation == "se2"
    worlds = l_robot_worlds
    ours, nearest, rand = evaluate(model, worlds)
    assert ours.precision_at_k > max(nearest.precision_at_k, rand.precision_at_k) + 0.08
    assert ours.auc > rand.auc + 0.12
    untrained = evaluate(CriticalityModel.untrained(model.preset, seed=3), worlds)[0]
    assert untrained.auc < ours.auc - 0.1


@pytest.fixture(scope="module")
def rod_worlds(tmp_path_factory: pytest.TempPathFactory) -> list:
    """Two freshly labelled worlds of the rod models' training distribution (seed 7)."""
    model = load_model("narrow3d-se3-exact")
    d = model.preset.dataset
    job = LabelJob(family=d.family, params=d.params, worlds=2, n=d.n, roots=d.roots, seed=7, robot="rod",
                   shard_size=2)
    folder = tmp_path_factory.mktemp("rod") / "data"
    run_label_job(job, folder, workers=2, progress=False)
    return held_out_worlds(folder)


@pytest.mark.parametrize("name", ["narrow3d-se3-exact", "narrow3d-se3-local", "narrow3d-se3-local-compact"])
def test_shipped_rod_models_rank_held_out_rod_poses(name: str, rod_worlds: list) -> None:
    """On rod roadmaps about two thirds of the states carry some betweenness, so random
    precision@k is near 0.7 and AUC is the sharper test: the shipped models score about
    0.72-0.76 on the 20-world held-out set of `cprm train-default`, untrained ones 0.5."""
    model = load_model(name)
    assert model.robot == "rod" and model.spec.orientation == "axis"
    ours, nearest, rand = evaluate(model, rod_worlds)
    assert ours.auc > max(rand.auc, nearest.auc) + 0.1
    assert ours.precision_at_k > rand.precision_at_k
    untrained = evaluate(CriticalityModel.untrained(model.preset, seed=3), rod_worlds)[0]
    assert untrained.auc < ours.auc - 0.08


@pytest.fixture(scope="module")
def fresh_floors(tmp_path_factory: pytest.TempPathFactory):
    """Freshly labelled floors of the floor models' training distribution (seed 7), one
    set per floor parameters, local planner, policy and size, labelled once for every
    model that uses it."""
    made: dict[tuple[str, str, str, int], list] = {}

    def get(params: dict, planner: str, policy: str, n: int) -> list:
        key = (repr(sorted(params.items())), planner, policy, n)
        if key not in made:
            out = tmp_path_factory.mktemp(f"floors-{planner}") / "data"
            job = LabelJob(family="office", params=params, worlds=2, n=n, seed=7, shard_size=1, local_planner=planner,
                           policy=policy)
            run_label_job(job, out, workers=1, progress=False)
            made[key] = held_out_worlds(out)
        return made[key]

    return get


@pytest.mark.parametrize(("name", "cell", "planner", "n"), [("office-prmrl", 0.1, "policy", 60),
                                                             ("office-prmrl-compact", 0.2, "policy", 60),
                                                             ("office-prmrl-physical", 0.1, "policy", 60),
                                                             ("office-prmrl-physical-compact", 0.2, "policy", 60),
                                                             ("office-prmrl-near-compact", 0.2, "policy", 200),
                                                             ("office-prmrl-physical-near-compact", 0.2, "policy", 200),
                                                             ("office-prmrl-sl", 0.2, "straight", 200)])
def test_shipped_floor_models_rank_held_out_floor_states(name: str, cell: float, planner: str, n: int,
                                                         fresh_floors) -> None:
    """Floor models on freshly labelled floors of their training distribution (the
    office-ppo-labelled ones at 60 nodes, a quarter of training's 200, to keep the test's
    rollouts short; the near policy's at training's 200, about a minute of rollouts on one
    core, because its 60-node labels are too sparse to tell the 8 m analogue model, AUC
    0.69, from an untrained network of its shape, 0.40-0.72 over three seeds; at 200 nodes
    the four compact floor models beat the best of five untrained seeds by 0.13 or more).
    Most roadmap nodes carry some betweenness (77% on the policy labels), so AUC and
    Spearman ρ are the sharp tests: on their held-out sets of `cprm train-default` the
    models score AUC 0.90 (the appendix's network), 0.87 (compact), 0.88 (both physical
    ones), 0.86 and 0.88 (near and physical near: labels of office-ppo-geodesic-near,
    scored on floors that policy labels) and 0.81 (SL), ρ 0.69, 0.65, 0.61 and 0.55
    (physical), 0.62, 0.60 and 0.59, against about 0.5 and 0 for a random ranking."""
    model = load_model(name)
    assert model.spec.cell_size == cell and model.preset.dataset.local_planner == planner
    d = model.preset.dataset
    assert d.family == "office"
    worlds = fresh_floors(d.params, planner, d.policy, n)
    ours, nearest, rand = evaluate(model, worlds)
    assert ours.auc > max(rand.auc, nearest.auc) + 0.1
    assert ours.spearman > max(rand.spearman, nearest.spearman) + 0.2
    untrained = evaluate(CriticalityModel.untrained(model.preset, seed=3), worlds)[0]
    assert untrained.auc < ours.auc - 0.08
