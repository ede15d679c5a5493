"""FiveBarModel: geometry, closure kinematics, active-set maps, projected dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pinocchio_frames import pinocchio_tip_pose

from ft_robot_models.fivebar import (
    PAPER_Q0_ACTIVE_DEG,
    PAPER_QF_ACTIVE_DEG,
    FiveBarGeometry,
    FiveBarModel,
    paper_fivebar_geometry,
)
from ft_robot_models.fivebar_kinematics import ee_derivatives, ik_derivatives
from ft_supervisor.trajectories import s456

SETS = ((0, 1), (0, 2))


@pytest.fixture(scope="module")
def model() -> FiveBarModel:
    return FiveBarModel(paper_fivebar_geometry())


def nominal_path(model: FiveBarModel, num: int = 101) -> list[np.ndarray]:
    """Joint configurations along the paper's 10 s motion (active set leg1_phi1, leg1_phi2)."""
    q0 = np.radians(PAPER_Q0_ACTIVE_DEG)
    qf = np.radians(PAPER_QF_ACTIVE_DEG)
    q = model.ik(model.ee_position(np.r_[q0, 0.0, 0.0]))
    out = []
    for t in np.linspace(0.0, 10.0, num):
        qa = q0 + (qf - q0) * s456(t / 10.0)[0]
        q = model.solve_dependent(qa, (0, 1), q)
        out.append(q)
    return out


def test_paper_geometry_values() -> None:
    g = paper_fivebar_geometry()
    assert g.lengths == (1.0, 0.8, 1.0, 0.8)
    assert g.izz == (0.25, 0.1, 0.25, 0.1)
    np.testing.assert_allclose(g.masses, (3.0, 1.875, 3.0, 1.875), rtol=1e-15)
    assert g.base_separation_m == 0.5 and g.leg2_elbow == 1 and g.leg1_elbow == -1
    assert g.joint_names == ("leg1_phi1", "leg1_phi2", "leg2_phi1", "leg2_phi2")


def test_geometry_overrides_and_validation() -> None:
    g = paper_fivebar_geometry(izz=(0.2525, 0.101, 0.2525, 0.101))
    np.testing.assert_allclose(g.masses, (3.03, 1.89375, 3.03, 1.89375), rtol=1e-12)
    held = paper_fivebar_geometry(izz=(0.3, 0.1, 0.25, 0.1), masses=(3.0, 1.875, 3.0, 1.875))
    assert held.masses == (3.0, 1.875, 3.0, 1.875)
    with pytest.raises(ValueError, match="unknown FiveBarGeometry"):
        paper_fivebar_geometry(base_gap=1.0)
    with pytest.raises(ValueError, match="leg2_elbow"):
        FiveBarGeometry(leg2_elbow=0)
    with pytest.raises(ValueError, match="lengths"):
        FiveBarGeometry(lengths=(1.0, -0.8, 1.0, 0.8))
    with pytest.raises(ValueError, match="com_fractions"):
        FiveBarGeometry(com_fractions=(0.5, 1.5, 0.5, 0.5))


def test_closed_form_kinematics_match_pinocchio(model: FiveBarModel) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 4)
        t1 = pinocchio_tip_pose(model.legs[0], q[:2])[:2]
        t2 = pinocchio_tip_pose(model.legs[1], q[2:])[:2]
        np.testing.assert_allclose(model.ee_position(q), t1, atol=1e-14)
        np.testing.assert_allclose(model.closure(q), t1 - t2, atol=1e-14)
        np.testing.assert_allclose(model.tip_pose(q), [*t1, 0.0], atol=1e-14)


def test_closure_jacobian_and_dot_by_finite_differences(model: FiveBarModel) -> None:
    rng = np.random.default_rng(4)
    q = rng.uniform(-2.0, 2.0, 4)
    qd = rng.uniform(-1.0, 1.0, 4)
    eps = 1e-6
    fd = np.column_stack(
        [(model.closure(q + eps * e) - model.closure(q - eps * e)) / (2 * eps) for e in np.eye(4)]
    )
    np.testing.assert_allclose(model.closure_jacobian(q), fd, atol=1e-9)
    adot_fd = (model.closure_jacobian(q + eps * qd) - model.closure_jacobian(q - eps * qd)) / (2 * eps)
    np.testing.assert_allclose(model.closure_jacobian_dot_qd(q, qd), adot_fd @ qd, atol=1e-8)


def test_ik_and_solve_dependent_close_the_loop(model: FiveBarModel) -> None:
    q0a = np.radians(PAPER_Q0_ACTIVE_DEG)
    q = model.ik(model.ee_position(np.r_[q0a, 0.0, 0.0]))
    np.testing.assert_allclose(q[:2], q0a, atol=1e-12)
    assert np.linalg.norm(model.closure(q)) < 1e-13
    assert 0.0 < q[3] < math.pi  # configured leg 2 branch
    # perturb the active joints of the other set and solve the passive ones from the old state
    target = q[[0, 2]] + np.radians([3.0, -2.0])
    q2 = model.solve_dependent(target, (0, 2), q)
    np.testing.assert_allclose(q2[[0, 2]], target, atol=0.0)
    assert np.linalg.norm(model.closure(q2)) < 1e-12
    assert np.max(np.abs(q2 - q)) < 0.2  # same branch, nearby
    with pytest.raises(ValueError, match="out of reach"):
        model.ik((3.0, 0.0))
    with pytest.raises(ValueError, match="active"):
        model.solve_dependent(target, (0, 0), q)


def test_ik_wraps_to_guess(model: FiveBarModel) -> None:
    q = model.ik((0.4, 1.3))
    q_guess = q + 2 * math.pi * np.array([1, -1, 2, 0])
    np.testing.assert_allclose(model.ik((0.4, 1.3), q_guess), q_guess, atol=1e-12)


def test_velocity_map_spans_the_closure_null_space(model: FiveBarModel) -> None:
    q = nominal_path(model, 11)[4]
    for active in SETS + ((2, 3), (1, 3)):
        s = model.dependent_velocity_map(q, active)
        np.testing.assert_allclose(model.closure_jacobian(q) @ s, 0.0, atol=1e-14)
        np.testing.assert_array_equal(s[list(active)], np.eye(2))


def test_passive_acceleration_is_sdot_qd(model: FiveBarModel) -> None:
    """Sdot qd_a: zero in the active rows, A (Sdot qd_a) = -Adot qd, and the time derivative of S along
    qd (central difference) applied to qd_a."""
    rng = np.random.default_rng(4)
    q = nominal_path(model, 11)[6]
    for active in SETS + ((2, 3), (1, 3)):
        qd_a = rng.normal(size=2)
        qd = model.dependent_velocity_map(q, active) @ qd_a
        c = model.passive_acceleration(q, qd, active)
        assert c[list(active)].tolist() == [0.0, 0.0]
        np.testing.assert_allclose(model.closure_jacobian(q) @ c, -model.closure_jacobian_dot_qd(q, qd), atol=1e-13)
        h = 1e-6
        s_dot = (model.dependent_velocity_map(q + h * qd, active) - model.dependent_velocity_map(q - h * qd, active))
        np.testing.assert_allclose(c, s_dot / (2 * h) @ qd_a, atol=1e-7)


def test_active_sets_well_conditioned_along_the_path(model: FiveBarModel) -> None:
    conds = np.array([[model.active_set_condition(q, a) for a in SETS] for q in nominal_path(model)])
    assert np.isfinite(conds).all()
    # docs/PARALLEL.md: max 3.24 for {leg1_phi1, leg1_phi2}, 1.87 for {leg1_phi1, leg2_phi1}
    assert conds[:, 0].max() < 3.3 and conds[:, 1].max() < 1.9
    assert conds.min() >= 1.0


def test_singular_active_set_is_reported(model: FiveBarModel) -> None:
    # leg 2 stretched (leg2_phi2 = 0): the set {leg1_phi1, leg1_phi2} leaves leg 2 as the passive pair
    q2 = np.array([math.radians(100.0), 0.0])
    tip = pinocchio_tip_pose(model.legs[1], q2)[:2]
    q = model.ik(tip)
    q[2:] = q2
    assert np.linalg.norm(model.closure(q)) < 1e-12
    assert model.active_set_condition(q, (0, 1)) > 1e12
    assert math.isfinite(model.active_set_condition(q, (0, 2)))
    with pytest.raises(ValueError, match="singular"):
        model.dependent_velocity_map(q, (0, 1))


def test_controlled_dynamics_properties(model: FiveBarModel) -> None:
    q = nominal_path(model, 11)[3]
    for active in SETS:
        s = model.dependent_velocity_map(q, active)
        qd_a = np.array([0.4, -0.7])
        qd = s @ qd_a
        mc, hc = model.controlled_dynamics(q, qd, active, {})
        np.testing.assert_allclose(mc, mc.T, atol=0.0)
        assert np.all(np.linalg.eigvalsh(mc) > 0.0)
        assert 0.5 * qd_a @ mc @ qd_a == pytest.approx(model.kinetic_energy(q, qd), rel=1e-12)
        # at rest h_c is the projected gravity
        _, h0 = model.controlled_dynamics(q, np.zeros(4), active, {})
        np.testing.assert_allclose(h0, s.T @ model.gravity(q), atol=1e-12)
    with pytest.raises(ValueError, match="locked"):
        model.controlled_dynamics(q, np.zeros(4), (0, 1), {1: 0.0})


def test_ik_derivatives_round_trip(model: FiveBarModel) -> None:
    xy, vel, acc = np.array([0.5, 1.3]), np.array([0.2, -0.1]), np.array([-0.3, 0.5])
    for active in SETS:
        q, qd, qdd = ik_derivatives(model, xy, vel, acc, active)
        np.testing.assert_allclose(model.closure_jacobian(q) @ qd, 0.0, atol=1e-14)
        np.testing.assert_allclose(
            model.closure_jacobian(q) @ qdd, -model.closure_jacobian_dot_qd(q, qd), atol=1e-13
        )
        p, v, a = ee_derivatives(model, q, qd, qdd)
        np.testing.assert_allclose(p, xy, atol=1e-13)
        np.testing.assert_allclose(v, vel, atol=1e-13)
        np.testing.assert_allclose(a, acc, atol=1e-12)
