"""Example 1 (SPEC §6): tracking, effort against classical MRAC, the tube edges."""

import numpy as np
import pytest

from tmrac.examples import EXAMPLE1, example1


@pytest.fixture(scope="module", params=[3.0, -3.0])
def run(request):
    return example1(r=request.param)


def test_tracking_error_vanishes(run):
    assert abs(run.tube.e[-1, 0]) < 1e-4
    assert abs(run.classical.e[-1, 0]) < 1e-4


def test_tube_uses_less_effort_than_classical(run):
    tube, classical = run.tube.summary(), run.classical.summary()
    assert tube["peak_abs_u"] < classical["peak_abs_u"]
    assert tube["effort_1s"] < classical["effort_1s"]


def test_adjusted_reference_gives_same_steady_state(run):
    # The comparison is fair: both runs end at the same reference and control.
    assert run.r_adjusted == pytest.approx(run.r + run.tube.uc[-1])
    assert run.tube.xr[-1, 0] == pytest.approx(run.classical.xr[-1, 0], abs=1e-6)
    assert run.tube.u[-1] == pytest.approx(run.classical.u[-1], abs=1e-4)


def test_reference_stays_inside_tube_edges(run):
    res = run.tube
    lo = np.minimum(res.xr_lower, res.xr_upper)[:, 0]
    hi = np.maximum(res.xr_lower, res.xr_upper)[:, 0]
    assert np.all(res.xr[:, 0] >= lo - 1e-12)
    assert np.all(res.xr[:, 0] <= hi + 1e-12)
    # The edges are a real band, not a single trajectory.
    assert np.max(hi - lo) > 0.5


def test_tube_edges_are_reference_model_driven_by_band_edges(run):
    # Independently: y_r' = a_r y_r + b_r (r + u_c^±) from y_r(0) = 0, exact ZOH.
    p, res = EXAMPLE1, run.tube
    phi = np.exp(p["a_r"] * p["dt"])
    gam = (phi - 1.0) / p["a_r"] * p["b_r"]
    for edge, uc in ((res.xr_lower, p["tube"][0]), (res.xr_upper, p["tube"][1])):
        y = np.zeros(res.n_steps)
        for k in range(1, res.n_steps):
            y[k] = phi * y[k - 1] + gam * (run.r + uc)
        np.testing.assert_allclose(edge[:, 0], y, rtol=1e-12, atol=1e-12)


def test_settings_are_spec_section_6(run):
    res = run.tube
    assert res.n_steps == 10_000 and res.dt == 1e-3
    assert np.all(res.uc_lower == -1.0) and np.all(res.uc_upper == 1.0)
    assert res.x[0, 0] == 0.0
