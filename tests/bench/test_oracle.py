"""The label oracle: perfect criticality estimated from a floor's own labels."""

from __future__ import annotations

import numpy as np
import pytest

from cprm.bench.oracle import LabelOracle
from cprm.errors import CprmInputError
from cprm.learning.model import load_model


@pytest.fixture(scope="module")
def model():
    return load_model("office-prmrl-near-compact")


def test_a_state_gets_the_mean_log_label_of_its_nearest_labelled_nodes(model):
    states = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0], [11.0, 0.0]])
    scores = np.array([3.0, 15.0, 0.0, 0.0])
    oracle = LabelOracle(model, states, scores, neighbours=2)
    timings: dict[str, float] = {}
    got = oracle.predict(None, np.array([[0.4, 0.1], [10.6, 0.0], [7.0, 0.0]]), timings=timings)
    np.testing.assert_allclose(got[:2], [np.expm1((np.log(4) + np.log(16)) / 2), 0.0])
    assert got[2] == 0.0 and timings["network"] >= 0.0  # nearer the unlabelled pair
    assert np.all(LabelOracle(model, states, scores, neighbours=99).predict(None, states) > 0)  # k capped at 4
    assert oracle.spec == model.spec and oracle.preset.planner.lam == model.preset.planner.lam


def test_mismatched_labels_are_refused(model):
    with pytest.raises(CprmInputError, match="one score per labelled state, got 1 scores for 2 states"):
        LabelOracle(model, np.zeros((2, 2)), np.zeros(1))
    with pytest.raises(CprmInputError, match="neighbours must be at least 1"):
        LabelOracle(model, np.zeros((2, 2)), np.zeros(2), neighbours=0)
