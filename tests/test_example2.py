"""Example 2 (SPEC §7): output feedback tracking, tube edges, effort against classical MRAC."""

import numpy as np
import pytest
from scipy.signal import cont2discrete, tf2ss

from tmrac.examples import EXAMPLE2, example2


@pytest.fixture(scope="module")
def run():
    return example2()


def test_tracking_error_small_and_decreasing(run):
    e = np.abs(run.tube.e)
    assert e[-1] < 1e-4
    # The envelope decreases: the max over each later second is below the one before.
    per_second = [e[k : k + 1000].max() for k in range(2000, 10000, 1000)]
    assert all(b < a for a, b in zip(per_second, per_second[1:]))


def test_reference_stays_inside_tube_edges(run):
    res = run.tube
    lo, hi = np.minimum(res.yr_lower, res.yr_upper), np.maximum(res.yr_lower, res.yr_upper)
    assert np.all(res.yr >= lo - 1e-12) and np.all(res.yr <= hi + 1e-12)
    assert np.max(hi - lo) > 1.0


def test_tube_edges_are_the_reference_model_driven_by_the_band_edges(run):
    res = run.tube
    A, B, C, _ = tf2ss(EXAMPLE2["ref_num"], EXAMPLE2["ref_den"])
    Ad, Bd, *_ = cont2discrete((A, B, C, np.zeros((1, 1))), EXAMPLE2["dt"], method="zoh")
    for edge, uc in ((res.yr_lower, EXAMPLE2["tube"][0]), (res.yr_upper, EXAMPLE2["tube"][1])):
        x = np.zeros(A.shape[0])
        y = np.empty(res.n_steps)
        for k in range(res.n_steps):
            y[k] = (C @ x).item()
            x = Ad @ x + Bd[:, 0] * (res.r[k] + uc)
        np.testing.assert_allclose(edge, y, rtol=1e-10, atol=1e-12)


def test_tube_uses_less_effort_early(run):
    assert run.tube.effort(2.0) < run.classical.effort(2.0)
    assert run.tube.summary()["effort_1s"] < run.classical.summary()["effort_1s"]


def test_regressor_layout(run):
    res = run.tube
    assert res.omega.shape == (10_000, 4) and res.theta.shape == (10_000, 4)
    np.testing.assert_array_equal(res.omega[:, 0], res.y)
    np.testing.assert_array_equal(res.omega[:, 3], res.r)
    # x1 = 1/(s+2)[u] by exact ZOH of the held u.
    phi = np.exp(-2.0 * EXAMPLE2["dt"])
    x1 = np.zeros(res.n_steps)
    for k in range(1, res.n_steps):
        x1[k] = phi * x1[k - 1] + (1 - phi) / 2.0 * res.u[k - 1]
    np.testing.assert_allclose(res.omega[:, 1], x1, rtol=1e-10, atol=1e-13)
