"""Eq. 2-4 torque distribution of the five-bar: exact generalised torque, failed actuators at 0.0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ft_robot_models.fivebar import FiveBarModel, paper_fivebar_geometry

SETS = ((0, 1), (0, 2))


@pytest.fixture(scope="module")
def model() -> FiveBarModel:
    return FiveBarModel(paper_fivebar_geometry())


@pytest.fixture(scope="module")
def q(model: FiveBarModel) -> np.ndarray:
    return model.ik((0.55, 1.35))


@pytest.mark.parametrize("active", SETS)
@pytest.mark.parametrize(
    "weights",
    [
        (1.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 0.0),  # paper's first failure: leg2_phi2
        (1.0, 0.0, 1.0, 1.0),
        (0.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 0.0, 1.0),
        (1.0, 0.0, 1.0, 0.0),  # paper's second failure: leg2_phi2 then leg1_phi2
        (2.0, 0.5, 0.0, 3.0),
    ],
)
def test_distribution_reproduces_generalised_torque(model, q, active, weights) -> None:
    s = model.dependent_velocity_map(q, active)
    tau_c = np.array([12.5, -7.25])
    tau = model.distribute(tau_c, q, active, weights)
    np.testing.assert_allclose(s.T @ tau, tau_c, rtol=0.0, atol=1e-10)
    for j, w in enumerate(weights):
        if w == 0.0:
            assert tau[j] == 0.0 and math.copysign(1.0, tau[j]) == 1.0
        else:
            assert tau[j] != 0.0


def test_unit_weights_give_the_minimum_norm_solution(model, q) -> None:
    for active in SETS:
        g = model.dependent_velocity_map(q, active).T
        tau_c = np.array([3.0, 4.0])
        np.testing.assert_allclose(
            model.distribute(tau_c, q, active, np.ones(4)), np.linalg.pinv(g) @ tau_c, atol=1e-12
        )


def test_heavier_weight_takes_less_torque(model, q) -> None:
    tau_c = np.array([5.0, 2.0])
    base = model.distribute(tau_c, q, (0, 1), [1.0, 1.0, 1.0, 1.0])
    heavy = model.distribute(tau_c, q, (0, 1), [1.0, 1.0, 10.0, 1.0])
    assert abs(heavy[2]) < abs(base[2])


def test_homogeneous_term_stays_in_the_null_space(model, q) -> None:
    tau_c = np.array([1.0, -2.0])
    eps = np.array([4.0, -3.0, 2.0, 5.0])
    for weights in ((1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 0.0)):
        s = model.dependent_velocity_map(q, (0, 1))
        tau = model.distribute(tau_c, q, (0, 1), weights, epsilon=eps)
        np.testing.assert_allclose(s.T @ tau, tau_c, atol=1e-10)
        assert not np.allclose(tau, model.distribute(tau_c, q, (0, 1), weights))
        if weights[3] == 0.0:
            assert tau[3] == 0.0


def test_too_few_actuators_is_an_error(model, q) -> None:
    with pytest.raises(ValueError, match="cannot produce"):
        model.distribute(np.array([1.0, 1.0]), q, (0, 1), [1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="cannot produce"):
        model.distribute(np.array([1.0, 1.0]), q, (0, 2), [0.0, 0.0, 0.0, 0.0])


def test_bad_inputs(model, q) -> None:
    with pytest.raises(ValueError, match="weights"):
        model.distribute(np.zeros(2), q, (0, 1), [1.0, -1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="weights"):
        model.distribute(np.zeros(2), q, (0, 1), [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="tau_c"):
        model.distribute(np.array([1.0, math.nan]), q, (0, 1), np.ones(4))
    with pytest.raises(ValueError, match="active"):
        model.distribute(np.zeros(2), q, (0, 4), np.ones(4))
