"""Five-bar planning: configuration from the active joints, nominal motion on the closure, path, tracking."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ft_msgs_py.codes import Strategy
from ft_msgs_py.layouts import SupervisorOutput
from ft_robot_models.fivebar import FiveBarModel
from ft_robot_models.robots import fivebar_geometry, initial_joint_positions
from ft_scenario.model import ModelError
from ft_scenario.scenario import load_scenario, validate_scenario
from ft_supervisor.fivebar_planning import FiveBarPlannerKinematics
from ft_supervisor.planner_kinematics import build_planner_kinematics, check_path
from ft_supervisor.trajectories import s456

START_DEG = (120.0, -90.0, 65.78155129, 87.95196755)  # docs/PARALLEL.md, b = 0.5 m, leg 2 elbow +1
END_DEG = (60.0, -30.0, 29.12459143, 73.93291273)
TAUS = np.linspace(0.05, 9.95, 34)


@pytest.fixture(scope="module")
def kin() -> FiveBarPlannerKinematics:
    return FiveBarPlannerKinematics.from_scenario(load_scenario("parallel_paper"))


def test_configuration_from_active_paper_start() -> None:
    model = FiveBarModel()
    q = model.configuration_from_active(np.radians([120.0, -90.0]), (0, 1))
    np.testing.assert_allclose(np.degrees(q), START_DEG, atol=1e-7)
    assert np.linalg.norm(model.closure(q)) < 1e-13
    # the values follow the order of ``active``
    swapped = model.configuration_from_active(np.radians([-90.0, 120.0]), (1, 0))
    np.testing.assert_allclose(swapped, q, atol=1e-15)
    scenario = load_scenario("parallel_paper")
    np.testing.assert_allclose(initial_joint_positions(scenario), q, atol=1e-15)


@pytest.mark.parametrize("pair", list(itertools.combinations(range(4), 2)))
def test_configuration_from_active_round_trip_every_pair(kin: FiveBarPlannerKinematics, pair: tuple) -> None:
    """Along the nominal path every pair gives back the configuration, with and without a guess."""
    model = kin.model
    for tau in TAUS:
        q = kin.nominal(float(tau))[0]
        shifted = q + 2.0 * np.pi * np.array([1.0, -1.0, 1.0, 0.0])
        np.testing.assert_allclose(model.configuration_from_active(q[list(pair)], pair), q, atol=1e-9)
        got = model.configuration_from_active(shifted[list(pair)], pair, shifted)
        np.testing.assert_allclose(got, shifted, atol=1e-9)


def test_configuration_from_active_errors() -> None:
    model = FiveBarModel()
    with pytest.raises(ValueError, match="out of reach"):  # leg 1 stretched down to (0, -1.8)
        model.configuration_from_active([-np.pi / 2, 0.0], (0, 1))
    with pytest.raises(ValueError, match="cannot close"):  # elbows 3 m apart
        model.configuration_from_active([np.pi, 0.0], (0, 2))
    with pytest.raises(ValueError, match="distinct"):
        model.configuration_from_active([0.1, 0.2], (1, 1))
    with pytest.raises(ValueError, match="values"):
        model.configuration_from_active([0.1, 0.2, 0.3], (0, 1))


def test_nominal_follows_456_and_the_closure(kin: FiveBarPlannerKinematics) -> None:
    model = kin.model
    q0, qf = np.radians([120.0, -90.0]), np.radians([60.0, -30.0])
    np.testing.assert_allclose(np.degrees(kin.nominal(0.0)[0]), START_DEG, atol=1e-7)
    np.testing.assert_allclose(np.degrees(kin.nominal(10.0)[0]), END_DEG, atol=1e-7)
    h = 1e-5
    for tau in TAUS:
        q, qd, qdd = kin.nominal(float(tau))
        np.testing.assert_allclose(q[:2], q0 + (qf - q0) * s456(tau / 10.0)[0], atol=1e-14)
        a = model.closure_jacobian(q)
        assert np.linalg.norm(model.closure(q)) < 1e-12
        assert np.linalg.norm(a @ qd) < 1e-12
        assert np.linalg.norm(a @ qdd + model.closure_jacobian_dot_qd(q, qd)) < 1e-12
        qp, qdp, _ = kin.nominal(float(tau) + h)
        qm, qdm, _ = kin.nominal(float(tau) - h)
        np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=1e-8)
        np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd, atol=1e-8)


def test_path_is_the_end_effector_of_the_nominal_motion(kin: FiveBarPlannerKinematics) -> None:
    np.testing.assert_allclose(kin.path(0.0)[0], [0.4 * np.sqrt(3) - 0.5, 1.2660254, 0.0], atol=1e-7)
    np.testing.assert_allclose(kin.path(10.0)[0], [0.5 + 0.4 * np.sqrt(3), 1.2660254, 0.0], atol=1e-7)
    h = 1e-5
    for tau in TAUS:
        pose, vel, acc = kin.path(float(tau))
        q = kin.nominal(float(tau))[0]
        np.testing.assert_allclose(pose[:2], kin.model.ee_position(q), atol=1e-15)
        assert pose[2] == vel[2] == acc[2] == 0.0
        # leg 1's distal link stays at 30 deg: the path is an arc of radius 1 about (0.4 sqrt 3, 0.4)
        assert abs(np.hypot(pose[0] - 0.4 * np.sqrt(3), pose[1] - 0.4) - 1.0) < 1e-12
        np.testing.assert_allclose((kin.path(tau + h)[0] - kin.path(tau - h)[0]) / (2 * h), vel, atol=1e-8)
        np.testing.assert_allclose((kin.path(tau + h)[1] - kin.path(tau - h)[1]) / (2 * h), acc, atol=1e-8)


@pytest.mark.parametrize("controlled", [(0, 1), (0, 2)])
def test_track_round_trip(kin: FiveBarPlannerKinematics, controlled: tuple) -> None:
    """Tracking the path gives back the nominal joint state (position, velocity, acceleration)."""
    for tau in TAUS:
        q, qd, qdd = kin.nominal(float(tau))
        guess = q + 0.05
        tq, tqd, tqdd = kin.track(*kin.path(float(tau)), list(controlled), {}, guess)
        np.testing.assert_allclose(tq, q, atol=1e-10)
        np.testing.assert_allclose(tqd, qd, atol=1e-10)
        np.testing.assert_allclose(tqdd, qdd, atol=1e-9)
    q = kin.nominal(4.7)[0]
    assert check_path(kin, 4.7, 10.0, [0, 2], {}, q) is None


def test_never_locks_and_rejects_locked(kin: FiveBarPlannerKinematics) -> None:
    mode = SupervisorOutput.initial(4, Strategy.FAILURE_POINT, np.array([True, True, False, False]))
    mode.failed[3] = True
    q = kin.nominal(5.0)[0]
    assert kin.locked_angles(mode, q) == {}
    with pytest.raises(ValueError, match="never locks"):
        kin.track(*kin.path(5.0), [0, 1], {3: float(q[3])}, q)
    with pytest.raises(ValueError, match="out of reach"):
        kin.track(np.array([3.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), [0, 1], {}, q)


def test_from_scenario_builds_and_validates() -> None:
    fb = validate_scenario({"robot": {"kind": "fivebar"}})
    assert isinstance(build_planner_kinematics(fb), FiveBarPlannerKinematics)
    with pytest.raises(ValueError, match="fivebar"):
        FiveBarPlannerKinematics.from_scenario(validate_scenario({"robot": {"kind": "serial"}}))
    traj = {"joints": ["leg1_phi1", "leg1_phi2", "leg2_phi1"], "start_deg": [120, -90, 60],
            "end_deg": [60, -30, 30]}
    three = validate_scenario({"robot": {"kind": "fivebar"}, "trajectory": traj})
    with pytest.raises(ValueError, match="two distinct joints"):
        FiveBarPlannerKinematics.from_scenario(three)


def test_fivebar_geometry_from_the_scenario() -> None:
    s = validate_scenario({"robot": {"kind": "fivebar", "base_separation_m": 0.7, "leg2_elbow": -1}})
    geo = fivebar_geometry(s.robot, ModelError(inertia=0.01, com=0.02, mass=0.0))
    np.testing.assert_allclose(geo.izz, (0.2525, 0.101, 0.2525, 0.101), rtol=1e-14)
    np.testing.assert_allclose(geo.com_fractions, (0.51,) * 4, rtol=1e-14)
    np.testing.assert_allclose(geo.masses, (3.0, 1.875, 3.0, 1.875), rtol=1e-14)  # of the TRUE inertia
    assert geo.base_separation_m == 0.7 and geo.leg2_elbow == -1 and geo.leg1_elbow == -1
    assert geo.lengths == (1.0, 0.8, 1.0, 0.8)


def test_fivebar_geometry_names_a_missing_field() -> None:
    s = validate_scenario({"robot": {"kind": "fivebar", "base_separation_m": None}})
    with pytest.raises(ValueError, match="robot.base_separation_m"):
        fivebar_geometry(s.robot)
