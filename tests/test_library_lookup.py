"""The library's neighbour searches by k-d tree find what a linear scan over every point finds:
the policy's nearest knot, and the exchange's k nearest starts."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pinbal.model.body import load_body
from pinbal.study.library import Entry, LibraryPolicy, metric_weights, nearest_starts


@pytest.fixture(scope="module")
def body():
    return load_body("four_link")


def scaled_distances(points: np.ndarray, x: np.ndarray, weights: np.ndarray) -> np.ndarray:
    return np.sum(((points - x) * weights) ** 2, axis=1)


def test_the_kd_tree_policy_picks_the_knot_of_a_linear_scan(body):
    rng = np.random.default_rng(1)
    n, nx = body.nq, 2 * body.nq
    solutions = [SimpleNamespace(xs=rng.normal(0.0, 0.3, (301, nx)), us=rng.normal(size=(300, n)),
                                 K=rng.normal(size=(300, n, nx))) for _ in range(40)]
    policy = LibraryPolicy(body, solutions)
    knots = np.concatenate([s.xs[:-1] for s in solutions])
    weights = metric_weights(n)
    checked = 0
    for x in rng.normal(0.0, 0.4, (2000, nx)):
        distances = scaled_distances(knots, x, weights)
        first, second = np.partition(distances, 1)[:2]
        if second - first < 1e-9 * second:
            continue  # a tie: either knot is right
        assert policy.nearest(x) == int(np.argmin(distances))
        checked += 1
    assert checked > 1900
    j = policy.nearest(knots[777])  # a knot is its own nearest
    assert j == 777
    np.testing.assert_array_equal(policy(0, knots[777]), np.clip(policy.us[777], -body.tau_limit, body.tau_limit))


def test_the_exchange_neighbours_are_the_k_nearest_starts(body):
    rng = np.random.default_rng(2)
    starts = rng.normal(0.0, 0.5, (300, 2 * body.nq))
    entries = [Entry(float(i), SimpleNamespace(x0=x0), None, "", False) for i, x0 in enumerate(starts)]
    weights = metric_weights(body.nq)
    for k in (1, 2, 5):
        found = nearest_starts(body, entries, k)
        for i, x0 in enumerate(starts):
            distances = scaled_distances(starts, x0, weights)
            distances[i] = np.inf
            assert found[i] == list(np.argsort(distances)[:k])
    assert nearest_starts(body, entries[:1]) == [[]]
    assert nearest_starts(body, entries[:2], 2) == [[1], [0]]


def test_a_tie_goes_to_the_first_knot_as_in_a_linear_scan(body):
    rng = np.random.default_rng(3)
    nx = 2 * body.nq
    same = SimpleNamespace(xs=rng.normal(0.0, 0.3, (101, nx)), us=np.zeros((100, body.nq)), K=np.zeros((100, body.nq, nx)))
    policy = LibraryPolicy(body, [same, same])  # every knot twice: 100 knots apart
    for x in rng.normal(0.0, 0.4, (200, nx)):
        assert policy.nearest(x) < 100
